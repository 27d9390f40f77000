"""Faults a user meets: the workflow killed at any moment, a full disk, HDF5 inputs of
the wrong kind, version or layout. Each must end in a resumable state or one clear line.
"""

import json
import os
import re
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import h5py
import pytest

from cagetrack.synth.capture import default_capture

REPO = Path(__file__).resolve().parent.parent
NAME = "synthetic"
# Two chunks of three frames: a kill can land between chunks and between rules.
CONFIG = ["frames_per_job=3"]
# Outputs downstream of the rig (fTetWild is not deterministic from run to run, so runs
# are compared only when they share the cage, tets and rig).
DOWNSTREAM = ["fit", "regenerated", "scores", "export", "report", "summary.json",
              "metrics.csv", "metrics.csv.json", "camera_metrics.csv",
              "camera_metrics.csv.json"]
# Outputs that hold timings: compared without them.
TIMED = {"summary.json", "report/index.html"}
TEMPORARY = re.compile(r"^\..*\.tmp")   # the atomic writers' names: .<stem>.XXXX.tmp<suffix>
pytestmark = pytest.mark.slow


def command(workdir, capture, *args):
    return [sys.executable, "-m", "snakemake", "--cores", "2", "-s", str(REPO / "Snakefile"),
            "--directory", str(workdir), "--config", f"capture={capture}", *CONFIG, *args]


def snakemake(workdir, capture, *args):
    return subprocess.run(command(workdir, capture, *args), capture_output=True, text=True)


def session_alive(sid):
    """Whether any process of session ``sid`` still exists (a job that outlived the kill)."""
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit():
            try:
                stat = (entry / "stat").read_text()
            except OSError:
                continue
            # Fields after the command name (which may hold spaces): state ppid pgrp sid.
            if int(stat.rsplit(")", 1)[1].split()[3]) == sid:
                return True
    return False


def kill_when(workdir, capture, ready, timeout=300, poll=0.01):
    """Start the workflow in its own session, SIGKILL the whole session once ``ready()``.

    Returns the seconds from start to the kill, or None if the run ended first.
    """
    proc = subprocess.Popen(command(workdir, capture), stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL, start_new_session=True)
    start = time.monotonic()
    try:
        while not ready():
            if proc.poll() is not None:
                return None
            if time.monotonic() - start > timeout:
                raise TimeoutError("the moment to kill never came")
            time.sleep(poll)
        os.killpg(proc.pid, signal.SIGKILL)
        return time.monotonic() - start
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
        proc.wait()
        deadline = time.monotonic() + 10
        while session_alive(proc.pid) and time.monotonic() < deadline:
            time.sleep(0.05)
        assert not session_alive(proc.pid), "a job outlived the kill of its session"


def resume(workdir, capture, unlock_first=False):
    """Rerun after a kill; return whether Snakemake first said the directory was locked.

    A kill leaves Snakemake's lock behind: the rerun must say so and name --unlock. With
    ``unlock_first`` (that message checked elsewhere), unlock without asking.
    """
    locked = True
    if not unlock_first:
        proc = snakemake(workdir, capture)
        locked = proc.returncode != 0 and "LockException" in proc.stderr
        if locked:
            assert "--unlock" in proc.stderr, proc.stderr[-2000:]
    if locked:
        unlock = snakemake(workdir, capture, "--unlock")
        assert unlock.returncode == 0, unlock.stderr[-2000:]
        proc = snakemake(workdir, capture)
    assert proc.returncode == 0, proc.stderr[-3000:]
    return locked


def temporaries(workdir):
    return [str(p) for p in (workdir / "results").rglob(".*") if TEMPORARY.match(p.name)]


def contents(workdir):
    """{path under results/<name>: bytes} of every output but Snakemake's timestamps."""
    out = workdir / "results" / NAME
    return {str(p.relative_to(out)): p.read_bytes() for p in sorted(out.rglob("*"))
            if p.is_file() and p.name != ".snakemake_timestamp"}


def summary_without_timings(workdir):
    summary = json.loads((workdir / "results" / NAME / "summary.json").read_text())
    summary.pop("seconds")
    summary.pop("jobs")
    return summary


@pytest.fixture(scope="module")
def capture(tmp_path_factory):
    path = tmp_path_factory.mktemp("capture") / "capture"
    default_capture(path)
    return path


def writing_tets_or_rig(workdir):
    """Whether a temporary file is there beside the tets or the rig: a write of MB of HDF5,
    still under way a moment after it is seen (small outputs are renamed within µs)."""
    folders = [workdir / "results" / NAME / "cage", workdir / "results" / NAME / "rig"]
    return any(TEMPORARY.match(p.name) for folder in folders if folder.is_dir()
               for p in folder.iterdir())


@pytest.fixture(scope="module")
def killed_early(tmp_path_factory, capture):
    """A run killed in the middle of writing an output (the first moment a temporary file
    of the atomic writers exists beside the tets or the rig), then resumed.

    Its outputs downstream of the rig were made by uninterrupted jobs, so it is also the
    reference the runs killed later are compared with. On a loaded machine the write can
    end between being seen and the kill (once in four CI runs on 2026-12-19): then it is made
    again, up to three times, so the tests below see a kill that did land in a write.
    """
    for _ in range(3):
        workdir = tmp_path_factory.mktemp("early")
        seconds = kill_when(workdir, capture, lambda: writing_tets_or_rig(workdir),
                            poll=0.002)
        left = temporaries(workdir)
        if left or seconds is None:
            break
    locked = resume(workdir, capture)
    return {"workdir": workdir, "seconds": seconds, "left_after_kill": left, "locked": locked}


def test_killed_early_run_resumes(killed_early, capture):
    workdir = killed_early["workdir"]
    assert killed_early["seconds"] is not None, "the run ended before any write was caught"
    assert killed_early["locked"], "the rerun after the kill did not report the lock"
    assert set(temporaries(workdir)) <= set(killed_early["left_after_kill"])
    summary = json.loads((workdir / "results" / NAME / "summary.json").read_text())
    # The redone upstream is sound: the rig reproduces the cage and linear functions.
    assert summary["frames"] == 6
    assert summary["rig_checks"]["max_row_sum_error"] < 1e-9
    assert summary["rig_checks"]["linear_precision_error_pct_diag"] < 0.05
    assert 0 < summary["rms_error_pct_diag"] < 1.5
    dry = snakemake(workdir, capture, "-n")
    assert dry.returncode == 0 and "Nothing to be done" in dry.stdout + dry.stderr


def test_kill_mid_write_leaves_no_temporary_file(killed_early):
    # The kill did land in a write: its temporary file was there.
    assert killed_early["left_after_kill"]
    assert temporaries(killed_early["workdir"]) == [], killed_early["left_after_kill"]


def appears(pattern):
    """A moment to kill: as soon as a file matching ``pattern`` exists in the workdir's
    results (as a function of the workdir, which each test makes)."""
    return lambda workdir: lambda: any((workdir / "results" / NAME).glob(pattern))


@pytest.mark.parametrize("moment", [
    pytest.param(appears("fit/cages_*.h5"), id="first-cages"),
    pytest.param(appears("scores/*/frames.csv"), id="first-scores"),
])
def test_killed_downstream_run_resumes_to_the_same_outputs(tmp_path, capture, killed_early,
                                                            moment):
    reference = killed_early["workdir"]
    workdir = tmp_path / "work"
    shutil.copytree(reference, workdir, symlinks=True)
    for name in DOWNSTREAM:
        path = workdir / "results" / NAME / name
        shutil.rmtree(path) if path.is_dir() else path.unlink()
    seconds = kill_when(workdir, capture, moment(workdir))
    assert seconds is not None, "the run ended before the moment to kill"
    assert not (workdir / "results" / NAME / "summary.json").exists()
    left = temporaries(workdir)
    resume(workdir, capture, unlock_first=True)
    # None made by the resumed run (those of a write the kill cut short stay: see
    # test_kill_mid_write_leaves_no_temporary_file).
    assert set(temporaries(workdir)) <= set(left)
    expected, got = contents(reference), contents(workdir)
    assert sorted(got) == sorted(expected)
    differ = [p for p in expected if p not in TIMED and got[p] != expected[p]]
    assert differ == []
    assert summary_without_timings(workdir) == summary_without_timings(reference)


def test_full_disk_is_one_line(tmp_path, capture):
    disk = tmp_path / "disk"
    disk.mkdir()
    mount = subprocess.run(["mount", "-t", "tmpfs", "-o", "size=600k", "tmpfs", str(disk)],
                           capture_output=True, text=True)
    if mount.returncode != 0:
        pytest.skip(f"cannot mount a small tmpfs: {mount.stderr.strip()}")
    try:
        proc = snakemake(disk, capture)
    finally:
        subprocess.run(["umount", str(disk)], check=True)
    output = proc.stdout + proc.stderr
    assert proc.returncode != 0
    assert "Traceback" not in output
    lines = [line for line in output.splitlines()
             if line.startswith(f"error: results/{NAME}/")]
    assert lines, output[-3000:]
    assert all(": no space left on the device (" in line for line in lines), lines


@pytest.fixture(scope="module")
def outputs(synthetic_run):
    return synthetic_run / "results" / NAME


def stage(name, *args):
    proc = subprocess.run([sys.executable, str(REPO / "stages" / f"{name}.py"), *map(str, args)],
                          capture_output=True, text=True)
    assert "Traceback" not in proc.stdout + proc.stderr, proc.stderr
    assert proc.returncode == 2, proc.stderr
    errors = [line for line in proc.stderr.splitlines() if line.startswith("error:")]
    assert len(errors) == 1, proc.stderr
    return errors[0]


def edited_copy(source, target, edit):
    shutil.copyfile(source, target)
    with h5py.File(target, "r+") as f:
        edit(f)
    return target


def test_hdf5_of_the_wrong_kind(tmp_path, outputs):
    cages = next((outputs / "fit").glob("cages_*.h5"))
    line = stage("regenerate", "--rig", cages, "--cages", cages, "--out", tmp_path / "out")
    assert line == f"error: {cages}: is a 'cages' file, expected 'rig'"
    rig = outputs / "rig" / "rig.h5"
    line = stage("fit", "--capture-json", outputs / "capture.json", "--solver", rig,
                 "--frames", "0-2", "--out", tmp_path / "cages.h5")
    assert line == f"error: {rig}: is a 'rig' file, expected 'fit_solver'"
    assert not (tmp_path / "out").exists() and not (tmp_path / "cages.h5").exists()


def test_hdf5_of_another_version(tmp_path, outputs):
    rig = edited_copy(outputs / "rig" / "rig.h5", tmp_path / "rig.h5",
                      lambda f: f.attrs.__setitem__("format_version", 99))
    cages = next((outputs / "fit").glob("cages_*.h5"))
    line = stage("regenerate", "--rig", rig, "--cages", cages, "--out", tmp_path / "out")
    assert line.startswith(f"error: {rig}: format version 99 is not supported (")
    assert not (tmp_path / "out").exists()


def test_hdf5_missing_a_dataset(tmp_path, outputs):
    good_cages = next((outputs / "fit").glob("cages_*.h5"))
    rig = edited_copy(outputs / "rig" / "rig.h5", tmp_path / "rig.h5", lambda f: f.__delitem__("H"))
    cages = edited_copy(good_cages, tmp_path / "cages.h5", lambda f: f.__delitem__("cages"))
    line = stage("regenerate", "--rig", rig, "--cages", good_cages, "--out", tmp_path / "out")
    assert line == f"error: {rig}: missing dataset 'H'"
    line = stage("regenerate", "--rig", outputs / "rig" / "rig.h5", "--cages", cages,
                 "--out", tmp_path / "out")
    assert line == f"error: {cages}: missing dataset 'cages'"
    assert not (tmp_path / "out").exists()
