"""Choose the constraints S and the Laplacian weight; precompute the fit of eq. 3 once."""

import argparse
from pathlib import Path

import numpy as np

from cagetrack.capture import evenly_spaced, load_capture
from cagetrack.cli import log, number_or_auto, run
from cagetrack.fit import (CANDIDATES, CageFitter, FitOptions, LOSSES, PER_CAGE_VERTEX, STRATEGIES,
                           adaptive_constraints, choose_weight, read_constraint_list,
                           select_constraints, write_solver)
from cagetrack.io import read_json
from cagetrack.rig import read_rig
from cagetrack.settings import default


def main(args):
    rig = read_rig(args.rig)
    m = rig.weights.shape[0]
    options = FitOptions(rotations=args.rotations, loss=args.loss,
                         huber_threshold=args.huber_threshold, iterations=args.fit_iterations,
                         temporal_weight=args.temporal_weight)
    adaptive = args.constraint_strategy == "adaptive" and not args.constraints_file
    if args.laplacian_weight == "auto" or adaptive:
        if args.capture_json is None:
            parser.error("--laplacian-weight auto and --constraint-strategy adaptive need "
                         "--capture-json")
        capture = load_capture(read_json(args.capture_json)["root"])
        frames = evenly_spaced(capture.frames, args.calibration_frames)
        whole = np.stack([capture.read_frame(f, expect_vertices=m) for f in frames])
    # At least PER_CAGE_VERTEX per cage vertex: a large cage is otherwise left to the
    # prior between the constraints.
    minimum = PER_CAGE_VERTEX * rig.cage_vertices.shape[0]
    if args.constraints_file:
        constraints = read_constraint_list(args.constraints_file, m)
        strategy = "explicit"
    elif adaptive:
        fixed = None if args.laplacian_weight == "auto" else args.laplacian_weight
        constraints = adaptive_constraints(rig, whole, fraction=args.constraint_fraction,
                                           seed=args.seed, minimum=minimum, weight=fixed,
                                           options=options)
        strategy = "adaptive"
    else:
        constraints = select_constraints(rig.template_vertices, fraction=args.constraint_fraction,
                                         seed=args.seed, strategy=args.constraint_strategy,
                                         minimum=minimum)
        strategy = args.constraint_strategy
    params = {"constraint_fraction": constraints.size / m, "constraints": int(constraints.size),
              "seed": args.seed, "strategy": strategy}
    if args.laplacian_weight == "auto":
        # The frames are whole meshes: score each weight on the vertices the fit does not
        # see (leave-one-out favours smoothing); leave-one-out only when all are constrained.
        choice = "heldout" if constraints.size < m else "loo"
        fitter, weight, scores = choose_weight(rig, constraints, whole[:, constraints],
                                               options=options,
                                               frames=whole if choice == "heldout" else None)
        params.update(laplacian_weight=weight, weight_choice=choice,
                      weight_search={"calibration_frames": frames, "candidates": list(CANDIDATES),
                                     f"{choice}_rms": scores})
    else:
        fitter = CageFitter.solve(rig, constraints, weight=args.laplacian_weight, options=options)
        params.update(laplacian_weight=args.laplacian_weight, weight_choice="fixed")
    log.info("%d of %d vertices constrained (%s); Laplacian weight %.4g (%s), effective %.4g",
             constraints.size, m, strategy, params["laplacian_weight"], params["weight_choice"],
             fitter.weight_effective)
    write_solver(args.out, fitter, constraints, params)


parser = argparse.ArgumentParser(prog="plan_fit", description=__doc__)
parser.add_argument("--rig", required=True, type=Path)
parser.add_argument("--capture-json", type=Path,
                    help="capture.json of the check stage; needed by --laplacian-weight auto")
parser.add_argument("--constraint-fraction", type=float,
                    default=default("constraint_fraction"))
parser.add_argument("--constraint-strategy", choices=STRATEGIES,
                    default=default("constraint_strategy"))
parser.add_argument("--constraints-file", type=Path,
                    help="explicit zero-based vertex indices; overrides fraction and strategy")
parser.add_argument("--laplacian-weight", type=number_or_auto(0.0),
                    default=default("laplacian_weight"),
                    help="scale-free weight, or 'auto' (the error of the unconstrained vertices "
                         "of calibration frames)")
parser.add_argument("--calibration-frames", type=int,
                    default=default("weight_calibration_frames"))
parser.add_argument("--rotations", action=argparse.BooleanOptionalAction,
                    default=default("fit_rotations"),
                    help="rotation-aware differential coordinates")
parser.add_argument("--loss", choices=LOSSES, default=default("fit_loss"))
parser.add_argument("--huber-threshold", type=float,
                    default=default("fit_huber_threshold"))
parser.add_argument("--fit-iterations", type=int, default=default("fit_iterations"))
parser.add_argument("--temporal-weight", type=float,
                    default=default("fit_temporal_weight"))
parser.add_argument("--seed", type=int, default=default("seed"))
parser.add_argument("--out", required=True, type=Path)

if __name__ == "__main__":
    run(main, parser)
