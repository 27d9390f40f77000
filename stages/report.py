"""Gather a run's scores, sizes and timings: summary.json, the metrics tables, the overlays
of the worst views and the report page."""

import argparse
import time
from pathlib import Path

from cagetrack import settings
from cagetrack.capture import load_capture
from cagetrack.cli import log, run
from cagetrack.export import read_animation, regenerate_frame, rig_file_errors, storage_bytes
from cagetrack.io import (get_json, open_checked, read_json, read_table, write_json, write_table,
                          write_text)
from cagetrack.report import (benchmark_stats, render_figures, render_report, summarize,
                              validate_summary, worst_views)
from cagetrack.score import draw_view, find_overlays

START = time.perf_counter()


def main(args):
    worst_count = settings.block("report", args.settings)["worst_views"]
    info = read_json(args.capture_json)
    with open_checked(args.rig, "rig") as f:
        rig_parameters, rig_checks = get_json(f, "parameters"), get_json(f, "checks")
        cage_vertices = int(f["cage/vertices"].shape[0])
    if args.solver is not None:
        with open_checked(args.solver, "fit_solver") as f:
            fit = get_json(f, "parameters")
    else:   # track mode: the tracker's options, its decisions and its own fit per frame
        fit, misfits = tracking_parameters(args.track)
    camera_order = {name: i for i, name in enumerate(info["cameras"])}
    frame_rows = sorted((r for d in args.scores for r in read_table(d / "frames.csv",
                                                                    "frame_metrics")),
                        key=lambda r: r["frame"])
    if args.solver is None:
        for row in frame_rows:
            row["tracking_misfit"] = misfits.get(row["frame"])
    camera_rows = sorted((r for d in args.scores for r in read_table(d / "cameras.csv",
                                                                     "camera_metrics")),
                         key=lambda r: (r["frame"], camera_order[r["camera"]]))
    grid = find_overlays([d / "overlays" for d in args.scores])

    # The worst views are drawn from the exported cage animation alone (H @ cage), so the
    # pictures show what an animator gets, not the regenerate stage's files.
    capture = load_capture(info["root"])
    cameras = {c.name: c for c in capture.load_cameras()}
    animation = read_animation(args.animation)
    index = {int(f): k for k, f in enumerate(animation["frames"])}
    worst = []
    for view in worst_views(camera_rows, count=worst_count):
        k = index[view["frame"]]
        pictures = draw_view(capture, cameras[view["camera"]], view["frame"],
                             regenerate_frame(animation, k), animation["template/faces"],
                             cage=(animation["cages"][k].astype(float), animation["cage/faces"]))
        worst.append((view, pictures))

    figures = render_figures(frame_rows, camera_rows, units=info["units"],
                             camera_names=info["cameras"], worst=worst, grid=grid)
    timings = {stage: benchmark_stats(paths) for stage, paths in
               (("check_capture", args.bench_check), ("prepare_cage", args.bench_prepare),
                ("rig", args.bench_rig),
                ("fit" if args.solver is not None else "track", args.bench_fit),
                ("regenerate", args.bench_regenerate), ("score", args.bench_score),
                ("export", args.bench_export))}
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


def tracking_parameters(paths: list[Path]) -> tuple[dict, dict]:
    """The tracker's options, what it decided the reconstructions are, the frames it lost
    (and found again or not), over the chunks' cages files; and ``{frame: misfit}``."""
    chunks = []
    for path in paths:
        with open_checked(path, "cages") as f:
            chunks.append((f["frames"][:].tolist(), get_json(f, "parameters")))
    per_frame = [(frame, params["lost"][i], params["reliable"][i],
                  params.get("fit", [None] * len(frames))[i])
                 for frames, params in chunks for i, frame in enumerate(frames)]
    first = chunks[0][1]
    fit = {"mode": "track", **first["options"],
           "reconstruction": first.get("reconstruction"),
           "lost_frames": [f for f, lost, _, _ in per_frame if lost],
           "recovered_frames": [f for f, lost, ok, _ in per_frame if lost and ok],
           "unrecovered_frames": [f for f, lost, ok, _ in per_frame if lost and not ok]}
    return fit, {f: misfit for f, _, _, misfit in per_frame}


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
parser.add_argument("--player-stats", type=Path,
                    help="the player stage's statistics, for the link to player.html")

if __name__ == "__main__":
    run(main, parser)
