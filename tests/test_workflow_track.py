"""The workflow in track mode, end to end on the procedural capture tracked from points:
the chunks chain, the run is scored against the ground truth, the summary says so."""

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from cagetrack.capture import load_capture
from cagetrack.geom import bbox_diagonal
from cagetrack.io import read_mesh
from cagetrack.synth.capture import default_capture

REPO = Path(__file__).resolve().parent.parent
pytestmark = pytest.mark.slow


def snakemake(workdir, capture, *args):
    """The workflow with mean value coordinates: no tets (fTetWild differs from run to
    run), so the same cage and rig on every run. The tracker reads any rig alike; harmonic
    coordinates run end to end in tests/test_workflow.py."""
    return subprocess.run([sys.executable, "-m", "snakemake", "--cores", "2", "-s",
                           str(REPO / "Snakefile"), "--directory", str(workdir), "--config",
                           f"capture={capture}", "frames_per_job=2",
                           "rig={coordinates: mean_value}", *args],
                          capture_output=True, text=True)


@pytest.fixture(scope="module")
def tracked(tmp_path_factory):
    root = tmp_path_factory.mktemp("track")
    capture = default_capture(root / "capture", track_from="points").parent
    proc = snakemake(root / "work", capture)
    assert proc.returncode == 0, proc.stderr[-3000:]
    return root / "work", capture


def untracked_error_pct(capture):
    """RMS distance of the template's vertices to every frame's truth, % of the
    template's bounding-box diagonal."""
    cap = load_capture(capture)
    template = read_mesh(cap.template_path)[0]
    squares = [np.sum((read_mesh(cap.truth_path(f))[0] - template) ** 2, axis=1)
               for f in cap.frames]
    return 100 * np.sqrt(np.mean(squares)) / bbox_diagonal(template)


def test_tracked_run_is_scored_against_the_ground_truth(tracked):
    workdir, capture = tracked
    out = workdir / "results" / "synthetic"
    summary = json.loads((out / "summary.json").read_text())
    assert summary["mode"] == "track"
    assert "constraint_fraction" not in summary and summary["track_options"]
    # The capsule is a tube bending 14 degrees a frame: a turn about its own axis changes
    # no cloud, so the vertex error is far above the surface's. The track follows the
    # bend, most of the error left untracked (the template against every frame): the
    # twist it cannot see is the rest. Crane's figures are in tests/test_track.py.
    assert 0 < summary["rms_error_pct_diag"] < 0.3 * untracked_error_pct(capture)
    assert summary["silhouette_overlap_error"] < 0.02
    assert summary["track_options"]["samples"] == 1500
    assert summary["error_by_tenth_pct_diag"]["last_tenth"] >= 0
    tracking = summary["tracking"]
    assert tracking["reconstruction"]["kind"] == "surface"     # decided from the clouds
    assert tracking["reconstruction"]["source"] == "auto"
    assert 0 <= tracking["misfit_mean"] <= tracking["misfit_max"]
    assert set(tracking["recovered_frames"]) <= set(tracking["lost_frames"])
    metrics = (out / "metrics.csv").read_text().splitlines()
    assert metrics[0].endswith(",tracking_misfit") and not metrics[1].endswith(",")
    assert sorted(p.name for p in (out / "track").iterdir()) == [
        "cages_0000-0001.h5", "cages_0002-0003.h5", "cages_0004-0005.h5"]
    assert not (out / "fit").exists()
    page = (out / "report" / "index.html").read_text()
    assert "track: every frame" in page and 'href="player.html"' in page


def test_forcerun_track_redoes_the_chain(tracked):
    workdir, capture = tracked
    proc = snakemake(workdir, capture, "-n", "--forcerun", "track", "--quiet", "rules")
    assert proc.returncode == 0, proc.stderr[-2000:]
    jobs = dict(line.split()[:2] for line in proc.stdout.splitlines()
                if len(line.split()) == 2 and line.split()[1].isdigit())
    assert jobs.get("track") == "3", proc.stdout
