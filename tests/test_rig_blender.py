"""Blender plays the rig exports: each file imported headless (tests/blender_client.py,
one Blender process per file), its evaluated mesh against H @ cages at every frame, a
joint moved and keyed as an animator would, the frame range and rate.

Skipped where bpy is not installed (``pip install -e '.[blender]'``), except under
``CAGETRACK_REQUIRE_BLENDER=1`` (CI), where a missing Blender fails them."""

import importlib.util
import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from rig_scenes import FPS, FRAMES, write_scene

from cagetrack.export.usd_rig import joint_names

CLIENT = Path(__file__).with_name("blender_client.py")
HAVE_BLENDER = importlib.util.find_spec("bpy") is not None
REQUIRED = os.environ.get("CAGETRACK_REQUIRE_BLENDER") == "1"
pytestmark = pytest.mark.skipif(not HAVE_BLENDER and not REQUIRED,
                                reason="bpy is not installed (pip install -e '.[blender]')")
# Blender evaluates in float32 from float32 files: a few units in the 7th digit.
FLOAT32 = 2e-6
# Blender is Z-up: what it makes of a capture's axes (USD and glTF alike).
TO_BLENDER = {"y": np.array([[1.0, 0, 0], [0, 0, -1], [0, 1, 0]]), "z": np.eye(3),
              "x": np.array([[0.0, -1, 0], [0, 0, -1], [1, 0, 0]])}
METRES = {"m": 1.0, "cm": 0.01}


def to_blender(points, up, units):
    return np.asarray(points) @ (TO_BLENDER[up].T * METRES[units])


def run_blender(scene, path, edit, tmp_path):
    if not HAVE_BLENDER:
        pytest.fail("CAGETRACK_REQUIRE_BLENDER=1 but bpy is not installed")
    out = tmp_path / f"{path.suffix[1:]}.npz"
    request = tmp_path / f"{path.suffix[1:]}.json"
    request.write_text(json.dumps({"file": str(path), "fps": FPS, "frames": FRAMES.tolist(),
                                   "edit": edit, "out": str(out)}))
    proc = subprocess.run([sys.executable, str(CLIENT), str(request)], capture_output=True,
                          text=True, timeout=300, cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr[-3000:]
    got = dict(np.load(out))
    got["info"] = json.loads(str(got["info"]))
    return got


@pytest.fixture(scope="module", params=[("y", "m"), ("z", "cm")], ids=["y-up m", "z-up cm"])
def scene(request, small_rig, tmp_path_factory):
    up, units = request.param
    folder = tmp_path_factory.mktemp("blender")
    scene = write_scene(folder, small_rig, up=up, units=units)
    # The edit: the joint with the most influence, moved at the middle frame by a tenth
    # of the cage's size along every axis.
    joint = int(np.bincount(scene["indices"].ravel(), weights=scene["skin"].ravel()).argmax())
    size = np.ptp(small_rig.cage_vertices, axis=0).max()
    offset = to_blender(0.1 * size * np.array([1.0, -0.5, 0.7]), up, units)
    edit = {"joint": joint_names(small_rig.cage_vertices.shape[0])[joint],
            "frame": int(FRAMES[4]), "offset": offset.tolist()}
    runs = {kind: run_blender(scene, scene[kind], edit, folder) for kind in ("usd_rig", "glb")}
    return {**scene, "up": up, "units": units, "joint": joint, "edit": edit, "runs": runs}


@pytest.mark.parametrize("kind", ["usd_rig", "glb"])
def test_blender_plays_every_frame_within_the_stated_error(scene, kind):
    got = scene["runs"][kind]
    expected = to_blender(scene["full"], scene["up"], scene["units"])
    scale = np.abs(expected).max()
    assert got["mesh"].shape == expected.shape
    # Blender's linear blend skinning is the skin's regeneration ...
    skinned = np.einsum("vk,fvka->fva", scene["skin"], scene["cages"][:, scene["indices"]])
    assert np.abs(got["mesh"] - to_blender(skinned, scene["up"], scene["units"])).max() \
        < FLOAT32 * scale
    # ... so it is off H by the error the report states, and no more.
    d = np.linalg.norm(got["mesh"] - expected, axis=2)
    stated = scene["max"] * METRES[scene["units"]]
    assert d.max() <= stated + FLOAT32 * scale
    assert d.max() > 0.5 * stated        # the frames are the bent ones, not the rest pose


@pytest.mark.parametrize("kind", ["usd_rig", "glb"])
def test_moving_a_joint_moves_the_mesh_by_its_weights(scene, kind):
    got = scene["runs"][kind]
    moved = got["after"] - got["before"]
    weight = np.zeros(scene["indices"].shape[0])
    rows, cols = np.nonzero(scene["indices"] == scene["joint"])
    weight[rows] = scene["skin"][rows, cols]
    predicted = weight[:, None] * np.asarray(scene["edit"]["offset"])
    assert np.abs(moved - predicted).max() < FLOAT32 * np.abs(got["before"]).max()
    assert (weight > 0.1).sum() > 5 and (weight == 0).sum() > 5   # some move, some do not
    # Only the keyed frame changed: the frames before and after still play as before.
    np.testing.assert_allclose(got["before"], got["mesh"][4], atol=1e-9)


@pytest.mark.parametrize("kind", ["usd_rig", "glb"])
def test_frame_range_rate_and_objects(scene, kind):
    info = scene["runs"][kind]["info"]
    assert info["fps"] == FPS
    assert info["frame_range"] == [int(FRAMES[0]), int(FRAMES[-1])]
    # The keys sit on the capture's frame numbers, the gap (13) included.
    assert info["key_frames"] == pytest.approx(FRAMES.astype(float).tolist())
    n = scene["cages"].shape[1]
    assert sorted(info["bones"]) == joint_names(n)
    # A vertex group per joint the mesh's skin uses (the USD importer leaves out the rest).
    used = np.unique(scene["indices"][scene["skin"] > 0]).size
    assert used <= info["vertex_groups"] <= n and info["modifiers"] == ["ARMATURE"]
    assert info["objects"]["Mesh"] == info["objects"]["Cage"] == "MESH"
