"""Point-cloud PLY files in every PLY format, written by plyfile itself."""

import numpy as np
import pytest
from plyfile import PlyData, PlyElement

from cagetrack.errors import InputError
from cagetrack.io.pointcloud import read_points, write_points


def cloud_file(path, points, normals=None, *, text=False, byte_order="<", faces=False):
    """A cloud with a confidence property the reader ignores, and optionally a face
    element (a mesh PLY, whose faces read_points skips)."""
    names = ["x", "y", "z"] + (["nx", "ny", "nz"] if normals is not None else [])
    vert = np.empty(len(points), dtype=[(n, "f4") for n in names] + [("confidence", "f4")])
    for n, column in zip(names, np.hstack([points] + ([normals] if normals is not None
                                                      else [])).T):
        vert[n] = column
    vert["confidence"] = 0.5
    elements = [PlyElement.describe(vert, "vertex")]
    if faces:
        face = np.empty(2, dtype=[("vertex_indices", "O")])
        face["vertex_indices"] = [np.array([0, 1, 2], "i4"), np.array([0, 2, 3, 1], "i4")]
        elements.append(PlyElement.describe(face, "face"))
    PlyData(elements, text=text, byte_order=byte_order).write(str(path))


@pytest.mark.parametrize("text,byte_order", [(False, ">"), (False, "<"), (True, "=")],
                         ids=["big-endian", "little-endian", "ascii"])
def test_every_format_reads(tmp_path, text, byte_order):
    rng = np.random.default_rng(2)
    pts = rng.normal(size=(30, 3)).astype(np.float32)
    nrm = rng.normal(size=(30, 3)).astype(np.float32)
    cloud_file(tmp_path / "c.ply", pts, nrm, text=text, byte_order=byte_order, faces=True)
    back, back_n = read_points(tmp_path / "c.ply")
    # float32 in the file, exactly representable in float64.
    np.testing.assert_array_equal(back, pts)
    np.testing.assert_array_equal(back_n, nrm)
    cloud_file(tmp_path / "p.ply", pts, text=text, byte_order=byte_order)
    assert read_points(tmp_path / "p.ply")[1] is None


def test_written_file_is_binary_little_endian_float32(tmp_path):
    pts = np.arange(12.0).reshape(4, 3)
    write_points(tmp_path / "w.ply", pts, pts / 10)
    ply = PlyData.read(str(tmp_path / "w.ply"))
    assert ply.byte_order == "<" and not ply.text
    assert [p.name for p in ply["vertex"].properties] == ["x", "y", "z", "nx", "ny", "nz"]
    assert ply["vertex"].data.dtype["x"] == np.dtype("<f4")
    np.testing.assert_array_equal(ply["vertex"].data["z"], pts[:, 2])


def test_bad_clouds_are_named(tmp_path):
    path = tmp_path / "c.ply"
    cloud_file(path, np.zeros((0, 3)))
    with pytest.raises(InputError, match=r"c\.ply: point cloud has no points"):
        read_points(path)
    vert = np.zeros(3, dtype=[("x", "f4"), ("y", "f4")])
    PlyData([PlyElement.describe(vert, "vertex")]).write(str(path))
    with pytest.raises(InputError, match=r"c\.ply: malformed PLY point cloud .*'z'"):
        read_points(path)
    with pytest.raises(InputError, match=r"missing\.ply: cannot read point cloud"):
        read_points(tmp_path / "missing.ply")
