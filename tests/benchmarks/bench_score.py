"""Benchmark of silhouette scoring: where a view's time goes, against the previous code.

    python tests/benchmarks/bench_score.py --capture /path/to/crane [--repeats 5]

Prints one table: for each step, the median over repeats of its mean CPU time per view,
for the baseline (the scoring before: masks decoded by OpenImageIO as floats, counts by
numpy sums) and for the code now, measured in the same run, alternately, and their
ratio; then the estimated wall time of the score stage on the whole capture (chunks of
--frames-per-job frames, --jobs of them at a time on as many free cores). CPU time
(``time.process_time``) rather than wall time, because the machine may be shared: other
processes then lengthen wall times at random, not CPU times. The capture's input meshes
stand in for the regenerated ones: the work is the same.
"""

import argparse
import math
import statistics
import time
from pathlib import Path

import numpy as np

from cagetrack.capture.folder import load_capture
from cagetrack.capture.masks import _read_mask_fast, read_observed
from cagetrack.geom.raster import rasterize_silhouette
from cagetrack.io.images import read_mask
from cagetrack.io.meshio import read_mesh
from cagetrack.score.overlap import overlap_error
from cagetrack.score.scoring import (
    compare_silhouettes,
    render_silhouette,
    score_frames,
)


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


def old_view(capture, cam, frame, vertices, faces):
    """The scoring of one view before this change: the baseline."""
    observed = read_mask(capture.image_path("silhouettes", cam.name, frame),
                         expect_size=(cam.width, cam.height))
    return old_counts(observed, old_raster(cam, vertices, faces))


def new_view(capture, cam, frame, vertices, faces):
    observed = read_observed(capture, cam, frame)
    return compare_silhouettes(observed, render_silhouette(vertices, faces, cam))


def main():
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--capture", required=True, type=Path)
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--sample-frames", type=int, default=4, help="frames sampled")
    parser.add_argument("--frames-per-job", type=int, default=25)
    parser.add_argument("--jobs", type=int, default=2)
    args = parser.parse_args()

    capture = load_capture(args.capture)
    if not capture.has("silhouettes"):
        parser.error("the capture needs silhouette masks")
    cameras = capture.load_cameras()
    every = capture.frames
    frames = every[:: max(1, len(every) // args.sample_frames)][: args.sample_frames]
    meshes = {f: read_mesh(capture.mesh_path(f)) for f in frames}
    faces = meshes[frames[0]][1]
    views = [(capture, cam, f, meshes[f][0], faces) for f in frames for cam in cameras]
    masks = [(capture.image_path("silhouettes", cam.name, f), (cam.width, cam.height))
             for f in frames for cam in cameras]
    rasters = [(cam, meshes[f][0], faces) for f in frames for cam in cameras]
    pairs = [(read_observed(capture, cam, f), render_silhouette(v, fa, cam))
             for _, cam, f, v, fa in views]
    r = args.repeats
    rows = [
        ("decode mask (PNG)",
         *median_ms([lambda p, s: read_mask(p, expect_size=s), _read_mask_fast], masks, r)),
        ("rasterize silhouette",
         *median_ms([old_raster, lambda cam, v, fa: render_silhouette(v, fa, cam)],
                    rasters, r)),
        ("XOR and pixel counts", *median_ms([old_counts, compare_silhouettes], pairs, r)),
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


if __name__ == "__main__":
    main()
