"""Gather a run's scores and timings: summary.json, metrics CSVs and the report page."""

import argparse
import time
from pathlib import Path

from cagetrack.atomic import write_text
from cagetrack.cli import read_json, run, write_json
from cagetrack.h5store import get_json, open_checked
from cagetrack.summary import benchmark_seconds, read_csv, summarize, validate_summary
from cagetrack.report_html import render_report

START = time.perf_counter()


def main(args):
    capture = read_json(args.capture_json)
    with open_checked(args.rig, "rig") as f:
        rig_checks = get_json(f, "checks")
        cage_vertices = int(f["cage/vertices"].shape[0])
    with open_checked(args.solver, "fit_solver") as f:
        fit = get_json(f, "parameters")
    frame_rows = sorted(read_csv([d / "frames.csv" for d in args.scores]), key=lambda r: r["frame"])
    camera_rows = read_csv([d / "cameras.csv" for d in args.scores])
    seconds = {stage: benchmark_seconds(paths) for stage, paths in
               (("check_capture", args.bench_check), ("prepare_cage", args.bench_prepare),
                ("rig", args.bench_rig), ("fit", args.bench_fit),
                ("regenerate", args.bench_regenerate), ("score", args.bench_score),
                ("export", args.bench_export))}
    seconds["report"] = time.perf_counter() - START
    summary = summarize(capture=capture, cage=read_json(args.cage_report), rig_checks=rig_checks,
                        fit=fit, frame_rows=frame_rows, camera_rows=camera_rows, seconds=seconds,
                        bytes_animation=args.animation.stat().st_size,
                        cage_vertices=cage_vertices)
    validate_summary(summary)
    header = list(frame_rows[0])
    write_text(args.metrics, ",".join(header) + "\n" + "".join(
        ",".join(f"{int(r[k])}" if k == "frame" else f"{r[k]:.9g}" for k in header) + "\n"
        for r in frame_rows))
    overlays = sorted(p for d in args.scores for p in (d / "overlays").glob("*.png"))
    write_text(args.html, render_report(summary, frame_rows, camera_rows, overlays))
    write_json(args.summary, summary)


parser = argparse.ArgumentParser(prog="report", description=__doc__)
parser.add_argument("--capture-json", required=True, type=Path)
parser.add_argument("--cage-report", required=True, type=Path)
parser.add_argument("--rig", required=True, type=Path)
parser.add_argument("--solver", required=True, type=Path)
parser.add_argument("--animation", required=True, type=Path)
parser.add_argument("--scores", required=True, type=Path, nargs="+", help="score folders")
for stage in ("check", "prepare", "rig", "fit", "regenerate", "score", "export"):
    parser.add_argument(f"--bench-{stage}", type=Path, nargs="+", required=True)
parser.add_argument("--summary", required=True, type=Path)
parser.add_argument("--metrics", required=True, type=Path)
parser.add_argument("--html", required=True, type=Path)

if __name__ == "__main__":
    run(main, parser)
