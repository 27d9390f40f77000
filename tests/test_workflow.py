"""End to end: the Snakemake workflow on the embedded synthetic capture."""

import json
import re
import shutil
import subprocess
import sys
from pathlib import Path

import jsonschema
import numpy as np
import pytest
import yaml

from conftest import run_workflow as snakemake

from cagetrack.fit import FRACTIONS, read_accuracy_curve
from cagetrack.io import read_mesh

REPO = Path(__file__).resolve().parent.parent


@pytest.mark.slow
def test_summary_follows_schema_and_is_accurate(synthetic_run):
    out = synthetic_run / "results" / "synthetic"
    summary = json.loads((out / "summary.json").read_text())
    with open(REPO / "schemas" / "summary.schema.yaml") as fh:
        jsonschema.validate(summary, yaml.safe_load(fh))
    assert summary["frames"] == 6 and summary["cameras"] == 4
    assert summary["model_vertices"] == 818
    assert abs(summary["cage_vertices"] - 141) <= 14
    # 5% of the vertices, but at least 3 per cage vertex (PER_CAGE_VERTEX): on this small
    # template the second decides.
    s = max(round(0.05 * 818), 3 * summary["cage_vertices"])
    assert summary["constraint_fraction"] == s / 818
    # A bending limb is fitted to about 1% of its size.
    assert 0 < summary["rms_error_pct_diag"] < 1.5
    assert summary["silhouette_overlap_error"] < 0.1
    # The rig exports, read back as clients skin them: 16 weights replay these 6 frames
    # of a bending limb to well under 0.01 % of its size.
    assert set(summary["rig_files"]) == {"cage_rig.usda", "cage_rig.glb"}
    for rig_file in summary["rig_files"].values():
        assert rig_file["weights"] == 16 and rig_file["bytes"] > 0
        assert rig_file["max_error_pct_diag"] < 0.01
    assert summary["rig_checks"]["max_row_sum_error"] < 1e-9
    assert summary["rig_checks"]["linear_precision_error_pct_diag"] < 0.05
    assert set(summary["seconds"]) >= {"prepare_cage", "rig", "fit", "regenerate", "score",
                                       "report"}
    assert all(v > 0 for v in summary["seconds"].values())


@pytest.mark.slow
def test_outputs_per_frame(synthetic_run):
    out = synthetic_run / "results" / "synthetic"
    rows = (out / "metrics.csv").read_text().splitlines()
    assert rows[0].split(",")[0] == "frame" and len(rows) == 7
    assert len(list((out / "regenerated").glob("*/mesh_*.ply"))) == 6
    assert (out / "export" / "cage_animation.h5").stat().st_size > 0
    html = (out / "report" / "index.html").read_text()
    assert "silhouette overlap error" in html and "data:image/png;base64," in html
    assert not (synthetic_run / "results" / "synthetic" / "capture" / "results").exists()


def job_counts(text):
    """The 'Job stats' table of a dry run, as {rule: count}."""
    lines = text.splitlines()
    start = next(i for i, line in enumerate(lines) if line.startswith("Job stats"))
    counts = {}
    for line in lines[start + 3:]:
        words = line.split()
        if len(words) != 2 or words[0] == "total":
            break
        counts[words[0]] = int(words[1])
    return counts


@pytest.mark.slow
def test_rerun_is_a_no_op_and_forcerun_fit_reruns_only_downstream(synthetic_run):
    proc = snakemake(synthetic_run, "-n")
    assert proc.returncode == 0 and "Nothing to be done" in proc.stdout + proc.stderr
    proc = snakemake(synthetic_run, "-n", "--forcerun", "fit")
    assert proc.returncode == 0, proc.stderr
    counts = job_counts(proc.stdout + proc.stderr)
    assert counts == {"fit": 1, "regenerate": 1, "score": 1, "export": 1, "player": 1,
                      "report": 1, "all": 1}


@pytest.mark.slow
def test_the_accuracy_curve_passes_through_the_runs_own_fit(synthetic_run, tmp_path):
    out = synthetic_run / "results" / "synthetic"
    # The default run has no accuracy curve: the job is not scheduled.
    assert not (out / "fit" / "accuracy_curve.json").exists()
    assert not (synthetic_run / "benchmarks" / "synthetic" / "accuracy_curve.tsv").exists()
    work = tmp_path / "work"
    shutil.copytree(synthetic_run, work, symlinks=True)
    asked = ("--config", "report={accuracy_curve: true}")
    proc = snakemake(work, "-n", *asked)
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert job_counts(proc.stdout + proc.stderr) == {"accuracy_curve": 1, "report": 1,
                                                     "all": 1}
    proc = snakemake(work, *asked)
    assert proc.returncode == 0, proc.stderr[-3000:]
    out = work / "results" / "synthetic"
    curve = read_accuracy_curve(out / "fit" / "accuracy_curve.json")
    summary = json.loads((out / "summary.json").read_text())
    # Every frame of the 6 (fewer than report.accuracy_frames), every share of Fig. 5 (the
    # run's 5 % among them); below 3 per cage vertex a share gets 3 per cage vertex.
    assert curve["frames"] == list(range(6)) and curve["sequence_frames"] == 6
    assert [r["fraction"] for r in curve["rows"]] == list(FRACTIONS)
    least = 3 * summary["cage_vertices"]
    assert curve["minimum_constraints"] == least
    for row in curve["rows"]:
        assert row["constraints"] == max(round(row["fraction"] * 818), least)
    assert curve["rows"][-1]["constraint_fraction"] == 1.0
    # At the run's share it is the run's fit: the same constraints, weight and errors.
    # The scores measure the exported float32 cages' meshes: with harmonic weights
    # (summing to one) a vertex moves by at most float32's rounding of the cage.
    (own,) = [r for r in curve["rows"] if r["fraction"] == 0.05]
    assert own["constraint_fraction"] == summary["constraint_fraction"]
    assert own["laplacian_weight"] == summary["laplacian_weight"]
    assert own["rms_error_pct_diag"] == pytest.approx(summary["rms_error_pct_diag"], rel=1e-5)
    rounding = np.finfo(np.float32).eps * np.abs(read_mesh(out / "cage" / "cage.obj")[0]).max()
    assert own["max_error"] == pytest.approx(summary["max_error"], abs=rounding)
    html = (out / "report" / "index.html").read_text()
    assert ('<section id="accuracy"><h2>Accuracy against the share of constraints '
            "(Fig. 5)</h2>") in html
    assert html.count("this run&#39;s share") == sum(
        r["constraints"] == own["constraints"] for r in curve["rows"])
    assert "<th>this run, every frame</th>" in html


def test_lint_is_clean():
    """No lint but the one we answer by design: the rules' software is the Python
    environment cagetrack is installed in (pip, see pyproject.toml), not a conda
    environment or container per rule, which this project cannot test."""
    proc = subprocess.run([sys.executable, "-m", "snakemake", "--lint", "-s",
                           str(REPO / "Snakefile")], capture_output=True, text=True, cwd=REPO)
    text = proc.stdout + proc.stderr
    blocks = re.split(r"\n(?=Lints for )", text)
    lints = [b for b in blocks if b.startswith("Lints for ")]
    assert lints, text
    for block in lints:
        assert block.startswith("Lints for rule "), block
        messages = re.findall(r"^    \* (.+)$", block, flags=re.M)
        assert messages == ["Specify a conda environment or container for each rule.:"], block


def test_code_is_lint_clean():
    """ruff on the library, the stages and the tests; snakefmt on the workflow."""
    ruff = subprocess.run([sys.executable, "-m", "ruff", "check", "cagetrack", "stages",
                           "tests"], capture_output=True, text=True, cwd=REPO)
    assert ruff.returncode == 0, ruff.stdout[-3000:]
    fmt = subprocess.run([sys.executable, "-m", "snakefmt", "--check", "Snakefile", "rules"],
                         capture_output=True, text=True, cwd=REPO)
    assert fmt.returncode == 0, fmt.stderr[-3000:]
