import numpy as np
import pytest

from cagetrack.errors import InputError
from cagetrack.io.meshio import read_mesh, write_mesh

TET_V = np.array([[0.0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]])
TET_F = np.array([[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]])


@pytest.mark.parametrize("suffix", [".obj", ".ply"])
def test_round_trip(tmp_path, suffix):
    rng = np.random.default_rng(0)
    v = rng.normal(size=(4, 3))
    write_mesh(tmp_path / f"m{suffix}", v, TET_F)
    v2, f2 = read_mesh(tmp_path / f"m{suffix}")
    np.testing.assert_array_equal(f2, TET_F)
    # OBJ keeps every float64 digit; PLY stores float32.
    np.testing.assert_allclose(v2, v, rtol=0, atol=0 if suffix == ".obj" else 1e-6)


def test_obj_quads_slashes_and_negative_indices(tmp_path):
    path = tmp_path / "quad.obj"
    path.write_text("v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nvt 0 0\n"
                    "f 1/1/1 2/1/1 3/1/1 4/1/1\nf -4 -3 -1\n")
    v, f = read_mesh(path)
    assert v.shape == (4, 3)
    np.testing.assert_array_equal(f, [[0, 1, 2], [0, 2, 3], [0, 1, 3]])


def test_ascii_ply(tmp_path):
    path = tmp_path / "a.ply"
    path.write_text("ply\nformat ascii 1.0\nelement vertex 4\nproperty float x\n"
                    "property float y\nproperty float z\nelement face 1\n"
                    "property list uchar int vertex_indices\nend_header\n"
                    "0 0 0\n1 0 0\n1 1 0\n0 1 0\n4 0 1 2 3\n")
    v, f = read_mesh(path)
    np.testing.assert_array_equal(v[2], [1, 1, 0])
    np.testing.assert_array_equal(f, [[0, 1, 2], [0, 2, 3]])


def test_nan_coordinates_named(tmp_path):
    path = tmp_path / "nan.obj"
    path.write_text("v 0 0 0\nv nan 0 0\nv 0 1 0\nf 1 2 3\n")
    with pytest.raises(InputError, match=r"nan\.obj: 1 vertices have NaN"):
        read_mesh(path)


def test_missing_and_malformed(tmp_path):
    with pytest.raises(InputError, match="missing.obj: cannot read mesh"):
        read_mesh(tmp_path / "missing.obj")
    bad = tmp_path / "bad.obj"
    bad.write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 9\n")
    with pytest.raises(InputError, match="bad.obj: faces index vertices outside"):
        read_mesh(bad)
    bad.write_text("v 0 0 0\nv 1 0\nv 0 1 0\nf 1 2 3\n")
    with pytest.raises(InputError, match=r"bad\.obj: malformed OBJ file \(line 2: a vertex "
                                         r"with fewer than 3 coordinates\)"):
        read_mesh(bad)
    with pytest.raises(InputError, match="unknown mesh format"):
        read_mesh(tmp_path / "x.stl")


def test_write_is_atomic_on_error(tmp_path):
    path = tmp_path / "m.obj"
    write_mesh(path, TET_V, TET_F)
    with pytest.raises(ValueError):
        write_mesh(path, TET_V[:, :2], TET_F)
    np.testing.assert_array_equal(read_mesh(path)[0], TET_V)
    assert [p.name for p in tmp_path.iterdir()] == ["m.obj"]


def _plyfile_mesh(path, vertices, polygons, *, text=False, byte_order="<",
                  list_name="vertex_indices"):
    """A PLY mesh written by plyfile itself (not by cagetrack), with doubles and a
    colour property the reader must ignore."""
    from plyfile import PlyData, PlyElement

    vert = np.empty(len(vertices), dtype=[("x", "f8"), ("y", "f8"), ("z", "f8"),
                                          ("red", "u1")])
    vert["x"], vert["y"], vert["z"] = vertices.T
    vert["red"] = 7
    face = np.empty(len(polygons), dtype=[(list_name, "O")])
    face[list_name] = [np.asarray(p, dtype=np.int32) for p in polygons]
    PlyData([PlyElement.describe(vert, "vertex"), PlyElement.describe(face, "face")],
            text=text, byte_order=byte_order).write(str(path))


@pytest.mark.parametrize("text,byte_order", [(False, ">"), (False, "<"), (True, "=")],
                         ids=["big-endian", "little-endian", "ascii"])
@pytest.mark.parametrize("polygons,triangles", [
    (TET_F.tolist(), TET_F.tolist()),
    ([[0, 1, 2, 3], [0, 1, 3]], [[0, 1, 2], [0, 2, 3], [0, 1, 3]]),   # a quad is fanned
], ids=["triangles", "quad"])
def test_ply_in_every_format(tmp_path, text, byte_order, polygons, triangles):
    path = tmp_path / "m.ply"
    v = np.random.default_rng(1).normal(size=(4, 3))
    _plyfile_mesh(path, v, polygons, text=text, byte_order=byte_order)
    if byte_order == ">":
        assert b"binary_big_endian" in path.read_bytes()[:40]
    v2, f2 = read_mesh(path)
    # Doubles in the file: every digit survives (ASCII through plyfile's %.18g).
    np.testing.assert_array_equal(v2, v)
    np.testing.assert_array_equal(f2, triangles)


def test_ply_face_list_named_vertex_index(tmp_path):
    path = tmp_path / "m.ply"
    _plyfile_mesh(path, TET_V, TET_F.tolist(), list_name="vertex_index")
    np.testing.assert_array_equal(read_mesh(path)[1], TET_F)


def test_malformed_ply_is_named(tmp_path):
    path = tmp_path / "bad.ply"
    path.write_bytes(b"ply\nformat binary_little_endian 1.0\nelement vertex 4\n"
                     b"property float x\nproperty float y\nproperty float z\nend_header\n"
                     + b"\0" * 20)                              # 48 bytes promised
    with pytest.raises(InputError, match=r"bad\.ply: malformed PLY file \(.*early end"):
        read_mesh(path)
    path.write_bytes(b"not a ply\n")
    with pytest.raises(InputError, match=r"bad\.ply: malformed PLY file"):
        read_mesh(path)
