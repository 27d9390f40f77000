"""Benchmark of tracking without correspondences (issue 10) against a peer. Prints a table.

    python tests/benchmarks/bench_track.py --rig RIG             # crane, all 175 frames
    python tests/benchmarks/bench_track.py --rig RIG --frames 60 --peer-frames 30

RIG is a crane run's rig: results/crane/rig/rig.h5 after ``snakemake --config
capture=CAPTURES/crane``.

The clouds are made in memory as stages/synth_capture.py --track-from points makes them
(cagetrack.synth.points defaults: 20,000 points a frame, noise 0.1 % of the diagonal,
1 % outliers, frame f seeded by (seed, f)); the tracker runs on the crane rig (--rig)
from the rest cage, frame by frame, never seeing the meshes. The peer is probreg's
non-rigid CPD (beta 2, lambda 2, 1000 tracked vertices, 5000 points of the same clouds,
frame to frame from its previous result, --peer-iterations iterations, probreg's stopping
tolerance --peer-tol), run by peer_cpd.py in its own venv (--peer-python). Errors are
against the true meshes over all vertices: RMS over all frames and vertices and the worst
frame's RMS, in % of the template's bounding-box diagonal. Times are wall-clock medians
per frame, in-process, BLAS on one thread, clouds in memory (no file reading); the
machine's load average is printed with them.
"""

from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import argparse  # noqa: E402
import subprocess  # noqa: E402
import tempfile  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402
from benchcases import crane_sequence  # noqa: E402
from benchtable import table  # noqa: E402

from cagetrack.geom.mesh import bbox_diagonal  # noqa: E402
from cagetrack.rig.store import read_rig  # noqa: E402
from cagetrack.synth.points import PointCloudOptions, point_cloud  # noqa: E402
from cagetrack.track.surface import farthest_point_subsample  # noqa: E402
from cagetrack.track import Tracker  # noqa: E402

HERE = Path(__file__).resolve().parent
PEER = Path("/work/venvs/peer/bin/python")


def frame_errors(meshes: np.ndarray, truth: np.ndarray, diagonal: float) -> np.ndarray:
    """Per-frame RMS vertex error, % of the diagonal, (F,)."""
    return 100 * np.sqrt(np.mean(np.sum((meshes - truth) ** 2, axis=2), axis=1)) / diagonal


def summary(name: str, errors: np.ndarray, seconds: np.ndarray) -> dict:
    return {"method": name, "frames": len(errors),
            "RMS %": float(np.sqrt(np.mean(errors ** 2))), "worst %": float(errors.max()),
            "worst frame": int(np.argmax(errors)), "ms/frame": 1000 * float(np.median(seconds))}


def run_tracker(rig, clouds) -> tuple[np.ndarray, np.ndarray, int]:
    tracker = Tracker(rig)
    tracker.start([])
    cages, seconds, lost = [], [], 0
    for points, normals in clouds:
        start = time.perf_counter()        # the cloud's preparation counts, as the peer's
        result = tracker.track(tracker.observe(points=points, normals=normals))
        seconds.append(time.perf_counter() - start)
        cages.append(result.cage)
        lost += result.lost
    return rig.weights @ np.stack(cages), np.array(seconds), lost


def run_peer(python: Path, template, clouds, args) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(args.seed)
    picks = [c[rng.choice(len(c), args.peer_points, replace=False)] for c, _ in clouds]
    tracked = farthest_point_subsample(template, args.peer_vertices)
    with tempfile.TemporaryDirectory() as tmp:
        src, dst = Path(tmp) / "in.npz", Path(tmp) / "out.npz"
        np.savez(src, template=template, tracked=tracked, clouds=np.stack(picks),
                 beta=args.peer_beta, lmd=args.peer_lambda, maxiter=args.peer_iterations,
                 tol=args.peer_tol)
        subprocess.run([str(python), str(HERE / "peer_cpd.py"), str(src), str(dst)],
                       check=True)
        out = np.load(dst)
        return out["meshes"], out["seconds"]


def main():
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--rig", type=Path, required=True, help="a crane run's rig.h5")
    parser.add_argument("--frames", type=int, default=175, help="the first N crane frames")
    parser.add_argument("--cache", type=Path, default=Path(tempfile.gettempdir()) /
                        "crane_frames.npy", help="the crane frames as one .npy (made once)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--peer-python", type=Path, default=PEER,
                        help="python of the peer's venv (skipped if absent)")
    parser.add_argument("--peer-frames", type=int, help="frames for the peer (default: --frames)")
    parser.add_argument("--peer-iterations", type=int, default=50)
    parser.add_argument("--peer-tol", type=float, default=0.0,
                        help="probreg's tolerance (an absolute change of sigma^2 in m^2; "
                             "0: always --peer-iterations; probreg's default 0.001)")
    parser.add_argument("--peer-beta", type=float, default=2.0)
    parser.add_argument("--peer-lambda", type=float, default=2.0)
    parser.add_argument("--peer-vertices", type=int, default=1000)
    parser.add_argument("--peer-points", type=int, default=5000)
    args = parser.parse_args()

    rig = read_rig(args.rig)
    sequence, faces = crane_sequence(args.cache)
    truth = sequence[:args.frames]
    clouds = [point_cloud(v, faces, PointCloudOptions(), np.random.default_rng([args.seed, f]))[:2]
              for f, v in enumerate(truth)]
    diagonal = bbox_diagonal(rig.template_vertices)
    rows = []
    ours, seconds_ours, lost = run_tracker(rig, clouds)
    rows.append(summary("cagetrack (points, normals)", frame_errors(ours, truth, diagonal),
                        seconds_ours) | {"lost": lost})
    meshes, seconds, lost = run_tracker(rig, [(p, None) for p, _ in clouds])
    rows.append(summary("cagetrack (points only)", frame_errors(meshes, truth, diagonal),
                        seconds) | {"lost": lost})
    load = os.getloadavg()[0]
    if args.peer_python.exists():
        count = args.peer_frames or args.frames
        meshes, seconds = run_peer(args.peer_python, rig.template_vertices, clouds[:count], args)
        name = f"probreg CPD ({args.peer_iterations} it, tol {args.peer_tol:g})"
        # Frame 0 is the template itself for the peer: score frames 1.. for both.
        rows.append(summary(name, frame_errors(meshes[1:], truth[1:count], diagonal),
                            seconds[1:]))
        rows.append(summary(f"cagetrack (points, normals), frames 1-{count - 1}",
                            frame_errors(ours[1:count], truth[1:count], diagonal),
                            seconds_ours[1:count]))
    print(table(rows, ["method", "frames", "RMS %", "worst %", "worst frame", "ms/frame",
                       "lost"]))
    print(f"load average (1 min) after the tracker runs: {load:.2f} on {os.cpu_count()} cores")


if __name__ == "__main__":
    main()
