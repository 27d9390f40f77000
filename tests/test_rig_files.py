"""The rig exports read back: the UsdSkel file by USD's own skinning, the glTF file by
cagetrack's reader and, independently, by pygltflib's."""

import json

import numpy as np
import pygltflib
import pytest
from pxr import Usd, UsdGeom, UsdSkel
from rig_scenes import FPS, FRAMES, write_scene

from cagetrack.export.animation import read_animation
from cagetrack.export.bundle import rig_file_errors
from cagetrack.export.gltf import GlbRig, from_gltf, read_glb_rig, to_gltf, write_glb
from cagetrack.export.usd_rig import UsdRig, joint_names, read_usd_rig, write_usd_rig
from cagetrack.rig.skin import regeneration_error, skinned_positions

# float32 positions in the files: a few units in the 7th digit of the scene's extent.
FLOAT32 = 1e-6


@pytest.fixture(scope="module", params=[("y", "m"), ("z", "cm"), ("x", "mm")],
                ids=["y-up m", "z-up cm", "x-up mm"])
def scene(request, small_rig, tmp_path_factory):
    up, units = request.param
    return {**write_scene(tmp_path_factory.mktemp("rig"), small_rig, up=up, units=units),
            "up": up, "units": units, "rig": small_rig}


def extent(scene):
    return np.abs(scene["full"]).max()


def test_usd_skinning_replays_the_skin_and_the_cage(scene):
    got = read_usd_rig(scene["usd_rig"])
    assert (got["frames"] == FRAMES).all() and got["fps"] == FPS and got["weights"] == 6
    skinned = skinned_positions(scene["indices"], scene["skin"], scene["cages"])
    assert np.abs(got["mesh"] - skinned).max() < FLOAT32 * extent(scene)
    assert np.abs(got["cage"] - scene["cages"]).max() < FLOAT32 * extent(scene)
    # The stated error is what UsdSkel's frames are off H by.
    err = regeneration_error(scene["full"], got["mesh"])
    assert err["max"] == pytest.approx(scene["max"], abs=FLOAT32 * extent(scene))
    assert scene["max"] > 1e-4 * extent(scene)      # the bend is not a skin of 6 weights


def test_usd_layer_carries_time_units_and_up_axis(scene):
    stage = Usd.Stage.Open(str(scene["usd_rig"]))
    assert stage.GetTimeCodesPerSecond() == stage.GetFramesPerSecond() == FPS
    assert (stage.GetStartTimeCode(), stage.GetEndTimeCode()) == (FRAMES[0], FRAMES[-1])
    up = {"y": "Y", "x": "Y", "z": "Z"}[scene["up"]]
    assert UsdGeom.GetStageUpAxis(stage) == up
    assert UsdGeom.GetStageMetersPerUnit(stage) == {"m": 1.0, "cm": 0.01, "mm": 0.001}[
        scene["units"]]
    data = stage.GetRootLayer().customLayerData
    assert (data["format"], data["format_version"], data["units"]) == (
        "cagetrack_usd_rig", 1, scene["units"])
    root = stage.GetDefaultPrim()
    assert root.IsA(UsdSkel.Root)
    ops = UsdGeom.Xformable(root).GetOrderedXformOps()
    assert [op.GetOpName() for op in ops] == (["xformOp:rotateZ"] if scene["up"] == "x"
                                              else [])
    skeleton = UsdSkel.Skeleton(root.GetChild("Skeleton"))
    n = scene["rig"].cage_vertices.shape[0]
    assert list(skeleton.GetJointsAttr().Get()) == joint_names(n)
    bind = np.array(skeleton.GetBindTransformsAttr().Get())
    np.testing.assert_allclose(bind[:, 3, :3], scene["rig"].cage_vertices, atol=1e-12)


def decode(gltf, blob, index):
    """An accessor as an array, decoded with pygltflib's document alone."""
    accessor = gltf.accessors[index]
    view = gltf.bufferViews[accessor.bufferView]
    dtype = {pygltflib.FLOAT: "<f4", pygltflib.UNSIGNED_BYTE: "u1",
             pygltflib.UNSIGNED_SHORT: "<u2", pygltflib.UNSIGNED_INT: "<u4"}[
        accessor.componentType]
    width = {"SCALAR": 1, "VEC3": 3, "VEC4": 4, "MAT4": 16}[accessor.type]
    start = (view.byteOffset or 0) + (accessor.byteOffset or 0)
    assert view.byteStride in (None, np.dtype(dtype).itemsize * width)   # tightly packed
    assert start % np.dtype(dtype).itemsize == 0                        # aligned
    return np.frombuffer(blob, dtype=dtype, count=accessor.count * width,
                         offset=start).reshape(accessor.count, width)


def test_pygltflib_reads_the_accessors_the_skin_needs(scene):
    gltf = pygltflib.GLTF2().load(str(scene["glb"]))
    blob = gltf.binary_blob()
    n = scene["rig"].cage_vertices.shape[0]
    m = scene["rig"].weights.shape[0]
    extras = gltf.asset.extras
    assert (extras["fps"], extras["frames"], extras["units"], extras["up"],
            extras["weights"]) == (FPS, FRAMES.tolist(), scene["units"], scene["up"], 6)
    assert gltf.scenes[gltf.scene].nodes == [0, n + 1, n + 2]
    names = [node.name for node in gltf.nodes]
    assert names == ["box", *joint_names(n), "Mesh", "Cage"]
    skin = gltf.skins[0]
    assert skin.joints == list(range(1, n + 1)) and skin.skeleton == 0
    # Inverse bind matrices: a translation by minus each rest cage vertex, column-major.
    rest = to_gltf(scene["rig"].cage_vertices, up=scene["up"], units=scene["units"])
    ibm = decode(gltf, blob, skin.inverseBindMatrices).reshape(n, 4, 4).transpose(0, 2, 1)
    np.testing.assert_allclose(ibm[:, :3, :3], np.broadcast_to(np.eye(3), (n, 3, 3)))
    np.testing.assert_allclose(ibm[:, :3, 3], -rest, atol=FLOAT32 * np.abs(rest).max())
    for j in range(n):
        np.testing.assert_allclose(gltf.nodes[1 + j].translation, rest[j], atol=1e-12)

    primitive = gltf.meshes[gltf.nodes[n + 1].mesh].primitives[0]
    attributes = primitive.attributes
    assert getattr(attributes, "JOINTS_2", None) is None   # 6 weights: two sets of four
    position = decode(gltf, blob, attributes.POSITION)
    accessor = gltf.accessors[attributes.POSITION]
    np.testing.assert_allclose(accessor.min, position.min(axis=0))
    np.testing.assert_allclose(accessor.max, position.max(axis=0))
    joints = np.hstack([decode(gltf, blob, attributes.JOINTS_0),
                        decode(gltf, blob, attributes.JOINTS_1)])
    weights = np.hstack([decode(gltf, blob, attributes.WEIGHTS_0),
                         decode(gltf, blob, attributes.WEIGHTS_1)])
    assert joints.dtype == np.uint8 and joints.shape == weights.shape == (m, 8)
    assert (weights >= 0).all() and (weights[:, 6:] == 0).all()       # zeros pad the set
    assert np.abs(weights.sum(axis=1, dtype=np.float64) - 1).max() < 1e-6
    np.testing.assert_allclose(weights[:, :6], scene["skin"], atol=1e-7)
    used = scene["skin"] > 0
    assert (joints[:, :6][used] == scene["indices"][used]).all()
    assert (joints[weights == 0] == 0).all()          # glTF: joint 0 for a zero weight
    triangles = decode(gltf, blob, primitive.indices).reshape(-1, 3)
    assert (triangles == scene["rig"].template_faces).all()

    animation = gltf.animations[0]
    assert len(animation.channels) == n
    for channel in animation.channels:
        sampler = animation.samplers[channel.sampler]
        assert channel.target.path == "translation" and sampler.interpolation == "LINEAR"
        times = decode(gltf, blob, sampler.input)[:, 0]
        np.testing.assert_allclose(times, FRAMES / FPS, rtol=1e-7)
        assert gltf.accessors[sampler.input].min == [times.min()]
        keys = decode(gltf, blob, sampler.output)
        j = channel.target.node - 1
        expected = to_gltf(scene["cages"][:, j], up=scene["up"], units=scene["units"])
        np.testing.assert_allclose(keys, expected, atol=FLOAT32 * np.abs(expected).max())

    # The glTF skinning formula on these accessors: sum_k w_k (T_jk(f) B_jk^-1 v).
    keys = np.stack([decode(gltf, blob, animation.samplers[c.sampler].output)
                     for c in animation.channels], axis=1)                      # (F, n, 3)
    local = position[:, None, :] + ibm[joints, :3, 3]                             # (m, 8, 3)
    moved = np.einsum("vk,fvka->fva", weights, local[None] + keys[:, joints])
    back = from_gltf(moved, up=scene["up"], units=scene["units"])
    err = regeneration_error(scene["full"], back)
    assert err["max"] == pytest.approx(scene["max"], abs=FLOAT32 * extent(scene))


def test_cagetrack_reads_back_what_it_wrote(scene):
    got = read_glb_rig(scene["glb"])
    skinned = skinned_positions(scene["indices"], scene["skin"], scene["cages"])
    assert np.abs(got["mesh"] - skinned).max() < FLOAT32 * extent(scene)
    assert np.abs(got["cage"] - scene["cages"]).max() < FLOAT32 * extent(scene)
    assert (got["frames"] == FRAMES).all() and got["fps"] == FPS


def test_a_block_of_frames_is_skinned_as_all_at_once(scene):
    for path, rig, read in ((scene["glb"], GlbRig, read_glb_rig),
                            (scene["usd_rig"], UsdRig, read_usd_rig)):
        whole, rig = read(path), rig(path)
        blocks = [rig.skinned(slice(0, 3)), rig.skinned(slice(3, None))]
        for part in ("mesh", "cage"):
            np.testing.assert_array_equal(np.concatenate([b[part] for b in blocks]),
                                          whole[part])
        assert rig.info.keys() <= whole.keys()


def test_the_report_states_both_files_errors(scene):
    animation = read_animation(scene["animation"])
    errors = rig_file_errors(animation, {"a.usda": scene["usd_rig"], "a.glb": scene["glb"]})
    # The animation stores the cages in float32: its H @ cages is the reference.
    for name in ("a.usda", "a.glb"):
        assert errors[name]["weights"] == 6
        assert errors[name]["max_error"] == pytest.approx(scene["max"],
                                                          abs=FLOAT32 * extent(scene))
        assert errors[name]["rms_error"] == pytest.approx(scene["rms"],
                                                          abs=FLOAT32 * extent(scene))
    assert errors["a.glb"]["bytes"] == scene["glb"].stat().st_size


def test_more_than_256_joints_are_unsigned_shorts(tmp_path):
    rng = np.random.default_rng(0)
    n, m = 300, 40
    rest = rng.normal(size=(n, 3))
    cages = rest + 0.1 * rng.normal(size=(3, n, 3))
    indices = np.sort(rng.choice(n, size=(m, 4)), axis=1)
    skin = np.full((m, 4), 0.25)
    faces = np.array([[0, 1, 2], [2, 3, 0]])
    write_glb(tmp_path / "r.glb", name="r", frames=np.arange(3), fps=30.0, rest_cage=rest,
              cages=cages, cage_faces=faces, indices=indices, skin=skin, mesh_faces=faces)
    gltf = pygltflib.GLTF2().load(str(tmp_path / "r.glb"))
    joints = decode(gltf, gltf.binary_blob(), gltf.meshes[0].primitives[0].attributes.JOINTS_0)
    assert joints.dtype == np.uint16 and (joints == indices).all()
    got = read_glb_rig(tmp_path / "r.glb")
    np.testing.assert_allclose(got["mesh"], skinned_positions(indices, skin, cages), atol=1e-5)


def test_the_glb_container_is_well_formed(scene):
    data = scene["glb"].read_bytes()
    magic, version, length = np.frombuffer(data[:12], dtype="<u4")
    assert (magic, version, length) == (0x46546C67, 2, len(data))
    size, kind = np.frombuffer(data[12:20], dtype="<u4")
    assert kind == 0x4E4F534A and size % 4 == 0
    json.loads(data[20:20 + size])
    bin_size, bin_kind = np.frombuffer(data[20 + size:28 + size], dtype="<u4")
    assert bin_kind == 0x004E4942 and bin_size % 4 == 0 and 28 + size + bin_size == len(data)


def test_bad_skins_are_refused(small_rig, tmp_path):
    n = small_rig.cage_vertices.shape[0]
    m = small_rig.weights.shape[0]
    base = dict(name="b", frames=np.arange(2), fps=10.0, rest_cage=small_rig.cage_vertices,
                cages=np.stack([small_rig.cage_vertices] * 2),
                cage_faces=small_rig.cage_faces, indices=np.zeros((m, 2), dtype=int),
                skin=np.full((m, 2), 0.5), mesh_faces=small_rig.template_faces)
    for write, path in ((write_usd_rig, tmp_path / "b.usda"), (write_glb, tmp_path / "b.glb")):
        with pytest.raises(ValueError, match="weights"):
            write(path, **{**base, "skin": np.full((m, 2), [-0.5, 1.5])})
        with pytest.raises(ValueError):
            write(path, **{**base, "indices": np.zeros((m, 3), dtype=int)})
        with pytest.raises(ValueError, match="fps"):
            write(path, **{**base, "fps": 0.0})
        with pytest.raises(ValueError, match="n vertices"):
            write(path, **{**base, "rest_cage": small_rig.cage_vertices[: n - 1]})
        assert not path.exists()
