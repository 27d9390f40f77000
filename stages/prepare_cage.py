"""Prepare the cage: take the capture's or build one, validate it, tetrahedralize it."""

import argparse
from pathlib import Path

from cagetrack import tetstore
from cagetrack.cage_build import build_cage
from cagetrack.cage_check import check_cage
from cagetrack.capture import load_capture
from cagetrack.cli import log, read_json, run, write_json
from cagetrack.geometry import bbox_diagonal
from cagetrack.meshio import read_mesh, write_mesh
from cagetrack.tetmesh import tetrahedralize_cage


def main(args):
    info = read_json(args.capture_json)
    capture = load_capture(info["root"])
    template, template_faces = read_mesh(capture.template_path)
    clearance = args.clearance * bbox_diagonal(template)
    if capture.cage_path is not None:
        cage, cage_faces = read_mesh(capture.cage_path)
        source = str(capture.cage_path)
        log.info("using the capture's cage %s", source)
    else:
        log.info("building a cage of about %d vertices around %d template vertices",
                 args.cage_vertices, template.shape[0])
        cage, cage_faces = build_cage(template, template_faces,
                                      target_vertices=args.cage_vertices,
                                      clearance=clearance)
        source = "generated"
    report = check_cage(cage, cage_faces, model_vertices=template,
                        path=capture.cage_path or args.out_cage)
    log.info("cage: %d vertices; tetrahedralizing (edge length %.3g of the diagonal)",
             cage.shape[0], args.tet_edge_length)
    mesh = tetrahedralize_cage(cage, cage_faces, edge_length=args.tet_edge_length,
                               threads=args.threads)
    log.info("tet mesh: %d vertices, %d tets", mesh.vertices.shape[0], mesh.tets.shape[0])
    write_mesh(args.out_cage, cage, cage_faces)
    tetstore.write_tetmesh(args.out_tets, mesh, {"edge_length": args.tet_edge_length})
    write_json(args.out_report, {"source": source, **report,
                                 "tet_vertices": int(mesh.vertices.shape[0]),
                                 "tets": int(mesh.tets.shape[0]),
                                 "max_boundary_snap": mesh.max_snap})


parser = argparse.ArgumentParser(prog="prepare_cage", description=__doc__)
parser.add_argument("--capture-json", required=True, type=Path)
parser.add_argument("--cage-vertices", type=int, default=141)
parser.add_argument("--clearance", type=float, default=0.01,
                    help="least distance between template and cage, fraction of the diagonal")
parser.add_argument("--tet-edge-length", type=float, default=0.02,
                    help="tet edge length, fraction of the cage's diagonal")
parser.add_argument("--threads", type=int, default=1)
parser.add_argument("--out-cage", required=True, type=Path)
parser.add_argument("--out-tets", required=True, type=Path)
parser.add_argument("--out-report", required=True, type=Path)

if __name__ == "__main__":
    run(main, parser)
