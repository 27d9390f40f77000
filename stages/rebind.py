"""Drive another mesh with the fitted cage: its coordinates in the rig (harmonic:
interpolated in the rig's tets, no new solve; mean value: in closed form) and its
animation in the export's forms: cage_animation.h5, the USD point cache, and the USD and
glTF rigs (the export block's settings)."""

import argparse
from pathlib import Path

from cagetrack import settings
from cagetrack.cli import log, run
from cagetrack.coords import read_tetmesh
from cagetrack.errors import InputError
from cagetrack.export import capture_scene, read_animation, write_bundle
from cagetrack.io import read_json, read_mesh
from cagetrack.rig import OutsideCage, read_rig, rebound_rig


def main(args):
    export = settings.block("export", args.settings)
    info = read_json(args.capture_json)
    units, up = capture_scene(info["root"])
    rig = read_rig(args.rig, tet_weights=True)
    tets = read_tetmesh(args.tets) if args.tets is not None else None
    vertices, faces = read_mesh(args.mesh)
    try:
        rebound = rebound_rig(rig, vertices, faces, tets)
    except OutsideCage as exc:
        raise InputError(args.mesh, str(exc)) from None
    except ValueError as exc:
        raise InputError(args.rig, str(exc)) from None
    for key, value in rebound.checks.items():
        log.info("check %s = %s", key, value)
    animation = read_animation(args.animation)
    made = write_bundle(rebound, animation["frames"], animation["cages"],
                        animation=args.out, usd=args.usd, usd_rig=args.usd_rig, glb=args.glb,
                        weights=export["rig_weights"], fps=animation["fps"],
                        name=f"{info['name']}_{args.mesh.stem}", units=units, up=up)
    diagonal = info["template_diagonal"]
    log.info("%s: %d vertices rebound, %d frames exported to %s; its rig with %d weights "
             "per vertex, %.3g%% RMS and %.3g%% max of the diagonal from its H",
             args.mesh, vertices.shape[0], animation["frames"].size, args.out.parent,
             made["weights"], 100 * made["rms"] / diagonal, 100 * made["max"] / diagonal)


parser = argparse.ArgumentParser(prog="rebind", description=__doc__)
parser.add_argument("--capture-json", required=True, type=Path)
parser.add_argument("--rig", required=True, type=Path, help="rig/rig.h5")
parser.add_argument("--tets", type=Path,
                    help="cage/tetmesh.h5 the rig was computed on (harmonic coordinates)")
parser.add_argument("--animation", required=True, type=Path,
                    help="export/cage_animation.h5: the cages that drive the mesh")
parser.add_argument("--mesh", required=True, type=Path,
                    help="the mesh to drive (OBJ or PLY), in the rig's rest pose")
parser.add_argument("--out", required=True, type=Path, help="its cage_animation.h5")
parser.add_argument("--usd", required=True, type=Path, help="its USD point cache")
parser.add_argument("--usd-rig", required=True, type=Path, help="its USD rig")
parser.add_argument("--glb", required=True, type=Path, help="its glTF rig")
settings.add_option(parser, "export")

if __name__ == "__main__":
    run(main, parser)
