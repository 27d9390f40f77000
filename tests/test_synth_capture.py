"""synth_capture end to end: the tiny procedural capture to track from a visual hull and
from a stereo cloud (6 frames, 4 cameras, 160x120)."""

import os
import subprocess
import sys
from pathlib import Path

import cv2
import numpy as np
import pytest
import yaml

from cagetrack.capture.folder import load_capture, missing_files
from cagetrack.capture.observations import read_observation
from cagetrack.io.images import read_mask
from cagetrack.io.pointcloud import read_points
from cagetrack.synth.hull import in_silhouettes

REPO = Path(__file__).resolve().parent.parent
KINDS = ("visual-hull", "stereo")
pytestmark = pytest.mark.slow


def synth(out, *args):
    # One BLAS thread, as the workflow runs its stages: the projections' small matrix
    # products are many times slower with threads contending for two cores.
    proc = subprocess.run([sys.executable, str(REPO / "stages" / "synth_capture.py"),
                           "--out", str(out), *args], capture_output=True, text=True,
                          env={**os.environ, "OMP_NUM_THREADS": "1"})
    assert proc.returncode == 0, proc.stderr[-2000:]
    return out


def contents(folder):
    """{relative path: bytes} of every file under ``folder``."""
    return {p.relative_to(folder).as_posix(): p.read_bytes()
            for p in sorted(folder.rglob("*")) if p.is_file()}


@pytest.fixture(scope="module", params=KINDS)
def capture(request, tmp_path_factory):
    kind = request.param
    return kind, synth(tmp_path_factory.mktemp(kind) / "capture", "--track-from", kind)


def test_the_capture_is_complete_and_loads(capture):
    kind, folder = capture
    cap = load_capture(folder)
    assert cap.mode == "track" and cap.frames == list(range(6))
    assert {"template", "ground_truth", "silhouettes", "reconstructions"} <= cap.manifest.keys()
    cams = cap.load_cameras()
    assert len(cams) == 4 and (cams[0].width, cams[0].height) == (160, 120)
    assert missing_files(cap, [c.name for c in cams]) == []
    assert sorted(p.name for p in (folder / "recon").iterdir()) == \
        [f"points_{f:04d}.ply" for f in range(6)]


def test_the_clouds_have_no_normals(capture):
    kind, folder = capture
    cap = load_capture(folder)
    for frame in cap.frames:
        path = cap.reconstruction_path(frame)
        assert b"property float nx" not in path.read_bytes()[:400]
        points, normals = read_points(path)
        assert normals is None and points.shape == (20000, 3)
        assert read_observation(path)[1] is None


def test_the_clouds_agree_with_the_silhouettes_written(capture):
    kind, folder = capture
    cap = load_capture(folder)
    cams = cap.load_cameras()
    for frame in (0, 5):
        # A hull point is within a pixel's diagonal of a set pixel: inside the masks grown
        # by one pixel. Stereo points lie on the surface but for the 1 % of outliers and
        # a few noisy ones at the edges.
        grown = [cv2.dilate(read_mask(cap.image_path("silhouettes", c.name, frame))
                            .astype(np.uint8), np.ones((3, 3), np.uint8)).astype(bool)
                 for c in cams]
        points, _ = read_points(cap.reconstruction_path(frame))
        inside = in_silhouettes(points, grown, cams).mean()
        assert inside == 1.0 if kind == "visual-hull" else inside > 0.98


def test_the_same_seed_gives_the_same_bytes(capture, tmp_path):
    kind, folder = capture
    again = synth(tmp_path / "again", "--track-from", kind)
    assert contents(again) == contents(folder)
    other = contents(synth(tmp_path / "other", "--track-from", kind, "--seed", "1"))
    first = contents(folder)
    assert other["recon/points_0002.ply"] != first["recon/points_0002.ply"]
    assert {k: v for k, v in other.items() if not k.startswith("recon/")} == \
        {k: v for k, v in first.items() if not k.startswith("recon/")}


def test_options_reach_the_clouds(tmp_path):
    folder = synth(tmp_path / "c", "--track-from", "visual-hull", "--frames", "2",
                   "--points-per-frame", "500", "--hull-voxels", "60")
    doc = yaml.safe_load((folder / "capture.yaml").read_text())
    assert doc["reconstructions"] == "recon/points_{frame:04d}.ply"
    assert read_points(folder / "recon" / "points_0001.ply")[0].shape == (500, 3)
    proc = subprocess.run([sys.executable, str(REPO / "stages" / "synth_capture.py"),
                           "--out", str(tmp_path / "d"), "--track-from", "stereo",
                           "--outliers", "1.5"], capture_output=True, text=True)
    assert proc.returncode == 2 and "outliers must be in [0, 1)" in proc.stderr


def test_ragged_silhouettes_are_written_and_carved_from(tmp_path):
    plain = synth(tmp_path / "plain", "--track-from", "visual-hull", "--frames", "2",
                  "--hull-voxels", "60")
    ragged = synth(tmp_path / "ragged", "--track-from", "visual-hull", "--frames", "2",
                   "--hull-voxels", "60", "--ragged-silhouettes")
    name = "cam0/silhouette_0001.png"
    truth, cut = read_mask(plain / name), read_mask(ragged / name)
    assert 0 < (truth != cut).sum() < 0.2 * truth.sum()
    # The hull is carved from the ragged silhouettes: its points lie inside them (grown
    # by a pixel, as above), not inside the true ones.
    cap = load_capture(ragged)
    cams = cap.load_cameras()
    points, _ = read_points(cap.reconstruction_path(1))
    for folder, share in ((ragged, 1.0), (plain, None)):
        grown = [cv2.dilate(read_mask(folder / f"{c.name}/silhouette_0001.png")
                            .astype(np.uint8), np.ones((3, 3), np.uint8)).astype(bool)
                 for c in cams]
        inside = in_silhouettes(points, grown, cams).mean()
        assert inside == 1.0 if share else inside < 1.0
    assert contents(synth(tmp_path / "again", "--track-from", "visual-hull", "--frames", "2",
                          "--hull-voxels", "60", "--ragged-silhouettes")) == contents(ragged)
