"""The accuracy curve (the paper's Fig. 5, cagetrack.fit.curve) on the small rig, against
what least squares guarantees: no cage sequence beats the subspace optimum, which a fit of
every vertex without the prior reaches, and a truth the fit's energy holds exactly is
recovered at every share."""

import json
import subprocess
import sys
from pathlib import Path

import jsonschema
import numpy as np
import pytest

from cagetrack.errors import InputError
from cagetrack.fit import (FRACTIONS, FitOptions, accuracy_curve, constraint_count,
                           least_constraints, read_accuracy_curve, write_accuracy_curve)
from cagetrack.geom.mesh import bbox_diagonal
from cagetrack.synth.capture import default_capture

PAPER = FitOptions(rotations=False)


def moved_cages(rig, frames, seed):
    """The rest cage with every vertex moved at random, per frame (not rigid)."""
    rng = np.random.default_rng(seed)
    return rig.cage_vertices + rng.normal(scale=0.05, size=(frames,) + rig.cage_vertices.shape)


def subspace_rms(rig, frames):
    """The least RMS vertex error of any cages: the least-squares fit of every vertex."""
    h = rig.weights
    cages = np.stack([np.linalg.lstsq(h, v, rcond=None)[0] for v in frames])
    return np.sqrt(np.mean(np.sum((h @ cages - frames) ** 2, axis=2)))


@pytest.mark.parametrize("strategy", ["random", "even"])
def test_a_truth_in_the_cage_subspace_is_recovered_at_every_share_without_the_prior(
        small_rig, strategy):
    # Least squares of an exact system: H[S] has full column rank from the least count on.
    frames = small_rig.weights @ moved_cages(small_rig, 3, seed=0)
    rows = accuracy_curve(small_rig, frames, strategy=strategy, seed=0, weight=0.0,
                          options=PAPER)
    assert [r["fraction"] for r in rows] == list(FRACTIONS)
    assert rows[-1]["constraints"] == small_rig.weights.shape[0]
    for r in rows:
        assert r["max_error_pct_diag"] < 1e-6, r


def test_a_translated_rest_pose_is_recovered_at_every_share_with_the_weight_chosen(small_rig):
    # L annihilates translations and L @ rest = delta: both terms of eq. 3 vanish at the
    # truth whatever the weight, with the rotation-aware prior too.
    shifts = np.array([[0.0, 0.0, 0.0], [0.3, -0.1, 0.2], [-0.2, 0.4, 0.1]])
    frames = small_rig.template_vertices + shifts[:, None]
    rows = accuracy_curve(small_rig, frames, fractions=(0.1, 0.5, 1.0), strategy="even",
                          seed=0, weight="auto", calibration=frames)
    assert [r["weight_choice"] for r in rows] == ["heldout", "heldout", "loo"]
    for r in rows:
        assert r["max_error_pct_diag"] < 1e-6, r


@pytest.mark.parametrize("weight", [0.0, 0.1, "auto"])
def test_no_share_beats_the_subspace_optimum_and_every_vertex_without_prior_reaches_it(
        small_rig, weight):
    rng = np.random.default_rng(3)
    cages = moved_cages(small_rig, 4, seed=2)
    frames = small_rig.weights @ cages + rng.normal(scale=0.01, size=(4,) +
                                                   small_rig.template_vertices.shape)
    diag = bbox_diagonal(small_rig.template_vertices)
    floor = subspace_rms(small_rig, frames)
    rows = accuracy_curve(small_rig, frames, strategy="random", seed=1, weight=weight,
                          options=PAPER, calibration=frames[:2])
    for r in rows:
        assert r["rms_error"] >= floor * (1 - 1e-9), r
        assert r["max_error"] >= r["rms_error"]
        assert r["rms_error_pct_diag"] == pytest.approx(100 * r["rms_error"] / diag)
        assert r["max_error_pct_diag"] == pytest.approx(100 * r["max_error"] / diag)
    if weight == 0.0:
        assert rows[-1]["rms_error"] == pytest.approx(floor, rel=1e-9)
    else:
        # Noise off the subspace: the prior pulls the fit away from the optimum.
        assert rows[-1]["rms_error"] > floor * (1 + 1e-6)


def test_shares_below_the_least_count_get_it_and_one_plan(small_rig):
    m = small_rig.weights.shape[0]
    least = least_constraints(small_rig)
    low = [f for f in FRACTIONS if constraint_count(m, f) < least]
    assert len(low) >= 2                                   # the small rig has such shares
    frames = small_rig.weights @ moved_cages(small_rig, 2, seed=4)
    rows = accuracy_curve(small_rig, frames, strategy="random", seed=0, weight=0.1,
                          options=PAPER)
    below = [r for r in rows if r["fraction"] in low]
    assert {r["constraints"] for r in below} == {least}
    assert {(r["rms_error"], r["max_error"]) for r in below} == {(below[0]["rms_error"],
                                                                 below[0]["max_error"])}
    for r in rows:
        assert r["constraints"] == constraint_count(m, r["fraction"], least)
        assert r["constraint_fraction"] == r["constraints"] / m
        assert r["laplacian_weight"] == 0.1 and r["weight_choice"] == "fixed"


def test_the_temporal_smoothing_joins_consecutive_frames_only(small_rig):
    # Two frames far apart in the sequence are not smoothed together: each is fitted as
    # alone; side by side they would be pulled toward each other.
    frames = small_rig.weights @ moved_cages(small_rig, 2, seed=5)
    options = FitOptions(rotations=False, temporal_weight=1.0)
    kw = {"strategy": "even", "seed": 0, "weight": 0.0, "fractions": (1.0,)}
    apart = accuracy_curve(small_rig, frames, positions=np.array([0, 10]), options=options,
                           **kw)
    together = accuracy_curve(small_rig, frames, positions=np.array([0, 1]),
                              options=options, **kw)
    assert apart[0]["max_error_pct_diag"] < 1e-6
    assert together[0]["max_error_pct_diag"] > 1e-3


def test_frames_of_another_mesh_are_refused(small_rig):
    with pytest.raises(ValueError, match="frames must be"):
        accuracy_curve(small_rig, small_rig.template_vertices[None, :-1], strategy="even",
                       seed=0, weight=0.1)


def curve_document(rows):
    return {"capture": "small", "units": "m", "frames": [0, 1], "sequence_frames": 2,
            "calibration_frames": [], "template_diagonal": 1.2, "strategy": "even",
            "seed": 0, "laplacian_weight": 0.1, "options": {"rotations": False},
            "minimum_constraints": 78, "rows": rows}


def test_the_file_is_written_checked_and_read_back(small_rig, tmp_path):
    frames = small_rig.weights @ moved_cages(small_rig, 2, seed=6)
    rows = accuracy_curve(small_rig, frames, fractions=(0.5, 1.0), strategy="even", seed=0,
                          weight=0.1, options=PAPER)
    path = tmp_path / "accuracy_curve.json"
    write_accuracy_curve(path, curve_document(rows))
    back = read_accuracy_curve(path)
    assert back["format"] == "accuracy_curve" and back["format_version"] == 1
    assert back["rows"] == rows
    with pytest.raises(jsonschema.ValidationError):
        write_accuracy_curve(tmp_path / "bad.json", curve_document([]))
    assert not (tmp_path / "bad.json").exists()


@pytest.mark.parametrize("change,message", [
    ({"format_version": 2}, "expected 'accuracy_curve' version 1"),
    ({"rows": [{"fraction": 2.0}]}, "rows/0"),
])
def test_a_file_of_another_version_or_shape_is_refused_naming_it(tmp_path, change, message):
    document = {"format": "accuracy_curve", "format_version": 1,
                **curve_document([{"fraction": 1.0}]), **change}
    path = tmp_path / "accuracy_curve.json"
    path.write_text(json.dumps(document))
    with pytest.raises(InputError, match=message) as err:
        read_accuracy_curve(path)
    assert str(path) in str(err.value)


def test_the_stage_refuses_a_capture_to_track_in_one_line_naming_it(tmp_path):
    manifest = default_capture(tmp_path / "capture", frames=2, cameras=1,
                               track_from="silhouettes")
    info = tmp_path / "capture.json"
    info.write_text(json.dumps({"root": str(manifest.parent)}))
    stage = Path(__file__).resolve().parent.parent / "stages" / "accuracy_curve.py"
    proc = subprocess.run([sys.executable, str(stage), "--rig", str(tmp_path / "rig.h5"),
                           "--capture-json", str(info), "--out", str(tmp_path / "curve.json")],
                          capture_output=True, text=True)
    assert proc.returncode == 2
    assert proc.stderr.splitlines() == [
        f"error: {manifest}: has no meshes: the accuracy curve measures fits to meshes "
        "(fit mode)"]
    assert not (tmp_path / "curve.json").exists()
