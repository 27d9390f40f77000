"""Every row of the catalogue of bad inputs (docs/errors.md), run as the user runs it:
``snakemake --cores 2 --config capture=DIR`` on a broken copy of the synthetic capture.
The run must fail with the row's one line on the terminal and no Python traceback."""

import json
import os
import shutil
import subprocess
import sys
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import pytest

from catalogue_rows import ROWS
from cagetrack.synth.capture import default_capture

REPO = Path(__file__).resolve().parent.parent


@pytest.fixture(scope="module")
def base(tmp_path_factory):
    """The synthetic capture for each row's ``track_from``, made when first asked for."""
    made = {}

    def get(track_from):
        if track_from not in made:
            folder = tmp_path_factory.mktemp("base") / "capture"
            made[track_from] = default_capture(folder, track_from=track_from).parent
        return made[track_from]

    return get


def run_row(row, base, tmp_path):
    """The workflow on a copy of the base capture that the row breaks, in ``tmp_path``:
    (the copy, the finished process, its output)."""
    cap = tmp_path / "capture"
    shutil.copytree(base(row.track_from), cap)
    extra = row.breaks(cap)
    extra = extra if isinstance(extra, list) else []   # breaks may return anything else
    args = [sys.executable, "-m", "snakemake", "--cores", "2", "-s", str(REPO / "Snakefile"),
            "--directory", str(tmp_path / "work"), "--config", f"capture={cap}", *extra]
    if row.until:
        args += ["--until", row.until]
    proc = subprocess.run(args, capture_output=True, text=True, timeout=600)
    return cap, proc, proc.stdout + proc.stderr


@pytest.fixture(scope="module")
def outcomes(request, base, tmp_path_factory):
    """Every row that this session's tests below ask for, run as :func:`run_row` does,
    one per core at a time (the runs are independent, and each spends most of its time
    starting Snakemake): {key: (folder, its run_row result)}."""
    rows = {item.callspec.params["row"].key: item.callspec.params["row"]
            for item in request.session.items
            if item.module is request.module and hasattr(item, "callspec")
            and "row" in item.callspec.params}
    for row in rows.values():                 # the bases once, before the threads
        base(row.track_from)
    folders = {key: tmp_path_factory.mktemp(key) for key in rows}
    with ThreadPoolExecutor(max_workers=os.cpu_count() or 2) as pool:
        futures = {key: pool.submit(run_row, row, base, folders[key])
                   for key, row in rows.items()}
    return {key: (folders[key], future.result()) for key, future in futures.items()}


@pytest.mark.slow
@pytest.mark.parametrize("row", [r for r in ROWS if r.message and not r.warns],
                         ids=lambda r: r.key)
def test_bad_input_gives_its_line(row, outcomes):
    _, (cap, proc, out) = outcomes[row.key]
    expected = row.message.replace("<capture>", str(cap))
    assert proc.returncode != 0, out[-2000:]
    assert expected in out.splitlines(), f"expected line:\n{expected}\ngot:\n{out[-3000:]}"
    assert "Traceback" not in out, out[-3000:]


@pytest.mark.slow
@pytest.mark.parametrize("row", [r for r in ROWS if r.warns], ids=lambda r: r.key)
def test_odd_input_gives_its_warning(row, outcomes):
    folder, (_, proc, out) = outcomes[row.key]
    assert proc.returncode == 0, out[-3000:]
    log = (folder / "work" / "logs" / "synthetic" / f"{row.until}.log").read_text()
    lines = [line for line in log.splitlines() if line.endswith(row.message)]
    assert len(lines) == 1, log


@pytest.mark.slow
def test_frame_steps_run_end_to_end(base, tmp_path):
    row = next(r for r in ROWS if r.key == "frame-step")
    _, proc, out = run_row(row, base, tmp_path)
    assert proc.returncode == 0, out[-3000:]
    summary = json.loads((tmp_path / "work" / "results" / "synthetic" / "summary.json")
                         .read_text())
    assert summary["frames"] == 3 and summary["last_frame"] == 4


def test_the_doc_lists_every_row():
    doc = (REPO / "docs" / "errors.md").read_text()
    for row in ROWS:
        assert f"`{row.key}`" in doc, row.key
        if row.message:
            assert row.message.replace("|", "\\|") in doc, row.key
