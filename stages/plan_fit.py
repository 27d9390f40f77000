"""Choose the constraints S and the Laplacian weight; precompute the fit of eq. 3 once."""

import argparse
from pathlib import Path

import numpy as np

from cagetrack import settings
from cagetrack.capture import evenly_spaced, load_capture
from cagetrack.cli import log, run
from cagetrack.fit import (CANDIDATES, CageFitter, FitOptions, PER_CAGE_VERTEX,
                           adaptive_constraints, choose_weight, read_constraint_list,
                           select_constraints, write_solver)
from cagetrack.io import read_json
from cagetrack.rig import read_rig


def main(args):
    fit = settings.block("fit", args.settings)
    rig = read_rig(args.rig)
    m = rig.weights.shape[0]
    options = FitOptions(rotations=fit["rotations"], loss=fit["loss"],
                         huber_threshold=fit["huber_threshold"], iterations=fit["iterations"],
                         temporal_weight=fit["temporal_weight"])
    weight, fraction, seed = fit["laplacian_weight"], fit["constraint_fraction"], fit["seed"]
    explicit = fit["constraints_file"]
    adaptive = fit["constraint_strategy"] == "adaptive" and not explicit
    if weight == "auto" or adaptive:
        if args.capture_json is None:
            parser.error("laplacian_weight auto and constraint_strategy adaptive need "
                         "--capture-json")
        capture = load_capture(read_json(args.capture_json)["root"])
        frames = evenly_spaced(capture.frames, fit["calibration_frames"])
        whole = np.stack([capture.read_frame(f, expect_vertices=m) for f in frames])
    # At least PER_CAGE_VERTEX per cage vertex: a large cage is otherwise left to the
    # prior between the constraints.
    minimum = PER_CAGE_VERTEX * rig.cage_vertices.shape[0]
    if explicit:
        constraints = read_constraint_list(explicit, m)
        strategy = "explicit"
    elif adaptive:
        fixed = None if weight == "auto" else weight
        constraints = adaptive_constraints(rig, whole, fraction=fraction, seed=seed,
                                           minimum=minimum, weight=fixed, options=options)
        strategy = "adaptive"
    else:
        strategy = fit["constraint_strategy"]
        constraints = select_constraints(rig.template_vertices, fraction=fraction, seed=seed,
                                         strategy=strategy, minimum=minimum)
    params = {"constraint_fraction": constraints.size / m, "constraints": int(constraints.size),
              "seed": seed, "strategy": strategy}
    if weight == "auto":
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
        fitter = CageFitter.solve(rig, constraints, weight=weight, options=options)
        params.update(laplacian_weight=weight, weight_choice="fixed")
    log.info("%d of %d vertices constrained (%s); Laplacian weight %.4g (%s), effective %.4g",
             constraints.size, m, strategy, params["laplacian_weight"], params["weight_choice"],
             fitter.weight_effective)
    write_solver(args.out, fitter, constraints, params)


parser = argparse.ArgumentParser(prog="plan_fit", description=__doc__)
parser.add_argument("--rig", required=True, type=Path)
parser.add_argument("--capture-json", type=Path,
                    help="capture.json of the check stage; needed by laplacian_weight auto "
                         "and constraint_strategy adaptive")
settings.add_option(parser, "fit")
parser.add_argument("--out", required=True, type=Path)

if __name__ == "__main__":
    run(main, parser)
