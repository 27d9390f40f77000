"""Benchmark of the plan-fit, fit and regenerate stages (issue 4). Prints tables.

    python tests/benchmarks/bench_fit.py --rig RIG.h5 --frames FRAMES.npy   # all tables
    python tests/benchmarks/bench_fit.py ... --only fig5,seeds               # some of them
    python tests/benchmarks/bench_fit.py ... --only fig5 --fig5-frames 50    # as the report
    python tests/benchmarks/bench_fit.py --only scaling                      # synthetic H only

RIG.h5 is a crane rig (cagetrack.rig.write_rig); FRAMES.npy the 175 crane frames as one
(F, m, 3) float64 array (made from ../shared's meshes on first use); every table but the
scaling one needs both. Errors are against the true frames, over all vertices and frames:
RMS and max in % of the template's bounding-box diagonal, max also in cm (scene units are
metres); edge-length variation is the mean over edges and frames of |l - l*| / l*;
volume variation the RMS over frames of (V - V*) / V*.

Times are in-process medians over --repeat runs with BLAS pinned to one thread (set
before numpy is imported), each next to a baseline measured in the same run. The
scaling table runs every size in a fresh subprocess so its peak memory (VmHWM) is its
own.
"""

from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import argparse  # noqa: E402
import json  # noqa: E402
import subprocess  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402
from benchcases import CRANE, crane_sequence, peak_rss_mb  # noqa: E402
from benchtable import table  # noqa: E402

from cagetrack.capture.frames import evenly_spaced  # noqa: E402
from cagetrack.coords.deform import deform  # noqa: E402
from cagetrack import settings  # noqa: E402
from cagetrack.fit.constraints import select_constraints  # noqa: E402
from cagetrack.fit.curve import accuracy_curve  # noqa: E402
from cagetrack.fit.solver import CageFitter, FitOptions  # noqa: E402
from cagetrack.fit.temporal import smooth_in_time  # noqa: E402
from cagetrack.fit.weight import choose_weight  # noqa: E402
from cagetrack.geom.mesh import bbox_diagonal  # noqa: E402
from cagetrack.score.metrics import shape_errors  # noqa: E402

TEMPORAL = (0.03, 0.1, 0.3)                 # temporal smoothing weights tried on LS fits
PAPER = FitOptions(rotations=False)
OURS = FitOptions()


def median_seconds(fn, repeat: int) -> float:
    fn()                                                   # warm caches and allocations
    times = []
    for _ in range(repeat):
        start = time.perf_counter()
        fn()
        times.append(time.perf_counter() - start)
    return float(np.median(times))


def show(title: str, header: list[str], rows: list[list]) -> None:
    """Print a titled table, one list of cells per row, in the order of ``header``."""
    print(f"\n{title}\n")
    print(table([dict(zip(header, r)) for r in rows], header))


class Crane:
    """The rig, the true frames and the error measures of one benchmark run."""

    def __init__(self, rig_path: Path, frames_path: Path):
        from cagetrack.rig.store import read_rig

        self.rig = read_rig(rig_path)
        self.frames = crane_sequence(frames_path)[0]
        self.diag = bbox_diagonal(self.rig.template_vertices)
        self.m, self.n = self.rig.weights.shape

    def errors(self, cages: np.ndarray) -> dict:
        meshes = deform(self.rig.weights, cages)
        e = shape_errors(meshes, self.frames, self.rig.template_faces)
        dist = np.linalg.norm(meshes - self.frames, axis=2)
        return {"rms": 100 * np.sqrt(np.mean(dist ** 2)) / self.diag,
                "max_diag": 100 * dist.max() / self.diag, "max": 100 * dist.max(),
                "edge": float(np.mean(e["edge_length_variation"])),
                "volume": float(np.sqrt(np.mean(e["volume_variation"] ** 2)))}

    def subspace_optimum(self) -> np.ndarray:
        """Least-squares cages with every vertex and no regularization (the floor)."""
        coef = np.linalg.lstsq(self.rig.weights, self.frames.transpose(1, 0, 2).reshape(
            self.m, -1), rcond=None)[0]
        return coef.reshape(self.n, -1, 3).transpose(1, 0, 2)

    def plan(self, fraction: float, *, strategy: str, seed: int, weight, options: FitOptions):
        """(fitter, constraints, scale-free weight); ``weight`` a number, "auto" or "oracle"."""
        s = select_constraints(self.rig.template_vertices, fraction=fraction, seed=seed,
                               strategy=strategy)
        if weight == "auto":
            cal = evenly_spaced(range(self.frames.shape[0]), 8)
            fitter, w, _ = choose_weight(self.rig, s, self.frames[cal][:, s], options=options)
            return fitter, s, w
        if weight == "oracle":                    # best in hindsight, against the truth
            best = None
            for w in 10.0 ** (np.arange(-12, 5) / 4):
                fitter = CageFitter.solve(self.rig, s, weight=w, options=options)
                rms = self.errors(fitter.fit(self.frames[:, s]))["rms"]
                if best is None or rms < best[0]:
                    best = (rms, fitter, w)
            return best[1], s, best[2]
        return CageFitter.solve(self.rig, s, weight=weight, options=options), s, weight

    def fit_row(self, fitter, s, repeat: int, targets=None) -> tuple[dict, float]:
        v = self.frames[:, s] if targets is None else targets
        per_frame = median_seconds(lambda: fitter.fit(v), repeat) / v.shape[0]
        return self.errors(fitter.fit(v)), 1e3 * per_frame


def fig5(crane: Crane, count: int | None = None) -> None:
    """The accuracy curve of the report (cagetrack.fit.accuracy_curve) on ``count`` evenly
    spaced frames (None: all): the paper's fit and the workflow's defaults."""
    frames = np.arange(crane.frames.shape[0])
    picked = frames if count is None else np.array(evenly_spaced(frames, count))
    floor = crane.errors(crane.subspace_optimum())
    fit = settings.block_defaults("fit")
    for label, plan in (
            ("the paper: random S (seed 0), fixed weight 0.1, fixed delta, no least count",
             {"strategy": "random", "seed": 0, "weight": 0.1, "options": PAPER, "minimum": 1}),
            ("the workflow's defaults (fit block), as the report's accuracy curve",
             {"strategy": fit["constraint_strategy"], "seed": fit["seed"],
              "weight": fit["laplacian_weight"],
              "options": FitOptions.from_settings(fit),
              "calibration": crane.frames[evenly_spaced(frames, fit["calibration_frames"])]})):
        rows = [[f"{100 * r['fraction']:g} %", r["constraints"], r["laplacian_weight"],
                 r["weight_choice"], r["rms_error_pct_diag"], r["max_error_pct_diag"],
                 100 * r["max_error"]]
                for r in accuracy_curve(crane.rig, crane.frames[picked], positions=picked,
                                        diagonal=crane.diag, **plan)]
        rows.append(["subspace optimum (all frames)", crane.m, "-", "-", floor["rms"],
                     floor["max_diag"], floor["max"]])
        show(f"Fig. 5 on crane ({picked.size} of {frames.size} frames), {label}",
             ["constraints", "s", "weight", "chosen", "RMS % diag", "max % diag", "max cm"],
             rows)


def ablation(crane: Crane, repeat: int) -> None:
    rows = []
    for fraction in (0.01, 0.05):
        for label, strategy, weight, options in (
                ("random, w 0.1, paper", "random", 0.1, PAPER),
                ("random, w auto, paper", "random", "auto", PAPER),
                ("even, w auto, paper", "even", "auto", PAPER),
                ("even, w auto, rotations (default)", "even", "auto", OURS),
                ("even, w auto, rotations, 2 iterations", "even", "auto",
                 FitOptions(iterations=2)),
                ("even, w oracle, rotations", "even", "oracle", OURS),
                ("even, w oracle, paper", "even", "oracle", PAPER)):
            fitter, s, w = crane.plan(fraction, strategy=strategy, seed=0, weight=weight,
                                      options=options)
            e, ms = crane.fit_row(fitter, s, repeat)
            rows.append([f"{100 * fraction:g} %", label, w, e["rms"], e["max"], e["edge"],
                         e["volume"], ms])
    show("What each choice brings (crane, seed 0; oracle = best weight in hindsight)",
          ["constraints", "fit", "weight", "RMS % diag", "max cm", "edge var", "volume var",
           "fit ms/frame"], rows)


def seeds(crane: Crane, repeat: int) -> None:
    rows = []
    for strategy, weight, options, label in (("random", 0.1, PAPER, "paper (random, 0.1)"),
                                             ("random", "auto", OURS, "random S, defaults"),
                                             ("even", "auto", OURS, "defaults (even S)")):
        rms, mx = [], []
        for seed in range(5):
            fitter, s, _ = crane.plan(0.05, strategy=strategy, seed=seed, weight=weight,
                                      options=options)
            e = crane.errors(fitter.fit(crane.frames[:, s]))
            rms.append(e["rms"])
            mx.append(e["max"])
        rows.append([label, float(np.mean(rms)), float(np.min(rms)), float(np.max(rms)),
                     float(np.mean(mx)), float(np.max(mx))])
    floor = crane.errors(crane.subspace_optimum())["rms"]
    show(f"5 % constraints on crane over seeds 0-4 (subspace optimum RMS {floor:.4g} %)",
          ["fit", "RMS mean", "RMS min", "RMS max", "max cm mean", "max cm worst"], rows)


def corrupted(crane: Crane, s: np.ndarray, kind: str, seed: int = 1) -> np.ndarray:
    """Constraint targets with noise, outliers or noisy frames injected (seeded)."""
    rng = np.random.default_rng(seed)
    v = crane.frames[:, s].copy()
    f, k = v.shape[:2]
    if kind in ("noise", "all"):                  # tracking noise, 0.5 cm per coordinate
        v += rng.normal(scale=0.005, size=v.shape)
    if kind in ("outliers", "all"):               # 2 % of constraints off by 10-30 cm
        count = max(1, k // 50)
        for frame in range(f):
            bad = rng.choice(k, size=count, replace=False)
            way = rng.normal(size=(count, 3))
            v[frame, bad] += way / np.linalg.norm(way, axis=1, keepdims=True) * rng.uniform(
                0.1, 0.3, size=(count, 1))
    if kind in ("noisy frames", "all"):           # 5 % of frames with 3 cm noise everywhere
        bad = rng.choice(f, size=max(1, f // 20), replace=False)
        v[bad] += rng.normal(scale=0.03, size=v[bad].shape)
    return v


def robustness(crane: Crane, repeat: int) -> None:
    s = select_constraints(crane.rig.template_vertices, fraction=0.05, seed=0)
    cal = evenly_spaced(range(crane.frames.shape[0]), 8)
    fitters = {}
    for label, options in (("least squares", OURS),
                           ("Huber 4, 5 iterations", FitOptions(loss="huber", iterations=5)),
                           ("Huber 4, 2 iterations", FitOptions(loss="huber", iterations=2))):
        fitters[label] = choose_weight(crane.rig, s, crane.frames[cal][:, s], options=options)[0]
    positions = np.arange(crane.frames.shape[0])
    rows = []
    for kind in ("clean", "noise", "outliers", "noisy frames", "all"):
        v = crane.frames[:, s] if kind == "clean" else corrupted(crane, s, kind)
        row = [kind]
        for label, fitter in fitters.items():
            e, ms = crane.fit_row(fitter, s, repeat, targets=v)
            row += [e["rms"], e["max"], ms]
        plain = fitters["least squares"].fit(v)
        robust = fitters["Huber 4, 5 iterations"].fit(v)
        for weight in TEMPORAL:
            row.append(crane.errors(smooth_in_time(plain, positions, weight=weight))["rms"])
        row.append(crane.errors(smooth_in_time(robust, positions, weight=0.3))["rms"])
        rows.append(row)
    show("Robustness on crane, 5 % even constraints, weights by leave-one-out on clean "
          "calibration frames; errors against the clean truth",
          ["targets", "LS RMS %", "LS max cm", "LS ms/fr", "Huber RMS %", "Huber max cm",
           "Huber ms/fr", "Huber2 RMS %", "Huber2 max cm", "Huber2 ms/fr"]
          + [f"LS+temporal {w:g}" for w in TEMPORAL] + ["Huber+temporal 0.3"], rows)
    clean, smoothed = rows[0][1], rows[0][10:10 + len(TEMPORAL)]
    verdict = "helps" if min(smoothed) < clean else "does not help"
    print(f"\nTemporal smoothing on clean crane {verdict}: LS RMS {clean:.4g} % -> "
          + ", ".join(f"{e:.4g} % (weight {w:g})" for w, e in zip(TEMPORAL, smoothed)))


def speed(crane: Crane, repeat: int) -> None:
    from cagetrack.io.meshio import _parse_obj, _parse_plain_obj

    s = select_constraints(crane.rig.template_vertices, fraction=0.05, seed=0)
    v = np.ascontiguousarray(crane.frames[:, s])
    f = v.shape[0]
    rows = []
    base = None
    for label, options in (("paper (linear, offset + P v)", PAPER),
                           ("rotation-aware, 1 pass", OURS),
                           ("rotation-aware, 2 passes", FitOptions(iterations=2)),
                           ("rotation-aware + Huber, 5 passes",
                            FitOptions(loss="huber", iterations=5))):
        fitter = CageFitter.solve(crane.rig, s, weight=0.1, options=options)
        t = 1e3 * median_seconds(lambda: fitter.fit(v), repeat) / f
        one = 1e3 * median_seconds(lambda: fitter.fit(v[7]), repeat)
        base = base or t
        rows.append([f"fit: {label}", t, one, t / base])
        if options == OURS:                       # the fit stage's chunks of 25 frames
            t = 1e3 * median_seconds(lambda: [fitter.fit(v[i:i + 25]) for i in range(0, f, 25)],
                                     repeat) / f
            rows.append([f"fit: {label}, batches of 25 frames", t, "-", t / base])
    fitter = CageFitter.solve(crane.rig, s, weight=0.1, options=PAPER)
    gather = 1e3 * median_seconds(lambda: crane.frames[:, s], repeat) / f
    rows.append(["fit: gathering v_S from full frames", gather, "-", gather / base])
    cages = fitter.fit(v)
    h64 = np.ascontiguousarray(crane.rig.weights)
    h32 = h64.astype(np.float32)
    loop = None
    for label, fn in (("regenerate: float64, one product per frame (old stage)",
                       lambda: [h64 @ c for c in cages]),
                      ("regenerate: float64, one product for all frames",
                       lambda: deform(h64, cages)),
                      ("regenerate: float32, one product for all frames",
                       lambda: deform(h32, cages)),
                      ("regenerate: float32, one frame", lambda: deform(h32, cages[7]))):
        t = 1e3 * median_seconds(fn, repeat) / (1 if "one frame" in label else f)
        loop = loop or t
        rows.append([label, t, "-", t / loop])
    data = (CRANE / "mesh_0007.obj").read_bytes()
    general = 1e3 * median_seconds(lambda: _parse_obj(b"#\n" + data), repeat)
    plain = 1e3 * median_seconds(lambda: _parse_plain_obj(data), repeat)
    rows.append(["read OBJ frame: general parser", general, "-", 1.0])
    rows.append(["read OBJ frame: plain fast path", plain, "-", plain / general])
    show(f"Speed on crane in-process (m = {crane.m}, n = {crane.n}, s = {s.size}, F = {f}; "
          f"ratios against the first row of each group)",
          ["step", "ms per frame (batch of F)", "ms for one frame alone", "ratio"], rows)


def scaling_case(m: int, n: int, frames: int, repeat: int) -> dict:
    """Times and memory of plan, fit and regenerate for a synthetic rig (m × n)."""
    from scipy.spatial import ConvexHull

    from cagetrack.geom.laplacian import cotangent_laplacian
    from cagetrack.rig.store import Rig

    rng = np.random.default_rng(0)
    sphere = rng.normal(size=(n, 3))
    sphere /= np.linalg.norm(sphere, axis=1, keepdims=True)
    hull = ConvexHull(sphere)
    faces = hull.simplices.astype(np.int64)
    lap = cotangent_laplacian(sphere, faces)
    h = rng.random((m, n), dtype=np.float32)
    h /= h.sum(axis=1, keepdims=True)
    s = np.sort(rng.choice(m, size=max(n, m // 20), replace=False))
    rig = Rig(weights=h, cage_vertices=sphere, cage_faces=faces, template_vertices=None,
              template_faces=None, laplacian=lap, delta=lap @ sphere)
    start = time.perf_counter()
    fitters = {o: CageFitter.solve(rig, s, weight=0.1, options=opt)
               for o, opt in (("paper", PAPER), ("rotations", OURS))}
    plan = (time.perf_counter() - start) / 2
    targets = fitters["paper"].weights_s @ (sphere + 0.01 * rng.normal(size=(frames, n, 3)))
    fit = {o: 1e3 * median_seconds(lambda: fitter.fit(targets), repeat) / frames
           for o, fitter in fitters.items()}
    cages = fitters["paper"].fit(targets)
    regen = 1e3 * median_seconds(lambda: deform(h, cages), repeat) / frames
    return {"m": m, "n": n, "s": int(s.size), "plan_s": plan, "fit_ms": fit["paper"],
            "fit_rot_ms": fit["rotations"], "regen_ms": regen,
            "h32_mb": h.nbytes / 2**20, "solver_mb": 2 * n * s.size * 8 / 2**20,
            "peak_mb": peak_rss_mb()}


def scaling(repeat: int, sizes: list[tuple[int, int]], frames: int) -> None:
    rows = []
    for m, n in sizes:
        proc = subprocess.run([sys.executable, __file__, "--scaling-case", f"{m},{n}",
                               "--repeat", str(repeat), "--scaling-frames", str(frames)],
                              capture_output=True, text=True)
        if proc.returncode:
            rows.append([m, n, "-", "failed: " + proc.stderr.strip().splitlines()[-1]])
            continue
        r = json.loads(proc.stdout.strip().splitlines()[-1])
        rows.append([m, n, r["s"], r["plan_s"], r["fit_ms"], r["fit_rot_ms"], r["regen_ms"],
                     r["h32_mb"], r["solver_mb"], r["peak_mb"]])
    show(f"Scaling with synthetic dense H (5 % constraints, weight 0.1, {frames} frames per "
          "batch; plan = one QR solve; regenerate with float32 H; peak = the "
          "subprocess's peak resident memory)",
          ["m", "n", "s", "plan s", "fit ms/frame", "fit+rot ms/frame", "regen ms/frame",
           "H f32 MB", "P+H_S MB", "peak MB"], rows)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--rig", type=Path, help="crane rig (every table but scaling)")
    parser.add_argument("--frames", type=Path, help="crane frames as one .npy (made on "
                        "first use from ../shared's meshes)")
    parser.add_argument("--repeat", type=int, default=7)
    parser.add_argument("--only", default="fig5,ablation,seeds,robustness,speed,scaling")
    parser.add_argument("--fig5-frames", type=int, help="fig5: this many evenly spaced "
                        "frames, as the report's accuracy curve (default: all)")
    parser.add_argument("--scaling-frames", type=int, default=25)
    parser.add_argument("--scaling-sizes", default="10000x141,10000x300,10000x1000,"
                        "100000x141,100000x300,100000x1000,1000000x141,1000000x300,"
                        "1000000x1000")
    parser.add_argument("--scaling-case", help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.scaling_case:
        m, n = (int(x) for x in args.scaling_case.split(","))
        print(json.dumps(scaling_case(m, n, args.scaling_frames, args.repeat)))
        return
    parts = args.only.split(",")
    print(f"# bench_fit: {' '.join(sys.argv[1:]) or '(defaults)'}; BLAS threads "
          f"{os.environ['OMP_NUM_THREADS']}; load average {os.getloadavg()[0]:.2f} at start")
    if set(parts) - {"scaling"}:
        if args.rig is None or args.frames is None:
            parser.error(f"--rig and --frames are needed for {sorted(set(parts) - {'scaling'})}")
        crane = Crane(args.rig, args.frames)
        print(f"# crane: {crane.frames.shape[0]} frames, m = {crane.m}, n = {crane.n}, "
              f"diagonal {crane.diag:.4g} m; rig {args.rig}")
        if "fig5" in parts:
            fig5(crane, args.fig5_frames)
        for name, fn in (("ablation", ablation), ("seeds", seeds),
                         ("robustness", robustness), ("speed", speed)):
            if name in parts:
                fn(crane, args.repeat)
    if "scaling" in parts:
        sizes = [tuple(int(x) for x in size.split("x")) for size in args.scaling_sizes.split(",")]
        scaling(max(3, args.repeat // 2), sizes, args.scaling_frames)
    print(f"\n# load average {os.getloadavg()[0]:.2f} at end")


if __name__ == "__main__":
    main()
