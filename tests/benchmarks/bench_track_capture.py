"""Benchmark of the tracker on a track capture's own files: clouds, silhouettes, or both.

    python tests/benchmarks/bench_track_capture.py --capture CAPTURES/crane_track \
        --rig results/crane_track/rig/rig.h5
    python tests/benchmarks/bench_track_capture.py --capture CAPTURES/crane_sil --rig RIG \
        --frames 60 --runs 3 --set temporal_shape=0.7
    python tests/benchmarks/bench_track_capture.py --capture CAPTURES/crane_track \
        --rig RIG --inputs both --runs 2 --against contour_reuse=1.0
    python tests/benchmarks/bench_track_capture.py --capture CAPTURES/crane_track \
        --rig RIG --inputs both --every 2 --set motion_gate=0 --against motion_gate=2

Every frame's observations are read and prepared first, as the track stage does while
the frame before is tracked (the reconstructions' k-d trees, the silhouettes' contours
in every camera), so the times are the tracker's alone, wall-clock, BLAS on one thread;
the frame's work (mean Gauss-Newton steps, factorizations and contour matchings a frame,
``FrameResult``) does not depend on the machine's load. Each input the capture has is
tracked: its clouds, its clouds with the silhouettes, its silhouettes alone. Errors are
against the capture's ground truth over all vertices: RMS over all frames and the worst
frame's RMS, % of the template's bounding-box diagonal, the RMS distance of the tracked
vertices to the true surface (what is left when the error is the skin sliding along the
surface), and the mean volume change against the truth (a bias of the data terms that
inflates or shrinks the body). ``--runs k`` repeats each input with the rest cage moved
by 1e-12 of the diagonal (seeds 1..k-1; run 0 is unmoved): the runs differ by chaos only,
so their spread is the run-to-run spread of that input. ``--every k`` tracks every k-th
frame only: the same performance at a k times lower frame rate, k times the motion a
frame.

Times on a shared machine move by tens of per cent from minute to minute. ``--against``
runs a second tracker, with other settings, that takes turns with the first on every
frame, and prints the median of the per-frame time ratios: a slow phase then hits both,
and the ratio resolves changes of a few per cent that separate runs do not.
"""

from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import argparse  # noqa: E402
import dataclasses  # noqa: E402
import json  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402
from bench_track import frame_errors  # noqa: E402
from benchtable import table  # noqa: E402

from cagetrack.capture.folder import load_capture  # noqa: E402
from cagetrack.capture.masks import read_observed  # noqa: E402
from cagetrack.capture.observations import read_observation  # noqa: E402
from cagetrack.geom.distance import surface_distance as distance_to  # noqa: E402
from cagetrack.geom.mesh import bbox_diagonal, mesh_volume  # noqa: E402
from cagetrack.rig.store import read_rig  # noqa: E402
from cagetrack.track import (Cloud, Tracker, TrackOptions, auto_temporal_shape,  # noqa: E402
                             contour_views)


def parse_settings(items: list[str]) -> dict:
    """``["samples=2500", "velocity=false"]`` -> TrackOptions keyword arguments."""
    out = {}
    for item in items:
        key, _, value = item.partition("=")
        out[key] = json.loads(value)
    return out


def track(rig, options: list[TrackOptions], clouds, contours, jitter: int) -> list[dict]:
    """One run of a tracker per option set, the trackers taking turns on every frame (in
    an order that rotates from frame to frame, so that a slow phase of the machine hits
    them all). For each: tracked meshes (F, m, 3), seconds per frame (F,), the mean
    steps, factors and contour matchings a frame (3,), and the frames tracked again and
    lost."""
    if jitter:
        rest = rig.cage_vertices + 1e-12 * bbox_diagonal(rig.template_vertices) * \
            np.random.default_rng(jitter).standard_normal(rig.cage_vertices.shape)
        rig = dataclasses.replace(rig, cage_vertices=rest)
    trackers = [Tracker(rig, o) for o in options]
    for tracker in trackers:
        tracker.start([])
    runs = [{"cages": [], "seconds": [], "work": [], "retried": 0, "lost": 0}
            for _ in options]
    for i, (cloud, seen) in enumerate(zip(clouds, contours)):
        for k in np.roll(np.arange(len(trackers)), -i):
            start = time.perf_counter()
            result = trackers[k].track(cloud, seen)
            run = runs[k]
            run["seconds"].append(time.perf_counter() - start)
            run["cages"].append(result.cage)
            run["work"].append((result.steps, result.factors, result.contour_matchings))
            run["retried"] += result.retried
            run["lost"] += result.lost
    return [{"meshes": rig.weights @ np.stack(r["cages"]), "seconds": np.array(r["seconds"]),
             "work": np.array(r["work"]).mean(axis=0), "retried": r["retried"],
             "lost": r["lost"]} for r in runs]


def surface_distance(meshes: np.ndarray, truth: np.ndarray, faces: np.ndarray,
                     diagonal: float) -> float:
    """RMS distance of the tracked vertices to the true surfaces, % of the diagonal (every
    tenth frame, every fourth vertex: brute force over the faces)."""
    d = [distance_to(m[::4], t, faces)[0] for m, t in zip(meshes[::10], truth[::10])]
    return 100 * float(np.sqrt(np.mean(np.square(np.concatenate(d))))) / diagonal


def main():
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--capture", type=Path, required=True,
                        help="a track capture with ground truth")
    parser.add_argument("--rig", type=Path, required=True, help="its rig (rig.h5)")
    parser.add_argument("--frames", type=int, help="the first N frames (default: all)")
    parser.add_argument("--every", type=int, default=1,
                        help="of those, every k-th (a k times lower frame rate)")
    parser.add_argument("--runs", type=int, default=1, help="runs per input (see above)")
    parser.add_argument("--inputs", default="points,both,silhouettes",
                        help="comma-separated: points, both, silhouettes")
    parser.add_argument("--set", nargs="*", default=[], metavar="KEY=JSON",
                        help="TrackOptions settings, e.g. samples=2500")
    parser.add_argument("--against", nargs="+", metavar="KEY=JSON",
                        help="settings of a second tracker (over --set's) that takes turns "
                             "with the first on every frame: the table gives both and the "
                             "median of the per-frame time ratios, second / first. The "
                             "observations are prepared once, for --set")
    args = parser.parse_args()

    capture = load_capture(args.capture)
    rig = read_rig(args.rig)
    settings = parse_settings(args.set)
    options = TrackOptions(**settings)
    sets = {"set": settings}
    if args.against:
        sets["against"] = {**settings, **parse_settings(args.against)}
    frames = capture.frames[:args.frames][::args.every]
    m = rig.template_vertices.shape[0]
    truth = np.stack([capture.read_truth(f, expect_vertices=m) for f in frames])
    diagonal = bbox_diagonal(rig.template_vertices)
    spacing = Tracker(rig, options).spacing
    clouds = [read_observation(capture.reconstruction_path(f)) for f in frames] \
        if capture.has("reconstructions") else None
    start = time.perf_counter()
    if clouds is not None:
        clouds = [Cloud.build(p, n, samples=options.data_samples, seed=options.seed)
                  for p, n in clouds]
    preparing = (time.perf_counter() - start) / len(frames)
    cameras = capture.load_cameras()
    start = time.perf_counter()
    contours = [contour_views([read_observed(capture, c, f) for c in cameras], cameras,
                              reference=rig.template_vertices, sample_spacing=spacing)
                for f in frames]
    outlining = (time.perf_counter() - start) / len(frames)
    none = [None] * len(frames)
    inputs = {"points": (clouds, none), "both": (clouds, contours),
              "silhouettes": (none, contours)}
    rows, ratios = [], {}
    for name in args.inputs.split(","):
        observed, seen = inputs[name]
        if observed is None:
            continue
        # As the track stage's temporal shape auto, unless set.
        shape = {"temporal_shape": auto_temporal_shape(clouds=name != "silhouettes")}
        for run in range(args.runs):
            results = track(rig, [TrackOptions(**{**shape, **st}) for st in sets.values()],
                            observed, seen, run)
            for label, result in zip(sets, results):
                meshes, work = result["meshes"], result["work"]
                errors = frame_errors(meshes, truth, diagonal)
                rows.append({
                    "input": name, "options": label, "run": run, "frames": len(frames),
                    "RMS %": float(np.sqrt(np.mean(errors ** 2))),
                    "worst %": float(errors.max()), "worst frame": frames[np.argmax(errors)],
                    "surface %": surface_distance(meshes, truth, rig.template_faces, diagonal),
                    "volume %": 100 * float(np.mean(mesh_volume(meshes, rig.template_faces)
                                                    / mesh_volume(truth, rig.template_faces)
                                                    - 1)),
                    "ms/frame": 1000 * float(np.median(result["seconds"])),
                    "steps": float(work[0]), "factors": float(work[1]),
                    "matchings": float(work[2]), "retried": result["retried"],
                    "lost": result["lost"]})
            print(table(rows[-len(sets):], list(rows[-1])), flush=True)
            if len(results) == 2:
                ratios.setdefault(name, []).append(results[1]["seconds"]
                                                   / results[0]["seconds"])
    print(table(rows, list(rows[0])))
    for name, r in ratios.items():
        r = np.concatenate(r)
        print(f"{name}: against / set, per-frame time ratio: median {np.median(r):.3f} "
              f"(quartiles {np.quantile(r, 0.25):.3f}-{np.quantile(r, 0.75):.3f}, "
              f"{len(r)} frames)")
    prepared = "" if clouds is None else f"preparing the clouds: {1000 * preparing:.1f} ms, "
    print(f"settings: {args.set or 'defaults'}; {prepared}reading and outlining the "
          f"silhouettes: {1000 * outlining:.0f} ms a frame; load average (1 min): "
          f"{os.getloadavg()[0]:.2f} on {os.cpu_count()} cores")


if __name__ == "__main__":
    main()
