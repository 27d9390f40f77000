"""Export the fit: the cage animation (rig + per-frame cages) as one HDF5 file, the
regenerated mesh and the cage as a time-sampled USD file, the cage as a rig (one joint
per cage vertex) in USD and glTF, and a per-frame mesh sequence."""

import argparse
from pathlib import Path

from cagetrack import settings
from cagetrack.cli import log, run
from cagetrack.export import capture_scene, read_cage_chunks, write_bundle, write_sequence
from cagetrack.io import read_json
from cagetrack.rig import read_rig


def main(args):
    export = settings.block("export", args.settings)
    info = read_json(args.capture_json)
    units, up = capture_scene(info["root"])
    rig = read_rig(args.rig)
    frames, cages = read_cage_chunks(args.cages)
    args.sequence.mkdir(parents=True, exist_ok=True)

    def write_meshes(block_frames, meshes):
        write_sequence(args.sequence, block_frames, meshes, rig.template_faces, stem="mesh",
                       fmt=export["sequence_format"])

    made = write_bundle(rig, frames, cages, animation=args.out, usd=args.usd,
                        usd_rig=args.usd_rig, glb=args.glb, weights=export["rig_weights"],
                        fps=info["fps"], name=info["name"], units=units, up=up,
                        on_meshes=write_meshes)
    write_sequence(args.sequence, frames, cages, rig.cage_faces, stem="cage",
                   fmt=export["sequence_format"])
    diagonal = info["template_diagonal"]
    log.info("exported %d frames: %s (%d bytes), %s (%d bytes), %s/", frames.size, args.out,
             args.out.stat().st_size, args.usd, args.usd.stat().st_size, args.sequence)
    log.info("rig with %d weights per vertex, %.3g%% RMS and %.3g%% max of the diagonal "
             "from H: %s (%d bytes), %s (%d bytes)", made["weights"],
             100 * made["rms"] / diagonal, 100 * made["max"] / diagonal, args.usd_rig,
             args.usd_rig.stat().st_size, args.glb, args.glb.stat().st_size)


parser = argparse.ArgumentParser(prog="export", description=__doc__)
parser.add_argument("--capture-json", required=True, type=Path)
parser.add_argument("--rig", required=True, type=Path)
parser.add_argument("--cages", required=True, type=Path, nargs="+")
parser.add_argument("--out", required=True, type=Path, help="cage animation .h5 to write")
parser.add_argument("--usd", required=True, type=Path,
                    help="USD point cache to write (.usd, .usdc, .usda)")
parser.add_argument("--usd-rig", required=True, type=Path,
                    help="USD rig (UsdSkel) to write (.usda, .usd, .usdc)")
parser.add_argument("--glb", required=True, type=Path, help="glTF rig (.glb) to write")
parser.add_argument("--sequence", required=True, type=Path,
                    help="folder for mesh_NNNN and cage_NNNN files")
settings.add_option(parser, "export")

if __name__ == "__main__":
    run(main, parser)
