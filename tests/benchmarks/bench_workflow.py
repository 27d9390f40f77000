"""Workflow benchmark: two commits run back to back on one capture, stage by stage.

    python tests/benchmarks/bench_workflow.py --against REV --capture PATH [--runs 3]
    python tests/benchmarks/bench_workflow.py --against main --capture CAPTURES/crane \
        --runs 3 --root /tmp/bench --config 'player={images: false}'

Exports REV and HEAD (``--rev``; committed code only: the working tree's changes are not
in HEAD) with ``git archive`` into their own folders under ``--root``, so nothing in the
repository or its working tree is touched. Then, ``--runs`` times, runs the workflow of
each from empty results (``snakemake --cores C --config capture=PATH`` in a fresh folder,
each checkout's stages on its own ``PYTHONPATH``), the two in turns that alternate which
goes first, so that a slow phase of a shared machine hits both alike.

Prints, per rule, the summed job time (Snakemake's ``benchmarks/**/*.tsv``, column ``s``)
of each commit, median over the runs, and the median of the paired ratios HEAD / REV
(run i of one against run i of the other); the same for the wall time of the whole run
and the largest max RSS of the rule's jobs. The machine's load average (1 minute) at the
start of every run is printed beside it: ratios are the figures to compare, seconds move
with the load. Each run's line also gives its scores (``summary.json``), to see that both
commits reach the same accuracy.
"""

from __future__ import annotations

import argparse
import csv
import io
import json
import os
import shutil
import statistics
import subprocess
import sys
import tarfile
import time
from pathlib import Path

from benchtable import table
from cagetrack.capture.folder import capture_name

REPO = Path(__file__).resolve().parents[2]


def git(*args: str) -> str:
    """Output of a git command in the repository (stripped)."""
    return subprocess.run(["git", "-C", str(REPO), *args], check=True, capture_output=True,
                          text=True).stdout.strip()


def export(rev: str, folder: Path) -> str:
    """The tree of commit ``rev`` written into ``folder`` (emptied first); its short hash.
    """
    commit = git("rev-parse", "--short", f"{rev}^{{commit}}")
    shutil.rmtree(folder, ignore_errors=True)
    folder.mkdir(parents=True)
    archive = subprocess.run(["git", "-C", str(REPO), "archive", "--format=tar", commit],
                             check=True, stdout=subprocess.PIPE).stdout
    with tarfile.open(fileobj=io.BytesIO(archive)) as fh:
        fh.extractall(folder, filter="data")
    return commit


def run_workflow(code: Path, workdir: Path, capture: Path, cores: int,
                 config: list[str]) -> float:
    """One run of ``code``'s workflow from an empty ``workdir``; its wall time, seconds."""
    shutil.rmtree(workdir, ignore_errors=True)
    workdir.mkdir(parents=True)
    env = dict(os.environ, PYTHONPATH=str(code))
    start = time.perf_counter()
    with open(workdir / "snakemake.log", "w") as log:
        proc = subprocess.run([sys.executable, "-m", "snakemake", "--cores", str(cores),
                               "-s", str(code / "Snakefile"), "--directory", str(workdir),
                               "--config", f"capture={capture}", *config],
                              stdout=log, stderr=subprocess.STDOUT, env=env,
                              cwd=workdir)   # python -m puts the cwd's packages first
    wall = time.perf_counter() - start
    if proc.returncode != 0:
        sys.exit(f"error: the run of {code} failed, see {workdir / 'snakemake.log'}")
    return wall


def rule_stats(bench_dir: Path) -> dict[str, dict]:
    """{rule: {"s": summed job seconds, "rss": largest max_rss MB}} of a run's benchmark
    files, ``<rule>.tsv`` (one job) or ``<rule>/<job>.tsv``."""
    stats: dict[str, dict] = {}
    for path in sorted(bench_dir.rglob("*.tsv")):
        rel = path.relative_to(bench_dir)
        rule = rel.parts[0] if len(rel.parts) > 1 else rel.stem
        entry = stats.setdefault(rule, {"s": 0.0, "rss": 0.0})
        with open(path, newline="") as fh:
            for row in csv.DictReader(fh, delimiter="\t"):
                entry["s"] += float(row["s"])
                if row["max_rss"] != "NA":
                    entry["rss"] = max(entry["rss"], float(row["max_rss"]))
    return stats


ACCURACY = ("rms_error_pct_diag", "max_error", "silhouette_overlap_error",
            "edge_length_variation", "volume_variation")


def accuracy(results: Path) -> str:
    """The run's scores in one line, from ``summary.json`` in its ``results`` folder: the
    ACCURACY keys, six significant digits (None where the capture has no truth)."""
    summary = json.loads((results / "summary.json").read_text())
    return ", ".join(f"{key} {summary[key]:.6g}" if summary[key] is not None else
                     f"{key} None" for key in ACCURACY)


def paired(base: list[float], head: list[float]) -> dict:
    """Medians of both series and of their run-by-run ratios head / base."""
    ratios = [h / b for b, h in zip(base, head) if b > 0]
    return {"before": statistics.median(base), "after": statistics.median(head),
            "ratio": statistics.median(ratios) if ratios else None}


def main():
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--against", required=True, help="the baseline commit (any git rev)")
    parser.add_argument("--rev", default="HEAD", help="the commit to measure (default HEAD)")
    parser.add_argument("--capture", required=True, type=Path, help="capture folder")
    parser.add_argument("--runs", type=int, default=3, help="runs of each commit")
    parser.add_argument("--cores", type=int, default=2)
    parser.add_argument("--root", type=Path, default=Path("/tmp/bench_workflow"),
                        help="scratch folder for the checkouts and runs (not the repository)")
    parser.add_argument("--config", nargs="*", default=[],
                        help="more key=value settings for both runs")
    args = parser.parse_args()
    root = args.root.resolve()
    capture = args.capture.resolve()
    if root.is_relative_to(REPO):
        sys.exit(f"error: {root}: the scratch folder must be outside the repository")
    if not (capture / "capture.yaml").is_file():
        sys.exit(f"error: {capture}: no capture.yaml")
    codes = {}
    for label, rev in (("before", args.against), ("after", args.rev)):
        codes[label] = (root / label, export(rev, root / label))
    print(f"before: {args.against} = {codes['before'][1]}; after: {args.rev} = "
          f"{codes['after'][1]}; capture {capture}", flush=True)
    walls = {"before": [], "after": []}
    stats = {"before": [], "after": []}
    for i in range(args.runs):
        order = ("before", "after") if i % 2 == 0 else ("after", "before")
        for label in order:
            code, commit = codes[label]
            load = os.getloadavg()[0]
            workdir = root / f"run-{label}"
            wall = run_workflow(code, workdir, capture, args.cores, args.config)
            walls[label].append(wall)
            name = capture_name(capture)
            stats[label].append(rule_stats(workdir / "benchmarks" / name))
            print(f"run {i + 1} {label} ({commit}): {wall:.1f} s wall, load {load:.1f} at "
                  f"the start; {accuracy(workdir / 'results' / name)}", flush=True)
    rules = list(dict.fromkeys(r for label in ("before", "after") for run in stats[label]
                               for r in run))
    rows = []
    for rule in rules:
        have = [all(rule in run for run in stats[label]) for label in ("before", "after")]
        row = {"stage": rule}
        if all(have):
            for key, suffix in (("s", ""), ("rss", " MB")):
                got = paired([run[rule][key] for run in stats["before"]],
                             [run[rule][key] for run in stats["after"]])
                for name, value in got.items():
                    row[name + suffix] = value
        else:
            label = "before" if have[0] else "after"
            row["note"] = f"only {label}"
            runs = [run[rule] for run in stats[label] if rule in run]
            if runs:
                row[label] = statistics.median(r["s"] for r in runs)
                row[f"{label} MB"] = statistics.median(r["rss"] for r in runs)
        rows.append(row)
    rows.append({"stage": "wall (whole run)", **paired(walls["before"], walls["after"])})
    print(f"\njob seconds per stage (jobs summed) and max RSS, medians of {args.runs} runs, "
          "ratio = median of after / before, run by run")
    print(table(rows, ["stage", "before", "after", "ratio", "before MB", "after MB",
                       "ratio MB", "note"]))


if __name__ == "__main__":
    main()
