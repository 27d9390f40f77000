"""Gather a run's scores, sizes and timings: summary.json, the metrics tables, the overlays
of the worst views and the report page."""

import argparse
import time
from pathlib import Path

from cagetrack import settings
from cagetrack.cli import log, run
from cagetrack.export import read_animation, rig_file_errors, storage_bytes
from cagetrack.io import get_json, open_checked, read_json, write_json, write_table, write_text
from cagetrack.report import (accuracy_figures, read_scores, render_figures, render_report,
                              stage_timings, summarize, tracking_parameters, validate_summary,
                              worst_view_pictures)

START = time.perf_counter()


def main(args):
    if args.accuracy_curve is not None and args.solver is None:
        parser.error("--accuracy-curve needs --solver (fit mode)")
    worst_count = settings.block("report", args.settings)["worst_views"]
    info = read_json(args.capture_json)
    with open_checked(args.rig, "rig") as f:
        rig_parameters, rig_checks = get_json(f, "parameters"), get_json(f, "checks")
        cage_vertices = int(f["cage/vertices"].shape[0])
    misfits = None
    if args.solver is not None:
        with open_checked(args.solver, "fit_solver") as f:
            fit = get_json(f, "parameters")
    else:   # track mode: the tracker's options, its decisions and its own fit per frame
        fit, misfits = tracking_parameters(args.track)
    frame_rows, camera_rows, grid = read_scores(args.scores, info["cameras"], misfits)
    animation = read_animation(args.animation)
    worst = worst_view_pictures(info["root"], animation, camera_rows, worst_count)
    accuracy = (None if args.accuracy_curve is None else accuracy_figures(
        args.accuracy_curve, fit, frame_rows, info["template_diagonal"]))
    figures = render_figures(frame_rows, camera_rows, units=info["units"],
                             camera_names=info["cameras"], worst=worst, grid=grid,
                             accuracy=accuracy)
    timings = stage_timings({
        "check_capture": args.bench_check, "prepare_cage": args.bench_prepare,
        "rig": args.bench_rig, "fit" if args.solver is not None else "track": args.bench_fit,
        "regenerate": args.bench_regenerate, "score": args.bench_score,
        "export": args.bench_export})
    held = storage_bytes(args.animation)
    storage = {"animation": held["file"], "cages": held["cages"], "usd": args.usd.stat().st_size}
    rig_files = rig_file_errors(animation, {p.name: p for p in (args.usd_rig, args.glb)})
    seconds = time.perf_counter() - START
    timings["report"] = {"jobs": 1, "seconds": seconds, "longest_seconds": seconds,
                         "max_rss_mb": None}
    summary = summarize(capture=info, cage=read_json(args.cage_report),
                        rig_parameters=rig_parameters, rig_checks=rig_checks,
                        cage_vertices=cage_vertices, fit=fit, frame_rows=frame_rows,
                        camera_rows=camera_rows, timings=timings, storage=storage,
                        rig_files=rig_files, worst_count=worst_count)
    validate_summary(summary)
    write_table(args.metrics, "frame_metrics", frame_rows)
    write_table(args.camera_metrics, "camera_metrics", camera_rows)
    player = read_json(args.player_stats) if args.player_stats else None
    write_text(args.html, render_report(summary, info, frame_rows, figures, player=player))
    write_json(args.summary, summary)
    log.info("%s (%s): silhouette overlap error %.4f, edge-length variation %.4f, volume "
             "variation %.4f, RMS %s%% of the diagonal", summary["capture"], summary["mode"],
             summary["silhouette_overlap_error"], summary["edge_length_variation"],
             summary["volume_variation"], summary["rms_error_pct_diag"])


parser = argparse.ArgumentParser(prog="report", description=__doc__)
parser.add_argument("--capture-json", required=True, type=Path)
parser.add_argument("--cage-report", required=True, type=Path)
parser.add_argument("--rig", required=True, type=Path)
made_by = parser.add_mutually_exclusive_group(required=True)
made_by.add_argument("--solver", type=Path, help="fit/solver.h5 (fit mode)")
made_by.add_argument("--track", type=Path, nargs="+",
                     help="the track/cages_*.h5 of every chunk (track mode)")
parser.add_argument("--animation", required=True, type=Path, help="export/cage_animation.h5")
parser.add_argument("--usd", required=True, type=Path, help="export/cage_animation.usd")
parser.add_argument("--usd-rig", required=True, type=Path, help="export/cage_rig.usda")
parser.add_argument("--glb", required=True, type=Path, help="export/cage_rig.glb")
parser.add_argument("--scores", required=True, type=Path, nargs="+", help="score folders")
for stage in ("check", "prepare", "rig", "fit", "regenerate", "score", "export"):
    parser.add_argument(f"--bench-{stage}", type=Path, nargs="+", required=True)
settings.add_option(parser, "report")
parser.add_argument("--summary", required=True, type=Path)
parser.add_argument("--metrics", required=True, type=Path, help="per-frame table (CSV)")
parser.add_argument("--camera-metrics", required=True, type=Path,
                    help="per-frame-and-camera table (CSV)")
parser.add_argument("--html", required=True, type=Path)
parser.add_argument("--accuracy-curve", type=Path,
                    help="fit/accuracy_curve.json, for the section of the paper's Fig. 5 "
                         "(fit mode, setting report.accuracy_curve)")
parser.add_argument("--player-stats", type=Path,
                    help="the player stage's statistics, for the link to player.html")

if __name__ == "__main__":
    run(main, parser)
