"""A capture's files are the inputs of the jobs that read them: editing one frame reruns
the chunk that frame is in and what depends on it, and nothing else."""

import json
import re
import subprocess
import sys
from pathlib import Path

import cv2
import pytest

from cagetrack.cage.motion import motion_frames
from cagetrack.capture.frames import evenly_spaced

REPO = Path(__file__).resolve().parent.parent
pytestmark = pytest.mark.slow
FRAMES, PER_JOB, CALIBRATION = 36, 18, 4
# A block of Snakemake's output per job: "rule fit:" (or "localcheckpoint ...:") and its
# indented lines, which name the chunk.
JOB = re.compile(r"^(?:local)?(?:rule|checkpoint) (\w+):\n((?:    .*\n)*)", re.M)


def snakemake(workdir, capture, *args):
    # --workflow-profile none: the counts below are this test's settings alone.
    return subprocess.run(
        [sys.executable, "-m", "snakemake", "--cores", "2", "-s", str(REPO / "Snakefile"),
         "--workflow-profile", "none", "--directory", str(workdir), "--config",
         f"capture={capture}", f"frames_per_job={PER_JOB}", "rig={coordinates: mean_value}",
         f"fit={{calibration_frames: {CALIBRATION}}}", *args],
        capture_output=True, text=True)


def jobs_run(text):
    """{"rule" or "rule[chunk]"} of the jobs a Snakemake run printed."""
    ran = set()
    for name, body in JOB.findall(text):
        chunk = re.search(r"wildcards: chunk=(\S+)", body)
        ran.add(f"{name}[{chunk.group(1)}]" if chunk else name)
    return ran


@pytest.fixture(scope="module")
def first_run(tmp_path_factory):
    """A capture of FRAMES frames and the workflow run on it once: (capture, workdir)."""
    root = tmp_path_factory.mktemp("honest")
    capture = root / "capture"
    proc = subprocess.run([sys.executable, str(REPO / "stages" / "synth_capture.py"),
                           "--out", str(capture), "--frames", str(FRAMES)],
                          capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr[-2000:]
    work = root / "work"
    proc = snakemake(work, capture)
    assert proc.returncode == 0, proc.stderr[-3000:]
    return capture, work


def test_mean_value_coordinates_need_no_tets(first_run):
    # The run above is one with mean value coordinates (before any edit below).
    out = first_run[1] / "results" / "synthetic"
    summary = json.loads((out / "summary.json").read_text())
    assert summary["coordinates"] == "mean_value"
    assert summary["rms_error_pct_diag"] < 1.0
    assert not (out / "cage" / "tetmesh.h5").exists()


def test_editing_one_frame_reruns_its_chunk_and_what_depends_on_it(first_run):
    capture, work = first_run
    out = work / "results" / "synthetic"
    first, second = "0000-0017", "0018-0035"
    assert sorted(p.name for p in (out / "fit").glob("cages_*.h5")) == \
        [f"cages_{first}.h5", f"cages_{second}.h5"]

    # A frame of the first chunk that neither the cage nor the weight calibration reads
    # (those would rightly rerun everything), and a frame of the second chunk.
    frames = list(range(FRAMES))
    global_reads = {frames[i] for i in motion_frames(FRAMES)} | \
        set(evenly_spaced(frames, CALIBRATION))
    mesh_frame = next(f for f in range(PER_JOB) if f not in global_reads)
    kept = [out / "cage" / "cage.obj", out / "rig" / "rig.h5", out / "fit" / "solver.h5",
            out / "fit" / f"cages_{second}.h5", out / "regenerated" / second]
    before = {p: p.stat().st_mtime_ns for p in kept}
    # Real edits: Snakemake passes over a file whose mtime alone changed (it keeps small
    # inputs' checksums). One vertex moves by a millimetre, one silhouette pixel flips.
    mesh = capture / "meshes" / f"mesh_{mesh_frame:04d}.obj"
    lines = mesh.read_text().splitlines(keepends=True)
    k = next(i for i, line in enumerate(lines) if line.startswith("v "))
    x, y, z = (float(v) for v in lines[k].split()[1:4])
    lines[k] = f"v {x + 1e-3} {y} {z}\n"
    mesh.write_text("".join(lines))
    silhouette = str(capture / "cam1" / f"silhouette_{PER_JOB + 3:04d}.png")
    mask = cv2.imread(silhouette, cv2.IMREAD_UNCHANGED)
    mask[0, 0] = mask.max() - mask[0, 0]
    assert cv2.imwrite(silhouette, mask)

    proc = snakemake(work, capture)
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert jobs_run(proc.stdout + proc.stderr) == {
        "check_capture", f"fit[{first}]", f"regenerate[{first}]", f"score[{first}]",
        f"score[{second}]", "export", "report", "player", "all"}
    assert {p: p.stat().st_mtime_ns for p in kept} == before
    proc = snakemake(work, capture, "--dry-run")
    assert proc.returncode == 0 and "Nothing to be done" in proc.stdout + proc.stderr

    # A broken file: the check names it, on the terminal, and again on a rerun (the
    # failed check removed its output, and the results of the capture as it was must
    # not pass for up to date). Mended, only the check runs again, and the report that
    # shows its time.
    good = mesh.read_text()
    mesh.write_text("v 0 0\n")
    for _ in range(2):
        proc = snakemake(work, capture, "--show-failed-logs")
        assert proc.returncode != 0
        assert f"error: {mesh}: " in proc.stdout + proc.stderr
    mesh.write_text(good)
    proc = snakemake(work, capture)
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert jobs_run(proc.stdout + proc.stderr) == {"check_capture", "report", "all"}
