"""Load benchmark: the whole DAG on procedural captures of growing length.

    python tests/benchmarks/bench_load.py --root /work/scratch-load [--frames 200 2000]

For each frame count N: writes (once, kept for later runs) the procedural capture
``ROOT/capN`` with ``stages/synth_capture.py --frames N --name loadN``, runs the workflow
on it as a user would (``snakemake --cores 2 --config capture=ROOT/capN`` in a fresh
``ROOT/runN``), then reads Snakemake's benchmark files ``benchmarks/<name>/**/*.tsv``.

Prints one table, a row per rule: jobs, the largest job's peak memory (max of max_rss,
MB), the rule's total wall and CPU seconds, and both per frame, for each N; then the ratio
of the largest and smallest N for peak memory and per-frame CPU time. The claim it checks:
per-frame stages run in chunks of ``frames_per_job`` frames, so the largest job's memory
and the time per frame stay flat as frames grow; a ratio well above 1 names a stage that
reads everything at once. CPU seconds beside wall seconds because the machine may be
shared: other processes lengthen wall times at random, not CPU times. Snakemake samples
max_rss and cpu_time every 0.5 s (every 30 s after the first 15 s): a peak between two
samples is missed, and a job's last half second of CPU is not counted, so short jobs read
low; compare sizes, not absolute values. Last, the overall wall time of each run and per
frame.
"""

import argparse
import csv
import shutil
import subprocess
import sys
import time
from pathlib import Path

from benchtable import table
from cagetrack.capture.folder import capture_name

REPO = Path(__file__).resolve().parents[2]


def make_capture(root: Path, frames: int) -> Path:
    """The procedural capture of ``frames`` frames (written once, reused if present)."""
    out = root / f"cap{frames}"
    if not (out / "capture.yaml").exists():
        shutil.rmtree(out, ignore_errors=True)
        start = time.perf_counter()
        subprocess.run([sys.executable, str(REPO / "stages" / "synth_capture.py"),
                        "--out", str(out), "--frames", str(frames), "--name",
                        f"load{frames}"], check=True, stderr=subprocess.DEVNULL)
        print(f"capture of {frames} frames written in {time.perf_counter() - start:.1f} s",
              flush=True)
    return out


def run_workflow(root: Path, capture: Path, frames: int, cores: int) -> float:
    """Run the workflow in a fresh ``ROOT/runN``; return its wall time in seconds."""
    workdir = root / f"run{frames}"
    shutil.rmtree(workdir, ignore_errors=True)
    workdir.mkdir(parents=True)
    start = time.perf_counter()
    with open(workdir.parent / f"run{frames}.log", "w") as log:
        proc = subprocess.run([sys.executable, "-m", "snakemake", "--cores", str(cores),
                               "-s", str(REPO / "Snakefile"), "--directory", str(workdir),
                               "--config", f"capture={capture}"],
                              stdout=log, stderr=subprocess.STDOUT)
    wall = time.perf_counter() - start
    if proc.returncode != 0:
        sys.exit(f"error: the run on {frames} frames failed, see {log.name}")
    return wall


def rule_stats(bench_dir: Path) -> dict[str, dict]:
    """{rule: jobs, max_rss_mb, s, cpu_s} from the benchmark files under ``bench_dir``.

    A rule's files are ``<rule>.tsv`` (one job) or ``<rule>/<chunk>.tsv`` (per chunk).
    """
    stats: dict[str, dict] = {}
    for path in sorted(bench_dir.rglob("*.tsv")):
        rel = path.relative_to(bench_dir)
        rule = rel.parts[0] if len(rel.parts) > 1 else rel.stem
        with open(path, newline="") as fh:
            rows = list(csv.DictReader(fh, delimiter="\t"))
        entry = stats.setdefault(rule, {"jobs": 0, "max_rss_mb": 0.0, "s": 0.0, "cpu_s": 0.0})
        for row in rows:
            entry["jobs"] += 1
            entry["s"] += float(row["s"])
            entry["cpu_s"] += float(row["cpu_time"]) if row["cpu_time"] != "NA" else 0.0
            if row["max_rss"] != "NA":
                entry["max_rss_mb"] = max(entry["max_rss_mb"], float(row["max_rss"]))
    return stats


def main():
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--root", type=Path, required=True,
                        help="scratch folder for the captures and runs (not the repository)")
    parser.add_argument("--frames", type=int, nargs="+", default=[200, 2000])
    parser.add_argument("--cores", type=int, default=2)
    args = parser.parse_args()
    root = args.root.resolve()
    if root.is_relative_to(REPO):
        sys.exit(f"error: {root}: the scratch folder must be outside the repository")
    counts = sorted(args.frames)
    stats, walls = {}, {}
    for n in counts:
        capture = make_capture(root, n)
        walls[n] = run_workflow(root, capture, n, args.cores)
        print(f"workflow on {n} frames: {walls[n]:.1f} s wall", flush=True)
        stats[n] = rule_stats(root / f"run{n}" / "benchmarks" / capture_name(capture))
    rules = list(dict.fromkeys(r for n in counts for r in stats[n]))
    rows = []
    lo, hi = counts[0], counts[-1]
    for rule in rules:
        row = {"rule": rule}
        for n in counts:
            s = stats[n].get(rule)
            if s is None:
                continue
            row[f"jobs@{n}"] = s["jobs"]
            row[f"rss_MB@{n}"] = s["max_rss_mb"]
            row[f"s@{n}"] = s["s"]
            row[f"cpu_s@{n}"] = s["cpu_s"]
            row[f"ms/frame@{n}"] = 1000 * s["s"] / n
            row[f"cpu_ms/frame@{n}"] = 1000 * s["cpu_s"] / n
        if lo != hi and rule in stats[lo] and rule in stats[hi]:
            a, b = stats[lo][rule], stats[hi][rule]
            if a["max_rss_mb"] > 0:
                row["rss_ratio"] = b["max_rss_mb"] / a["max_rss_mb"]
            if a["cpu_s"] > 0:
                row["cpu/frame_ratio"] = (b["cpu_s"] / hi) / (a["cpu_s"] / lo)
        rows.append(row)
    columns = ["rule"]
    for n in counts:
        columns += [f"jobs@{n}", f"rss_MB@{n}", f"s@{n}", f"cpu_s@{n}", f"ms/frame@{n}",
                    f"cpu_ms/frame@{n}"]
    if lo != hi:
        columns += ["rss_ratio", "cpu/frame_ratio"]
    print(table(rows, columns))
    print(table([{"frames": n, "wall_s": walls[n], "wall_ms/frame": 1000 * walls[n] / n}
                 for n in counts], ["frames", "wall_s", "wall_ms/frame"]))


if __name__ == "__main__":
    main()
