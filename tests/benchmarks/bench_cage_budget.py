"""Benchmark of the cage against its budget (issue 14). Prints a table.

    python tests/benchmarks/bench_cage_budget.py                    # 141, 240, 400 vertices
    python tests/benchmarks/bench_cage_budget.py --budgets 141 --methods current
    python tests/benchmarks/bench_cage_budget.py --template figure
    python tests/benchmarks/bench_cage_budget.py --methods current --seeds 0,1,2,3

For each cage size and method, the whole chain the workflow runs on crane with its
defaults: ``build_sequence_cage`` on the frames of ``motion_frames`` (``cage_s``, what
prepare_cage spends), fTetWild at edge length 0.02 with one refinement, harmonic
coordinates (cholespy), then

- the subspace optimum: every frame projected by least squares onto span(H), all
  vertices, no regularization (``sub_*``);
- the fit: 5 % of the vertices constrained (even coverage), rotations, the Laplacian
  weight with the least RMS error of the unconstrained vertices of 8 evenly spaced frames
  (``fit_*``, ``weight``, ``constraints``); and the same with max(5 %, 3 n) vertices
  constrained (``fit3n_*``, ``weight3n``; n cage vertices: as many constrained
  coordinates as the cage has unknowns, three times over), the workflow's fit with even
  constraints; and the latter with the weight chosen by leave-one-out of the constraints,
  the choice before issue 14 (``fit3n_loo_*``); and the constraints placed as the workflow
  places them by default, ``constraint_strategy: adaptive`` (``fitad_*``, ``weightad``);

RMS in % of the template's bounding-box diagonal, max in cm (scene units are metres),
with where the max is: frame, vertex and its height as a fraction of the template's
(crane's crotch is at 0.435, its knees at 0.25). ``bridged``: of the pairs of vertices
closer than 6 clearances in the template that move 3x apart (``parting_pairs``; on crane
the legs below the crotch), how many the cage joins (the straight segment between them
stays inside the cage).

``--seeds``: one row per seed of the constraint choice (the cage does not depend on it).

Methods: ``current`` is this tree; ``head`` is ``cagetrack/cage/build.py`` as committed
(``git show HEAD:...``, run against this tree's other modules), the baseline of the same
run. Each configuration runs once in a fresh subprocess (MeshLab starts clean), BLAS on one
thread as prepare_cage runs it; times are single runs, compare them within a run only.
"""

from __future__ import annotations

import argparse
import importlib.util
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from benchcases import load_case
from benchtable import table

REPO = Path(__file__).resolve().parents[2]


def head_build_sequence_cage():
    """``build_sequence_cage`` of the committed build.py, imported from ``git show``."""
    source = subprocess.run(["git", "-C", str(REPO), "show", "HEAD:cagetrack/cage/build.py"],
                            capture_output=True, text=True, check=True).stdout
    path = Path(tempfile.mkdtemp()) / "cage_build_head.py"
    path.write_text(source)
    spec = importlib.util.spec_from_file_location(path.stem, path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module.build_sequence_cage


def _where(dist: np.ndarray, template: np.ndarray) -> str:
    """``frame/vertex/height`` of the largest entry of (F, m) ``dist``."""
    frame, vertex = np.unravel_index(np.argmax(dist), dist.shape)
    y = template[:, 1]
    return f"{frame}/{vertex}/{(y[vertex] - y.min()) / np.ptp(y):.3f}"


def run_one(spec: dict) -> dict:
    """One (method, budget), in this process."""
    from cagetrack.cage.build import build_sequence_cage
    from cagetrack.cage.check import bridged_pairs
    from cagetrack.cage.motion import motion_frames, parting_pairs
    from cagetrack.capture.frames import evenly_spaced
    from cagetrack.coords.deform import deform
    from cagetrack.coords.subspace import subspace_projection
    from cagetrack.coords.tetmesh import tetrahedralize_cage
    from cagetrack.fit.constraints import select_constraints
    from cagetrack.fit.placement import adaptive_constraints
    from cagetrack.fit.solver import FitOptions
    from cagetrack.fit.weight import choose_weight
    from cagetrack.geom.mesh import bbox_diagonal
    from cagetrack.rig.build import build_harmonic_rig

    template, faces, seq = load_case(spec["template"], Path(spec["cache"]))
    diag = bbox_diagonal(template)
    method = spec["method"]
    build = head_build_sequence_cage() if method == "head" else build_sequence_cage
    picks = motion_frames(seq.shape[0])
    start = time.perf_counter()
    cv, cf, index, _ = build(template, faces, seq[picks], target_vertices=spec["budget"])
    out = {"cage_s": time.perf_counter() - start, "cage_vertices": int(cv.shape[0]),
           "floats": 3 * int(cv.shape[0]),
           "reference": "template" if index is None else int(picks[index])}
    model = template if index is None else seq[picks[index]]
    pairs, _ = parting_pairs(template, seq[picks], 6 * 0.005 * diag)
    out["bridged"] = (f"{int(bridged_pairs(cv, cf, model[pairs[:, 0]], model[pairs[:, 1]]).sum())}"
                      f"/{len(pairs)}")
    mesh = tetrahedralize_cage(cv, cf, edge_length=0.02, refinements=1, stop_energy=10.0,
                               threads=2)
    rig = build_harmonic_rig(mesh, cv, cf, model, faces, solver="cholespy")
    dist = np.linalg.norm(seq - subspace_projection(rig.weights, seq), axis=2)
    out.update(sub_rms_pct=100 * np.sqrt(np.mean(dist ** 2)) / diag,
               sub_max_cm=100 * dist.max(), sub_where=_where(dist, template))
    calibration = evenly_spaced(range(seq.shape[0]), 8)
    per_cage_vertex = max(0.05, 3 * cv.shape[0] / model.shape[0])
    for suffix, fraction, heldout in (("", 0.05, True), ("3n", per_cage_vertex, True),
                                      ("3n_loo", per_cage_vertex, False),
                                      ("ad", per_cage_vertex, True)):
        if suffix == "ad":
            constraints = adaptive_constraints(rig, seq[calibration], fraction=fraction,
                                               seed=spec["seed"], options=FitOptions())
        else:
            constraints = select_constraints(model, fraction=fraction, seed=spec["seed"],
                                             strategy="even")
        fitter, weight, _ = choose_weight(rig, constraints, seq[calibration][:, constraints],
                                          options=FitOptions(),
                                          frames=seq[calibration] if heldout else None)
        dist = np.linalg.norm(deform(rig.weights, fitter.fit(seq[:, constraints])) - seq,
                              axis=2)
        out.update({f"constraints{suffix}": int(constraints.size), f"weight{suffix}": weight,
                    f"fit{suffix}_rms_pct": 100 * np.sqrt(np.mean(dist ** 2)) / diag,
                    f"fit{suffix}_max_cm": 100 * dist.max(),
                    f"fit{suffix}_where": _where(dist, template)})
    return out


def main():
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--one", help=argparse.SUPPRESS)
    parser.add_argument("--budgets", default="141,240,400")
    parser.add_argument("--methods", default="head,current")
    parser.add_argument("--template", default="crane/0", help="crane/N or figure")
    parser.add_argument("--seeds", default="0", help="constraint seeds, one row each")
    parser.add_argument("--cache", type=Path, default=Path(tempfile.gettempdir()) / "crane.npy",
                        help="crane frames as one .npy (made on first use)")
    args = parser.parse_args()
    if args.one:
        print(json.dumps(run_one(json.loads(args.one))))
        return
    env = {**os.environ, "OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1"}
    rows = []
    for budget in (int(b) for b in args.budgets.split(",")):
        for method, seed in ((m, int(k)) for m in args.methods.split(",")
                             for k in args.seeds.split(",")):
            spec = {"method": method, "budget": budget, "template": args.template,
                    "cache": str(args.cache), "seed": seed}
            proc = subprocess.run([sys.executable, __file__, "--one", json.dumps(spec)],
                                  env=env, capture_output=True, text=True)
            if proc.returncode:
                rows.append({"method": method, "budget": budget, "seed": seed,
                             "cage_vertices": proc.stderr.strip().splitlines()[-1][:60]})
                continue
            rows.append({"method": method, "budget": budget, "seed": seed,
                         **json.loads(proc.stdout.strip().splitlines()[-1])})
    print(table(rows, ["budget", "method", "seed", "cage_vertices", "floats", "reference",
                       "cage_s", "bridged", "sub_rms_pct", "sub_max_cm", "sub_where", "constraints",
                       "weight", "fit_rms_pct", "fit_max_cm", "fit_where", "constraints3n",
                       "weight3n", "fit3n_rms_pct", "fit3n_max_cm", "fit3n_where",
                       "weight3n_loo", "fit3n_loo_rms_pct", "fit3n_loo_max_cm",
                       "weightad", "fitad_rms_pct", "fitad_max_cm", "fitad_where"]))


if __name__ == "__main__":
    main()
