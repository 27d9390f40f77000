"""Benchmark of silhouette scoring: where a view's time goes, against the previous code,
and a score job against another tree's and against decoding its masks alone.

    python tests/benchmarks/bench_score.py --capture /path/to/crane [--repeats 5]
    python tests/benchmarks/bench_score.py --capture CAPTURE --results RESULTS \
        --chunk 0025-0049 --against /path/to/other/tree [--runs 5]

Prints one table: for each step, the median over repeats of its mean CPU time per view,
for the baseline (the scoring before: masks decoded by OpenImageIO as floats, the mesh
rasterized and counted over the whole image) and for the code now (the fast mask reader,
the silhouettes' window, a closed mesh drawn from its outline), measured in the same run,
alternately, and their ratio; then the estimated wall time of the score stage on the
whole capture (chunks of --frames-per-job frames, --jobs of them at a time on as many
free cores). CPU time (``time.process_time``) rather than wall time, because the machine
may be shared: other processes then lengthen wall times at random, not CPU times. The
capture's input meshes stand in for the regenerated ones: the work is the same.

With ``--results`` (a finished run of the workflow on the capture: ``results/<name>``),
it also runs the score stage of one chunk as its rule does, from this tree and from
``--against``'s (whose stage may take the earlier arguments), in turns whose order
alternates, and a process that only decodes the chunk's masks with OpenCV (the floor:
the interpreter, numpy and OpenCV and the decoding); each process's CPU time (user +
system, from ``os.wait4``), their medians and the median of the run-by-run ratios.
"""

import argparse
import json
import math
import os
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from cagetrack.capture.folder import load_capture
from cagetrack.capture.masks import _read_mask_fast, read_observed
from cagetrack.geom.raster import Outline, rasterize_silhouette
from cagetrack.io.images import read_mask
from cagetrack.io.meshio import read_mesh
from cagetrack.score.overlap import overlap_error
from cagetrack.score.scoring import (
    compare_silhouettes,
    mask_box,
    render_window,
    score_frames,
)
from cagetrack.settings import block_defaults

REPO = Path(__file__).resolve().parents[2]
# The floor of a score job: start Python, import OpenCV (and numpy), decode the masks.
FLOOR = ("import sys, cv2\n"
         "for path in sys.argv[1:]:\n"
         "    mask = cv2.imread(path, cv2.IMREAD_UNCHANGED)\n"
         "    mask > 127")


def median_ms(fns, calls, repeats):
    """Median over repeats of the mean CPU time of one call ``fn(*args)`` of each of
    ``fns``, in milliseconds; the functions take turns within every repeat."""
    times = [[] for _ in fns]
    for _ in range(repeats):
        for fn, spent in zip(fns, times):
            start = time.process_time()
            for args in calls:
                fn(*args)
            spent.append((time.process_time() - start) / len(calls))
    return [1e3 * statistics.median(t) for t in times]


def old_raster(cam, vertices, faces):
    return rasterize_silhouette(cam.project(vertices), faces, width=cam.width,
                                height=cam.height)


def old_counts(observed, rendered):
    return overlap_error(observed, rendered), int(observed.sum()), int(rendered.sum())


def old_view(capture, cam, frame, vertices, faces, outline):
    """The scoring of one view before: the baseline."""
    observed = read_mask(capture.image_path("silhouettes", cam.name, frame),
                         expect_size=(cam.width, cam.height))
    return old_counts(observed, old_raster(cam, vertices, faces))


def new_raster(cam, vertices, faces, outline, box):
    return render_window(vertices, faces, cam, box, outline=outline)


def new_counts(observed, window, rendered):
    x0, y0, x1, y1 = window
    return compare_silhouettes(observed[y0:y1, x0:x1], rendered)


def new_view(capture, cam, frame, vertices, faces, outline):
    """The scoring of one view now, as score_frames does it."""
    observed = read_observed(capture, cam, frame)
    return new_counts(observed, *new_raster(cam, vertices, faces, outline, mask_box(observed)))


def job_command(code: Path, results: Path, chunk: str, out: Path) -> list[str]:
    """The score stage's command line of ``chunk`` (``0025-0049``) of ``code``'s tree, as
    its rule gives it, without overlays; a stage taking ``--overlay-cameras`` gets the
    earlier arguments."""
    first, last = (int(f) for f in chunk.split("-"))
    stage = code / "stages" / "score.py"
    command = [sys.executable, str(stage), "--capture-json", str(results / "capture.json"),
               "--regenerated", str(results / "regenerated" / chunk),
               "--frames", f"{first}-{last}", "--overlay-frames", "", "--out", str(out)]
    if "--overlay-cameras" in stage.read_text():
        return command + ["--overlay-cameras", "all"]
    truth = results / "ground_truth.h5"
    return command + ["--truth", *([str(truth)] if truth.exists() else []),
                      "--settings", json.dumps(block_defaults("score"), sort_keys=True)]


def cpu_seconds(command: list[str], env: dict) -> float:
    """User + system CPU time of one run of ``command`` (which must succeed)."""
    proc = subprocess.Popen(command, env=env, stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL)
    _, status, usage = os.wait4(proc.pid, 0)
    if status != 0:
        raise SystemExit(f"failed ({status}): {' '.join(command)}")
    return usage.ru_utime + usage.ru_stime


def bench_job(capture, cameras, results: Path, chunk: str, against: Path, runs: int):
    """Paired CPU times of ``chunk``'s score job from this tree and ``against``'s, and of
    the floor: printed."""
    first, last = (int(f) for f in chunk.split("-"))
    masks = [str(capture.image_path("silhouettes", cam.name, f))
             for f in range(first, last + 1) if f in capture.frames for cam in cameras]
    times = {"now": [], "against": [], "floor": []}
    with tempfile.TemporaryDirectory() as tmp:
        jobs = {}
        for name, code in (("now", REPO), ("against", against)):
            out = Path(tmp) / name
            env = dict(os.environ, PYTHONPATH=str(code), OMP_NUM_THREADS="1")
            jobs[name] = (job_command(code, results, chunk, out), env, out)
        jobs["floor"] = ([sys.executable, "-c", FLOOR, *masks], dict(os.environ), None)
        for k in range(runs):
            for name in (list(jobs) if k % 2 == 0 else list(jobs)[::-1]):
                command, env, out = jobs[name]
                if out is not None:
                    shutil.rmtree(out, ignore_errors=True)
                times[name].append(cpu_seconds(command, env))
    ratio = statistics.median(a / b for a, b in zip(times["now"], times["against"]))
    floor = statistics.median(times["floor"])
    print(f"score job {chunk} ({len(masks)} views, no overlays), CPU s over {runs} paired "
          f"runs, load {os.getloadavg()[0]:.1f}:")
    for name, label in (("now", "this tree"), ("against", str(against)),
                        ("floor", "decoding the masks alone")):
        print(f"  {label:<40}{statistics.median(times[name]):7.2f}  "
              f"({', '.join(f'{t:.2f}' for t in times[name])})")
    print(f"  this tree / against: {ratio:.3f} (median of the runs' ratios); "
          f"this tree / floor: {statistics.median(times['now']) / floor:.1f}")


def main():
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--capture", required=True, type=Path)
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--sample-frames", type=int, default=4, help="frames sampled")
    parser.add_argument("--frames-per-job", type=int, default=25)
    parser.add_argument("--jobs", type=int, default=2)
    parser.add_argument("--results", type=Path,
                        help="results/<name> of a finished run on the capture: bench a job")
    parser.add_argument("--chunk", default="0025-0049", help="the job's chunk (--results)")
    parser.add_argument("--against", type=Path, help="the other tree's root (--results)")
    parser.add_argument("--runs", type=int, default=5, help="paired job runs (--results)")
    args = parser.parse_args()
    if args.results is not None and args.against is None:
        parser.error("--results needs --against")

    capture = load_capture(args.capture)
    if not capture.has("silhouettes"):
        parser.error("the capture needs silhouette masks")
    cameras = capture.load_cameras()
    every = capture.frames
    frames = every[:: max(1, len(every) // args.sample_frames)][: args.sample_frames]
    meshes = {f: read_mesh(capture.mesh_path(f)) for f in frames}
    faces = meshes[frames[0]][1]
    outline = Outline(faces)
    views = [(capture, cam, f, meshes[f][0], faces, outline) for f in frames for cam in cameras]
    masks = [(capture.image_path("silhouettes", cam.name, f), (cam.width, cam.height))
             for f in frames for cam in cameras]
    observed = [read_observed(capture, cam, f) for _, cam, f, *_ in views]
    rasters = [(cam, v, fa, outline, mask_box(o)) for (_, cam, _, v, fa, _), o
               in zip(views, observed)]
    drawn = [new_raster(*a) for a in rasters]
    r = args.repeats
    rows = [
        ("decode mask (PNG)",
         *median_ms([lambda p, s: read_mask(p, expect_size=s), _read_mask_fast], masks, r)),
        ("rasterize silhouette",
         *median_ms([lambda cam, v, fa, *_: old_raster(cam, v, fa), new_raster], rasters, r)),
        ("XOR and pixel counts",
         *median_ms([lambda o, w, d, whole: old_counts(o, whole),
                     lambda o, w, d, whole: new_counts(o, w, d)],
                    [(o, w, d, old_raster(cam, v, fa)) for o, (w, d), (cam, v, fa, *_)
                     in zip(observed, drawn, rasters)], r)),
        ("one view, all steps", *median_ms([old_view, new_view], views, r)),
    ]
    chunk = frames[:2]
    truth = np.stack([meshes[f][0] for f in chunk])
    frame_ms, = median_ms([lambda: score_frames(capture, cameras, chunk, truth, truth, faces)],
                          [()], r)
    frame_ms /= len(chunk)
    read_ms, = median_ms([lambda f: capture.read_frame(f, expect_vertices=truth.shape[1])],
                         [(f,) for f in frames], r)

    print(f"capture {capture.name}: {len(cameras)} cameras of {cameras[0].width}x"
          f"{cameras[0].height}, {faces.shape[0]} triangles; {len(views)} views, "
          f"medians of {r} repeats")
    print(f"{'step, per view (CPU)':<26}{'baseline ms':>12}{'now ms':>9}{'speed-up':>10}")
    for name, old, new in rows:
        print(f"{name:<26}{old:>12.2f}{new:>9.2f}{old / new:>9.2f}x")
    chunks = math.ceil(len(every) / args.frames_per_job)
    rounds = math.ceil(chunks / args.jobs)
    per_job = min(args.frames_per_job, len(every)) * (frame_ms + read_ms) / 1e3
    print(f"score_frames: {frame_ms:.0f} ms a frame ({len(cameras)} views and the 3-D "
          f"errors), plus {read_ms:.0f} ms reading the frame's input mesh")
    print(f"score stage, {len(every)} frames: {chunks} jobs of {args.frames_per_job} frames, "
          f"{args.jobs} at a time: ~{rounds * per_job:.0f} s wall plus ~1 s start-up a job")
    if args.results is not None:
        bench_job(capture, cameras, args.results, args.chunk, args.against, args.runs)


if __name__ == "__main__":
    main()
