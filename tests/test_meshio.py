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
    with pytest.raises(InputError, match="unknown mesh format"):
        read_mesh(tmp_path / "x.stl")


def test_write_is_atomic_on_error(tmp_path):
    path = tmp_path / "m.obj"
    write_mesh(path, TET_V, TET_F)
    with pytest.raises(ValueError):
        write_mesh(path, TET_V[:, :2], TET_F)
    np.testing.assert_array_equal(read_mesh(path)[0], TET_V)
    assert [p.name for p in tmp_path.iterdir()] == ["m.obj"]
