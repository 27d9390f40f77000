"""Rig the template to its cage: harmonic coordinates H, cage Laplacian, checks."""

import argparse
from pathlib import Path

from cagetrack import settings
from cagetrack.capture import load_capture
from cagetrack.cli import log, run
from cagetrack.coords import read_tetmesh
from cagetrack.io import read_json, read_mesh
from cagetrack.rig import build_harmonic_rig, build_mean_value_rig, write_rig


def main(args):
    rig_settings = settings.block("rig", args.settings)
    harmonic = rig_settings["coordinates"] == "harmonic"
    capture = load_capture(read_json(args.capture_json)["root"])
    template, template_faces = read_mesh(capture.template_path)
    reference = read_json(args.cage_report).get("reference_frame")
    if reference is not None:
        # The cage was built around this frame: it is the pose the coordinates live in.
        template = capture.read_frame(reference, expect_vertices=template.shape[0])
        log.info("rigging in the pose of frame %d (prepare_cage's reference)", reference)
    cage, cage_faces = read_mesh(args.cage)
    params = {"cage": str(args.cage), "reference_frame": reference}
    if harmonic:
        if args.tets is None:
            parser.error("harmonic coordinates need --tets")
        mesh = read_tetmesh(args.tets)
        log.info("solving %d harmonic functions on %d tet vertices", cage.shape[0],
                 mesh.vertices.shape[0])
        rig = build_harmonic_rig(mesh, cage, cage_faces, template, template_faces,
                                 solver=rig_settings["solver"], parameters=params)
    else:
        log.info("mean value coordinates of %d vertices in %d cage vertices",
                 template.shape[0], cage.shape[0])
        rig = build_mean_value_rig(cage, cage_faces, template, template_faces,
                                   parameters=params)
    for key, value in rig.checks.items():
        log.info("check %s = %s", key, value)
    if harmonic and rig.checks["min_weight"] < -1e-3:
        # Exact harmonic coordinates are non-negative: this is discretization error.
        log.warning("harmonic weights go down to %.3g: the tets are poor; lower "
                    "tets.stop_energy or tets.edge_length", rig.checks["min_weight"])
    write_rig(args.out, rig)


parser = argparse.ArgumentParser(prog="rig", description=__doc__)
parser.add_argument("--capture-json", required=True, type=Path)
parser.add_argument("--cage", required=True, type=Path)
parser.add_argument("--tets", type=Path, help="tet mesh of the cage (harmonic coordinates)")
parser.add_argument("--cage-report", required=True, type=Path,
                    help="cage.json of prepare_cage (names the reference frame)")
settings.add_option(parser, "rig")
parser.add_argument("--out", required=True, type=Path)

if __name__ == "__main__":
    run(main, parser)
