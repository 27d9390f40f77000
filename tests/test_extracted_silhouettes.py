"""A capture with images and backgrounds but no silhouettes (the paper's own input): the
silhouettes are cut from the images, through the check, the scores and the tracker."""

import json
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml
from conftest import surface_rms
from test_track import procedural_track_capture, run_track

from cagetrack.capture.folder import load_capture
from cagetrack.capture.masks import read_observed
from cagetrack.io.images import read_mask
from cagetrack.io.meshio import read_mesh
from cagetrack.score.scoring import score_frames

REPO = Path(__file__).resolve().parent.parent


@pytest.fixture(scope="module")
def unsilhouetted(tmp_path_factory):
    """A capture to track from silhouettes with its silhouettes taken away (kept aside
    under ``given/`` to compare with), a mean value rig and the stage's capture.json."""
    root, cap, rig = procedural_track_capture(tmp_path_factory.mktemp("nosil"), cameras=4,
                                              width=160, height=120,
                                              track_from="silhouettes")
    doc = yaml.safe_load((cap / "capture.yaml").read_text())
    pattern = doc.pop("silhouettes")
    (cap / "capture.yaml").write_text(yaml.safe_dump(doc, sort_keys=False))
    for path in sorted(cap.glob(pattern.replace("{camera}", "*").replace("{frame:04d}",
                                                                            "*"))):
        target = root / "given" / path.relative_to(cap)
        target.parent.mkdir(parents=True, exist_ok=True)
        shutil.move(path, target)
    return root, cap, rig, pattern


def test_the_check_passes_on_images_and_backgrounds(unsilhouetted, tmp_path):
    _, cap, _, _ = unsilhouetted
    out = tmp_path / "capture.json"
    proc = subprocess.run([sys.executable, str(REPO / "stages" / "check_capture.py"),
                           "--capture", str(cap), "--out", str(out)],
                          capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr[-2000:]
    info = json.loads(out.read_text())
    assert (info["silhouettes"], info["images"], info["mode"]) == (False, True, "track")


def test_cut_silhouettes_are_the_rendered_ones_and_score_the_truth(unsilhouetted):
    root, cap, _, pattern = unsilhouetted
    capture = load_capture(cap)
    cameras = capture.load_cameras()
    given, cut = {}, {}
    for cam in cameras:
        for f in capture.frames:
            given[f, cam.name] = read_mask(root / "given" /
                                           pattern.format(camera=cam.name, frame=f))
            cut[f, cam.name] = read_observed(capture, cam, f)
    missing = sum((given[v] & ~cut[v]).sum() for v in given)
    extra = max((cut[v] & ~given[v]).sum() for v in given)
    # Nothing but the subject is cut (a pixel at most, at an edge); where the shaded limb
    # has the background's colour (one camera, the bent frames) pixels are missed: 1.3 %
    # of all, 2 % allowed.
    assert extra <= 1 and missing < 0.02 * sum(g.sum() for g in given.values())
    # Scored against the cut silhouettes, the truth's error is exactly their difference
    # from the rendered ones (the truth renders as the given silhouettes).
    truth = np.stack([capture.read_truth(f, expect_vertices=818) for f in capture.frames])
    faces = read_mesh(capture.template_path)[1]
    _, rows = score_frames(capture, cameras, capture.frames, truth, truth, faces)
    assert len(rows) == len(given)
    for r in rows:
        view = r["frame"], r["camera"]
        assert r["silhouette_overlap_error"] == pytest.approx(
            (given[view] ^ cut[view]).sum() / cut[view].sum(), abs=1e-12)


def test_tracks_from_cut_silhouettes(unsilhouetted, tmp_path):
    root, cap, rig, _ = unsilhouetted
    frames, cages = run_track(root, tmp_path / "cages.h5", "0-5")
    np.testing.assert_array_equal(frames, np.arange(6))
    truth = [read_mesh(cap / "meshes" / f"mesh_{k:04d}.obj")[0] for k in range(6)]
    errors = [surface_rms(rig, c, v) for c, v in zip(cages, truth)]
    start = surface_rms(rig, rig.cage_vertices, truth[-1])
    # As from the given silhouettes (tests/test_track.py), the cut ones missing a few
    # pixels: at most 0.010 here.
    assert max(errors) < 0.02 and errors[-1] < 0.5 * start, (errors, start)
