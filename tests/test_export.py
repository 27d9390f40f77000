"""Exports: the cage animation file, the USD stage and the per-frame mesh sequence."""

import importlib

import h5py
import numpy as np
import pytest
import scipy.sparse as sp
from conftest import box_cage
from pxr import Sdf, Usd, UsdGeom

from cagetrack.coords.deform import deform
from cagetrack.errors import InputError
from cagetrack.export.animation import (
    read_animation,
    regenerate_frame,
    storage_bytes,
    write_animation,
    write_sequence,
)
from cagetrack.cage.store import write_cages
from cagetrack.export.bundle import read_cage_chunks, rig_file_errors, write_bundle
from cagetrack.export.usd import meters_per_unit, point_cache, write_usd
from cagetrack.io.meshio import read_mesh
from cagetrack.rig.store import Rig

FRAMES = np.array([10, 11, 12, 14])
# The module, which the package's name deform (the function) hides.
BUNDLE = importlib.import_module("cagetrack.export.bundle")


@pytest.fixture(scope="module")
def animation():
    """A box cage (8 vertices) around 50 random template points, 4 frames."""
    rng = np.random.default_rng(3)
    cage_v, cage_f = box_cage([-1, -1, -1], [1, 1, 1])
    weights = rng.random((50, 8))
    weights /= weights.sum(axis=1, keepdims=True)        # partition of unity
    template_f = rng.integers(0, 50, (30, 3))
    rig = Rig(weights=weights, cage_vertices=cage_v, cage_faces=cage_f,
              template_vertices=weights @ cage_v, template_faces=template_f,
              laplacian=sp.identity(8, format="csr"), delta=cage_v)
    cages = cage_v + rng.normal(scale=0.1, size=(len(FRAMES), 8, 3))
    return rig, cages


def test_regenerate_is_h_times_each_cage(animation):
    rig, cages = animation
    meshes = deform(rig.weights, cages)
    assert meshes.shape == (4, 50, 3)
    for k in range(4):
        np.testing.assert_allclose(meshes[k], rig.weights @ cages[k], rtol=0, atol=1e-14)
    with pytest.raises(ValueError, match=r"cages must be \(8, 3\) or \(F, 8, 3\), got \(4, 7, 3\)"):
        deform(rig.weights, cages[:, :7])


def test_animation_round_trip_regenerates_every_frame(animation, tmp_path):
    rig, cages = animation
    path = tmp_path / "anim.h5"
    write_animation(path, rig, FRAMES, cages, fps=25.0, name="box", units="cm", up="z")
    got = read_animation(path)
    np.testing.assert_array_equal(got["frames"], FRAMES)
    np.testing.assert_array_equal(got["template/faces"], rig.template_faces)
    np.testing.assert_array_equal(got["cage/faces"], rig.cage_faces)
    assert (got["fps"], got["capture"], got["units"], got["up"]) == (25.0, "box", "cm", "z")
    for k in range(len(FRAMES)):
        # float32 storage of H and the cages: ~1e-7 relative, here positions of size ~1.
        np.testing.assert_allclose(regenerate_frame(got, k), rig.weights @ cages[k],
                                   rtol=0, atol=1e-6)
    sizes = storage_bytes(path)
    assert sizes["cages"] == 4 * 8 * 3 * 4 and sizes["rig"] == sizes["file"] - sizes["cages"]
    assert sizes["file"] == path.stat().st_size


def test_animation_of_another_version_is_refused(animation, tmp_path):
    rig, cages = animation
    path = tmp_path / "anim.h5"
    write_animation(path, rig, FRAMES, cages, fps=25.0, name="box", units="m", up="y")
    with h5py.File(path, "r+") as f:
        f.attrs["format_version"] = 1
    with pytest.raises(InputError, match="format version 1 is not supported"):
        read_animation(path)
    with pytest.raises(ValueError, match=r"cages must be \(3, 8, 3\)"):
        write_animation(path, rig, FRAMES[:3], cages, fps=25.0, name="box", units="m", up="y")


def test_usd_reads_back_with_time_samples(animation, tmp_path):
    rig, cages = animation
    meshes = deform(rig.weights, cages)
    path = tmp_path / "anim.usd"
    write_usd(path, name="crane 2", frames=FRAMES, fps=24.0, mesh_points=meshes,
              mesh_faces=rig.template_faces, cage_points=cages, cage_faces=rig.cage_faces,
              up="z", units="cm")
    stage = Usd.Stage.Open(str(path))
    assert stage.GetDefaultPrim().GetPath() == "/crane_2"
    assert (stage.GetStartTimeCode(), stage.GetEndTimeCode()) == (10.0, 14.0)
    assert stage.GetTimeCodesPerSecond() == 24.0 and stage.GetFramesPerSecond() == 24.0
    assert UsdGeom.GetStageUpAxis(stage) == UsdGeom.Tokens.z
    assert UsdGeom.GetStageMetersPerUnit(stage) == 0.01
    assert stage.GetRootLayer().customLayerData["format_version"] == 1
    for name, points, faces in (("Mesh", meshes, rig.template_faces),
                                ("Cage", cages, rig.cage_faces)):
        mesh = UsdGeom.Mesh(stage.GetPrimAtPath(f"/crane_2/{name}"))
        assert mesh and mesh.GetSubdivisionSchemeAttr().Get() == UsdGeom.Tokens.none
        assert mesh.GetPointsAttr().GetTimeSamples() == [float(f) for f in FRAMES]
        np.testing.assert_array_equal(np.array(mesh.GetFaceVertexIndicesAttr().Get()),
                                      faces.reshape(-1))
        assert set(mesh.GetFaceVertexCountsAttr().Get()) == {3}
        for k, frame in enumerate(FRAMES):
            got = np.array(mesh.GetPointsAttr().Get(Usd.TimeCode(float(frame))))
            np.testing.assert_array_equal(got, points[k].astype(np.float32))
            extent = np.array(mesh.GetExtentAttr().Get(Usd.TimeCode(float(frame))))
            np.testing.assert_allclose(extent, [points[k].min(0), points[k].max(0)], atol=1e-6)
        # Between samples USD interpolates linearly: frame 13 is halfway from 12 to 14.
        halfway = np.array(mesh.GetPointsAttr().Get(Usd.TimeCode(13.0)))
        np.testing.assert_allclose(halfway, (points[2] + points[3]) / 2, atol=1e-6)


def test_usd_x_up_is_rotated_to_y_up(animation, tmp_path):
    rig, cages = animation
    path = tmp_path / "anim.usda"
    write_usd(path, name="box", frames=FRAMES, fps=30.0, mesh_points=deform(rig.weights, cages),
              mesh_faces=rig.template_faces, cage_points=cages, cage_faces=rig.cage_faces, up="x")
    stage = Usd.Stage.Open(str(path))
    assert UsdGeom.GetStageUpAxis(stage) == UsdGeom.Tokens.y
    to_world = UsdGeom.Xformable(stage.GetPrimAtPath("/box")).ComputeLocalToWorldTransform(0)
    np.testing.assert_allclose(np.array(to_world.TransformDir((1.0, 0.0, 0.0))), [0, 1, 0],
                               atol=1e-12)


def test_usd_rejects_bad_input(animation, tmp_path):
    rig, cages = animation
    meshes = deform(rig.weights, cages)
    args = dict(name="box", fps=30.0, mesh_points=meshes, mesh_faces=rig.template_faces,
                cage_points=cages, cage_faces=rig.cage_faces)
    with pytest.raises(ValueError, match="increasing"):
        write_usd(tmp_path / "a.usd", frames=FRAMES[::-1], **args)
    with pytest.raises(ValueError, match=r"cage points must be \(3, m, 3\)"):
        write_usd(tmp_path / "a.usd", frames=FRAMES[:3], **{**args, "mesh_points": meshes[:3]})
    with pytest.raises(ValueError, match="unit 'furlong' has no known length"):
        write_usd(tmp_path / "a.usd", frames=FRAMES, units="furlong", **args)
    assert not list(tmp_path.iterdir())               # nothing half-written
    assert meters_per_unit("mm") == 0.001


@pytest.mark.parametrize("fmt", ["obj", "ply"])
def test_sequence_files_read_back(animation, tmp_path, fmt):
    rig, cages = animation
    meshes = deform(rig.weights, cages)
    paths = write_sequence(tmp_path / "seq", FRAMES, meshes, rig.template_faces, stem="mesh",
                           fmt=fmt)
    assert [p.name for p in paths] == [f"mesh_{f:04d}.{fmt}" for f in FRAMES]
    for path, expected in zip(paths, meshes):
        vertices, faces = read_mesh(path)
        np.testing.assert_array_equal(faces, rig.template_faces)
        if fmt == "obj":
            np.testing.assert_array_equal(vertices, expected)   # every float64 digit
        else:
            np.testing.assert_array_equal(vertices, expected.astype(np.float32))
    with pytest.raises(ValueError, match="fmt must be one of"):
        write_sequence(tmp_path, FRAMES, meshes, rig.template_faces, stem="m", fmt="stl")


def test_the_export_in_blocks_of_frames_is_the_export_at_once(animation, tmp_path,
                                                               monkeypatch):
    # 21 frames in blocks of 8, 8 and 5 (the fewest a block holds) against one block:
    # the same files (the USD crate's bytes are laid out by save, not its content).
    rig, _ = animation
    rng = np.random.default_rng(11)
    frames = np.arange(3, 24)
    cages = rig.cage_vertices + rng.normal(scale=0.1, size=(frames.size, 8, 3))
    made, meshes = {}, {}
    for label, budget in (("once", 1 << 40), ("blocks", 1)):
        monkeypatch.setattr(BUNDLE, "MESH_BLOCK_BYTES", budget)
        folder = tmp_path / label
        paths = {"animation": folder / "a.h5", "usd": folder / "a.usd",
                 "usd_rig": folder / "r.usda", "glb": folder / "r.glb"}
        got = []
        made[label] = write_bundle(rig, frames, cages, **paths, weights=4, fps=30.0,
                                   name="box", units="m", up="y",
                                   on_meshes=lambda f, v, got=got: got.append((f, v)))
        meshes[label] = got
    assert [f.tolist() for f, _ in meshes["blocks"]] == [
        frames[:8].tolist(), frames[8:16].tolist(), frames[16:].tolist()]
    assert len(meshes["once"]) == 1
    whole = deform(rig.weights, cages)
    for label in made:
        np.testing.assert_array_equal(np.concatenate([v for _, v in meshes[label]]), whole)
    assert made["blocks"] == made["once"]
    once, blocks = tmp_path / "once", tmp_path / "blocks"
    for name in ("r.usda", "r.glb"):
        assert (blocks / name).read_bytes() == (once / name).read_bytes()
    a, b = read_animation(once / "a.h5"), read_animation(blocks / "a.h5")
    assert a.keys() == b.keys()
    for key in a:
        np.testing.assert_array_equal(b[key], a[key])
    text = Sdf.Layer.FindOrOpen(str(once / "a.usd")).ExportToString()
    assert Sdf.Layer.FindOrOpen(str(blocks / "a.usd")).ExportToString() == text
    assert "timeSamples" in text
    # The report's errors of the rig files, skinned 8 frames at a time and at once.
    files = {name: once / name for name in ("r.usda", "r.glb")}
    monkeypatch.setattr(BUNDLE, "SKIN_BLOCK_BYTES", 1)
    in_blocks = rig_file_errors(a, files)
    monkeypatch.setattr(BUNDLE, "SKIN_BLOCK_BYTES", 1 << 40)
    assert rig_file_errors(a, files) == in_blocks


def test_a_point_cache_takes_blocks_of_any_size_and_checks_them(animation, tmp_path):
    rig, cages = animation
    meshes = deform(rig.weights, cages)
    args = dict(name="box", frames=FRAMES, fps=30.0, mesh_faces=rig.template_faces,
                cage_points=cages, cage_faces=rig.cage_faces)
    write_usd(tmp_path / "once.usda", mesh_points=meshes, **args)
    with point_cache(tmp_path / "blocks.usda", **args) as add:
        for block in (meshes[:1], meshes[1:1], meshes[1:4]):
            add(block)
    assert (tmp_path / "blocks.usda").read_text() == (tmp_path / "once.usda").read_text()
    with pytest.raises(ValueError, match="mesh points of 3 frames, expected 4"):
        with point_cache(tmp_path / "a.usd", **args) as add:
            add(meshes[:3])
    with pytest.raises(ValueError, match=r"at most the 1 frames left, got \(2, 50, 3\)"):
        with point_cache(tmp_path / "a.usd", **args) as add:
            add(meshes[:3])
            add(meshes[:2])
    with pytest.raises(ValueError, match=r"must be \(b, 50, 3\) .* got \(1, 49, 3\)"):
        with point_cache(tmp_path / "a.usd", **args) as add:
            add(meshes[:1])
            add(meshes[1:2, :49])
    assert sorted(p.name for p in tmp_path.iterdir()) == ["blocks.usda", "once.usda"]


def test_the_chunks_cages_are_read_in_frame_order(tmp_path):
    rng = np.random.default_rng(4)
    cages = rng.normal(size=(12, 5, 3))
    for name, rows in (("b", [7, 8, 9, 10, 11]), ("a", [0, 1, 2]), ("c", [3, 4, 5, 6])):
        write_cages(tmp_path / f"{name}.h5", [f + 20 for f in rows], cages[rows], {})
    frames, got = read_cage_chunks([tmp_path / f"{n}.h5" for n in "bac"])
    np.testing.assert_array_equal(frames, np.arange(20, 32))
    np.testing.assert_array_equal(got, cages)
