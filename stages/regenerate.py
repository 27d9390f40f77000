"""Regenerate the template from fitted cages (eq. 2: V = H · cage), one mesh per frame."""

import argparse
from pathlib import Path

import numpy as np

from cagetrack.cage import read_cages
from cagetrack.cli import log, run
from cagetrack.coords import deform
from cagetrack.io import write_mesh
from cagetrack.rig import read_rig


def main(args):
    rig = read_rig(args.rig)
    frames, cages = read_cages(args.cages)
    # float32 H: the PLY files store float32 positions, and the product runs twice as fast.
    meshes = deform(rig.weights.astype(np.float32), cages)          # (F, m, 3)
    for frame, vertices in zip(frames, meshes):
        write_mesh(args.out / f"mesh_{frame:04d}.ply", vertices, rig.template_faces)
    log.info("regenerated %d frames into %s", len(frames), args.out)


parser = argparse.ArgumentParser(prog="regenerate", description=__doc__)
parser.add_argument("--rig", required=True, type=Path)
parser.add_argument("--cages", required=True, type=Path)
parser.add_argument("--out", required=True, type=Path, help="folder for mesh_NNNN.ply")

if __name__ == "__main__":
    run(main, parser)
