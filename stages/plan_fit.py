"""Choose the constraints S and the Laplacian weight; precompute the fit of eq. 3 once."""

import argparse
from pathlib import Path

import numpy as np

from cagetrack import settings
from cagetrack.capture import evenly_spaced, load_capture
from cagetrack.cli import log, run
from cagetrack.fit import FitOptions, plan_fit, read_constraint_list, write_solver
from cagetrack.io import read_json
from cagetrack.rig import read_rig


def main(args):
    fit = settings.block("fit", args.settings)
    rig = read_rig(args.rig)
    m = rig.weights.shape[0]
    options = FitOptions.from_settings(fit)
    explicit = fit["constraints_file"]
    frames, whole = [], None
    if fit["laplacian_weight"] == "auto" or (fit["constraint_strategy"] == "adaptive"
                                             and not explicit):
        if args.capture_json is None:
            parser.error("laplacian_weight auto and constraint_strategy adaptive need "
                         "--capture-json")
        capture = load_capture(read_json(args.capture_json)["root"])
        frames = evenly_spaced(capture.frames, fit["calibration_frames"])
        whole = np.stack([capture.read_frame(f, expect_vertices=m) for f in frames])
    fitter, constraints, params = plan_fit(
        rig, fraction=fit["constraint_fraction"], strategy=fit["constraint_strategy"],
        seed=fit["seed"], weight=fit["laplacian_weight"], options=options, calibration=whole,
        calibration_frames=frames,
        constraints=read_constraint_list(explicit, m) if explicit else None)
    log.info("%d of %d vertices constrained (%s); Laplacian weight %.4g (%s), effective %.4g",
             constraints.size, m, params["strategy"], params["laplacian_weight"],
             params["weight_choice"], fitter.weight_effective)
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
