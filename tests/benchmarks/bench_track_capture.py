"""Benchmark of the tracker on a track capture's own files: clouds, silhouettes, or both.

    python tests/benchmarks/bench_track_capture.py --capture CAPTURES/crane_points \
        --rig results/crane_points/rig/rig.h5
    python tests/benchmarks/bench_track_capture.py --capture CAPTURES/crane_points \
        --rig RIG --inputs silhouettes --runs 3 --set samples=2500
    python tests/benchmarks/bench_track_capture.py --capture CAPTURES/crane_points \
        --rig RIG --inputs both --runs 2 --against contour_reuse=1.0
    python tests/benchmarks/bench_track_capture.py --capture CAPTURES/crane_points \
        --rig RIG --inputs both --versus CAPTURES/crane_hull

Every frame's observations are read and prepared first, as the track stage's reading
thread prepares them (``Tracker.observe``: the reconstruction carved by the
silhouettes, its normals estimated if it has none, its k-d tree; the contours; the
misfit grid), so the times are the tracker's alone, wall-clock, BLAS on one thread; the
frame's work (mean Gauss-Newton steps, factorizations and contour matchings a frame)
does not depend on the machine's load. The reconstructions' kind is decided as the
track stage decides it (``cagetrack.track.classify`` on the first three frames). Each
input the capture has is tracked: its clouds, its clouds with the silhouettes, its
silhouettes alone. Errors are against the capture's ground truth over all vertices:
RMS over all frames, the worst frame's RMS (% of the template's bounding-box diagonal),
the largest vertex error (scene units), the RMS distance of the tracked vertices to the
true surface (what is left when the error is the skin sliding along the surface), and
the tracker's own silhouette misfit. ``--runs k`` repeats each input with the rest cage
moved by 1e-12 of the diagonal (seeds 1..k-1; run 0 is unmoved): the runs differ by
chaos only. ``--every k`` tracks every k-th frame: k times the motion a frame.

Times on a shared machine move by tens of per cent from minute to minute: a second
tracker taking turns with the first on every frame, and the median of the per-frame
time ratios, resolve a few per cent. ``--against`` gives that tracker other settings on
the same observations; ``--versus`` gives it another capture of the same frames (the
same sequence reconstructed another way, e.g. a visual hull against ideal clouds).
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

from cagetrack.capture import load_capture, read_observation, read_observed  # noqa: E402
from cagetrack.geom import bbox_diagonal, surface_distance  # noqa: E402
from cagetrack.rig import read_rig  # noqa: E402
from cagetrack.track import Tracker, TrackOptions, auto_settings, classify  # noqa: E402


def parse_settings(items: list[str]) -> dict:
    """``["samples=2500", "velocity=false"]`` -> TrackOptions keyword arguments."""
    out = {}
    for item in items:
        key, _, value = item.partition("=")
        out[key] = json.loads(value)
    return out


def observed(capture, rig, settings: dict, frames: list[int], inputs: str):
    """Each frame's prepared observations (``Tracker.observe``, by a tracker of the
    ``settings`` and, as the track stage, the ``auto`` values for what it tracks from)
    for ``inputs`` (points, both, silhouettes), the reconstructions' kind, and the
    preparation's seconds a frame; None if the capture has nothing for these inputs."""
    clouds = inputs != "silhouettes" and capture.has("reconstructions")
    if inputs != "silhouettes" and not clouds:
        return None
    cameras = capture.load_cameras()
    masks = [[read_observed(capture, c, f) for c in cameras] for f in frames]
    kind = "surface"
    if clouds:
        kind = classify([(read_observation(capture.reconstruction_path(f))[0], m)
                         for f, m in zip(frames[:3], masks)], cameras,
                        diagonal=bbox_diagonal(rig.template_vertices)).kind
    prepare = Tracker(rig, TrackOptions(**{**auto_settings(clouds=clouds and kind == "surface"),
                                          **settings}))
    start, out = time.perf_counter(), []
    for f, m in zip(frames, masks):
        points, normals = read_observation(capture.reconstruction_path(f)) if clouds \
            else (None, None)
        frame = prepare.observe(points=points, normals=normals, kind=kind, masks=m,
                                cameras=cameras)
        if inputs == "points":       # the silhouettes carve, but add no terms
            frame = dataclasses.replace(frame, contours=None)
        out.append(frame)
    return out, kind, (time.perf_counter() - start) / len(frames)


def track(rig, options: list[TrackOptions], observations: list[list], jitter: int
          ) -> list[dict]:
    """One run of a tracker per option set and observation sequence, the trackers taking
    turns on every frame (in an order that rotates from frame to frame, so that a slow
    phase of the machine hits them all). For each: tracked meshes (F, m, 3), seconds per
    frame (F,), the mean steps, factors and contour matchings a frame (3,), misfits (F,),
    and the frames tracked again and lost."""
    if jitter:
        rest = rig.cage_vertices + 1e-12 * bbox_diagonal(rig.template_vertices) * \
            np.random.default_rng(jitter).standard_normal(rig.cage_vertices.shape)
        rig = dataclasses.replace(rig, cage_vertices=rest)
    trackers = [Tracker(rig, o) for o in options]
    for tracker in trackers:
        tracker.start([])
    runs = [{"cages": [], "seconds": [], "work": [], "fits": [], "retried": 0, "lost": 0}
            for _ in options]
    for i in range(len(observations[0])):
        for k in np.roll(np.arange(len(trackers)), -i):
            start = time.perf_counter()
            result = trackers[k].track(observations[k][i])
            run = runs[k]
            run["seconds"].append(time.perf_counter() - start)
            run["cages"].append(result.cage)
            run["work"].append((result.steps, result.factors, result.contour_matchings))
            run["fits"].append(np.nan if result.fit is None else result.fit)
            run["retried"] += result.retried
            run["lost"] += result.lost
    return [{"meshes": rig.weights @ np.stack(r["cages"]), "seconds": np.array(r["seconds"]),
             "work": np.array(r["work"]).mean(axis=0), "fits": np.array(r["fits"]),
             "retried": r["retried"], "lost": r["lost"]} for r in runs]


def surface_rms(meshes: np.ndarray, truth: np.ndarray, faces: np.ndarray,
                diagonal: float) -> float:
    """RMS distance of the tracked vertices to the true surfaces, % of the diagonal (every
    tenth frame, every fourth vertex: brute force over the faces)."""
    d = [surface_distance(m[::4], t, faces)[0] for m, t in zip(meshes[::10], truth[::10])]
    return 100 * float(np.sqrt(np.mean(np.square(np.concatenate(d))))) / diagonal


def row(name: str, label: str, run: int, result: dict, truth: np.ndarray, rig,
        frames: list[int]) -> dict:
    """A table row of one tracked run."""
    diagonal = bbox_diagonal(rig.template_vertices)
    meshes, work = result["meshes"], result["work"]
    errors = frame_errors(meshes, truth, diagonal)
    fits = result["fits"][np.isfinite(result["fits"])]
    return {"input": name, "tracker": label, "run": run, "frames": len(frames),
            "RMS %": float(np.sqrt(np.mean(errors ** 2))), "worst %": float(errors.max()),
            "worst frame": frames[int(np.argmax(errors))],
            "max": float(np.linalg.norm(meshes - truth, axis=2).max()),
            "surface %": surface_rms(meshes, truth, rig.template_faces, diagonal),
            "misfit %": 100 * float(fits.mean()) if fits.size else float("nan"),
            "ms/frame": 1000 * float(np.median(result["seconds"])),
            "steps": float(work[0]), "factors": float(work[1]), "matchings": float(work[2]),
            "retried": result["retried"], "lost": result["lost"]}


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
    second = parser.add_mutually_exclusive_group()
    second.add_argument("--against", nargs="+", metavar="KEY=JSON",
                        help="settings of a second tracker (over --set's) taking turns with "
                             "the first on every frame, on the same observations")
    second.add_argument("--versus", type=Path,
                        help="another capture of the same frames, tracked by a second "
                             "tracker taking turns with the first")
    args = parser.parse_args()

    capture = load_capture(args.capture)
    rig = read_rig(args.rig)
    settings = parse_settings(args.set)
    frames = capture.frames[:args.frames][::args.every]
    truth = np.stack([capture.read_truth(f, expect_vertices=rig.template_vertices.shape[0])
                      for f in frames])
    captures = {"first": capture}
    if args.versus:
        captures["versus"] = load_capture(args.versus)
    rows, ratios = [], {}
    for name in args.inputs.split(","):
        sets = [{**settings}]
        if args.against:
            sets.append({**settings, **parse_settings(args.against)})
        prepared = {}
        for label, c in captures.items():
            got = observed(c, rig, settings, frames, name)
            if got is not None:
                prepared[label] = got
        if "first" not in prepared:
            continue
        pairs = [(f"set {prepared['first'][1]}", sets[0], prepared["first"][0])]
        if args.against:
            pairs.append((f"against {prepared['first'][1]}", sets[1], prepared["first"][0]))
        elif "versus" in prepared:
            pairs.append((f"versus {prepared['versus'][1]}", sets[0], prepared["versus"][0]))
        for run in range(args.runs):
            options = []
            for label, st, obs in pairs:
                kind = label.split()[-1]
                # As the track stage's temporal shape auto, unless set.
                auto = auto_settings(clouds=name != "silhouettes" and kind == "surface")
                options.append(TrackOptions(**{**auto, **st}))
            results = track(rig, options, [obs for _, _, obs in pairs], run)
            rows += [row(name, label, run, r, truth, rig, frames)
                     for (label, _, _), r in zip(pairs, results)]
            print(table(rows[-len(pairs):], list(rows[-1])), flush=True)
            if len(results) == 2:
                ratios.setdefault(name, []).append(results[1]["seconds"]
                                                   / results[0]["seconds"])
        for label, (_, kind, seconds) in prepared.items():
            print(f"{name}, {label} ({kind}): preparing the observations "
                  f"{1000 * seconds:.0f} ms a frame")
    print(table(rows, list(rows[0])))
    for name, r in ratios.items():
        r = np.concatenate(r)
        print(f"{name}: second / first tracker, per-frame time ratio: median "
              f"{np.median(r):.3f} (quartiles {np.quantile(r, 0.25):.3f}-"
              f"{np.quantile(r, 0.75):.3f}, {len(r)} frames)")
    print(f"settings: {args.set or 'defaults'}; load average (1 min): "
          f"{os.getloadavg()[0]:.2f} on {os.cpu_count()} cores")


if __name__ == "__main__":
    main()
