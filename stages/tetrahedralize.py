"""Tetrahedralize the cage's interior (fTetWild), boundary snapped onto the cage.

Only harmonic coordinates need it; the tet mesh is kept because fTetWild is not
reproducible, so the rig can be rebuilt from exactly the mesh it used.
"""

import argparse
from pathlib import Path

from cagetrack.cli import log, run
from cagetrack.coords import tetrahedralize_cage, write_tetmesh
from cagetrack.io import read_mesh
from cagetrack.settings import default


def main(args):
    cage, cage_faces = read_mesh(args.cage)
    log.info("tetrahedralizing a %d-vertex cage (edge length %.3g of the diagonal after %d "
             "refinements, stop energy %g)", cage.shape[0], args.edge_length,
             args.refinements, args.stop_energy)
    mesh = tetrahedralize_cage(cage, cage_faces, edge_length=args.edge_length,
                               refinements=args.refinements, stop_energy=args.stop_energy,
                               threads=args.threads)
    log.info("tet mesh: %d vertices, %d tets; boundary snapped by up to %.3g",
             mesh.vertices.shape[0], mesh.tets.shape[0], mesh.max_snap)
    write_tetmesh(args.out, mesh, {"edge_length": args.edge_length,
                                            "refinements": args.refinements,
                                            "stop_energy": args.stop_energy})


parser = argparse.ArgumentParser(prog="tetrahedralize", description=__doc__)
parser.add_argument("--cage", required=True, type=Path)
parser.add_argument("--edge-length", type=float, default=default("tet_edge_length"),
                    help="tet edge length, fraction of the cage's diagonal")
parser.add_argument("--refinements", type=int, default=default("tet_refinements"),
                    help="fTetWild meshes 2^refinements times coarser, then every tet is "
                         "split in eight that many times")
parser.add_argument("--stop-energy", type=float, default=default("tet_stop_energy"),
                    help="fTetWild's tet quality target (AMIPS energy; larger is faster, "
                         "with worse tets)")
parser.add_argument("--threads", type=int, default=1)
parser.add_argument("--out", required=True, type=Path)

if __name__ == "__main__":
    run(main, parser)
