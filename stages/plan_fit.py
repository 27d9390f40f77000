"""Choose the constraints S and precompute the fit of eq. 3 once for every frame job."""

import argparse
from pathlib import Path

from cagetrack.cli import log, run
from cagetrack.constraints import select_constraints
from cagetrack.fit import CageFitter, write_solver
from cagetrack.rig import read_rig


def main(args):
    rig = read_rig(args.rig)
    m = rig.weights.shape[0]
    constraints = select_constraints(m, fraction=args.constraint_fraction, seed=args.seed)
    fitter = CageFitter.solve(rig.weights[constraints], rig.laplacian, rig.delta,
                              weight=args.laplacian_weight)
    log.info("%d of %d vertices constrained; effective Laplacian weight %.4g",
             constraints.size, m, fitter.weight_effective)
    write_solver(args.out, fitter, constraints,
                 {"constraint_fraction": args.constraint_fraction, "seed": args.seed,
                  "strategy": "random", "laplacian_weight": args.laplacian_weight})


parser = argparse.ArgumentParser(prog="plan_fit", description=__doc__)
parser.add_argument("--rig", required=True, type=Path)
parser.add_argument("--constraint-fraction", type=float, default=0.05)
parser.add_argument("--laplacian-weight", type=float, default=0.1)
parser.add_argument("--seed", type=int, default=0)
parser.add_argument("--out", required=True, type=Path)

if __name__ == "__main__":
    run(main, parser)
