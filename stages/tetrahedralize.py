"""Tetrahedralize the cage's interior (fTetWild), boundary snapped onto the cage.

Only harmonic coordinates need it; the tet mesh is kept because fTetWild is not
reproducible, so the rig can be rebuilt from exactly the mesh it used.
"""

import argparse
from pathlib import Path

from cagetrack import settings
from cagetrack.cli import log, run
from cagetrack.coords import tetrahedralize_cage, write_tetmesh
from cagetrack.io import read_mesh


def main(args):
    tets = settings.block("tets", args.settings)
    cage, cage_faces = read_mesh(args.cage)
    log.info("tetrahedralizing a %d-vertex cage (edge length %.3g of the diagonal after %d "
             "refinements, stop energy %g)", cage.shape[0], tets["edge_length"],
             tets["refinements"], tets["stop_energy"])
    mesh = tetrahedralize_cage(cage, cage_faces, edge_length=tets["edge_length"],
                               refinements=tets["refinements"],
                               stop_energy=tets["stop_energy"], threads=args.threads)
    log.info("tet mesh: %d vertices, %d tets; boundary snapped by up to %.3g",
             mesh.vertices.shape[0], mesh.tets.shape[0], mesh.max_snap)
    write_tetmesh(args.out, mesh, tets)


parser = argparse.ArgumentParser(prog="tetrahedralize", description=__doc__)
parser.add_argument("--cage", required=True, type=Path)
settings.add_option(parser, "tets")
parser.add_argument("--threads", type=int, default=1)
parser.add_argument("--out", required=True, type=Path)

if __name__ == "__main__":
    run(main, parser)
