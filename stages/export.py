"""Export the fit: the cage animation (rig + per-frame cages) as one HDF5 file, the
regenerated mesh and the cage as a time-sampled USD file, and a per-frame mesh sequence."""

import argparse
from pathlib import Path

import numpy as np

from cagetrack.cage import read_cages
from cagetrack.capture import load_capture
from cagetrack.cli import log, run
from cagetrack.coords import deform
from cagetrack.errors import InputError
from cagetrack.export import (SEQUENCE_FORMATS, meters_per_unit, write_animation, write_sequence,
                              write_usd)
from cagetrack.io import read_json
from cagetrack.rig import read_rig
from cagetrack.settings import default


def main(args):
    info = read_json(args.capture_json)
    manifest = load_capture(info["root"]).manifest
    units, up = manifest.get("units", "m"), manifest.get("up", "y")
    try:
        meters_per_unit(units)
    except ValueError as exc:
        raise InputError(Path(info["root"]) / "capture.yaml", f"units: {exc}") from None
    rig = read_rig(args.rig)
    chunks = [read_cages(p) for p in args.cages]
    frames = np.concatenate([f for f, _ in chunks])
    order = np.argsort(frames)
    frames, cages = frames[order], np.concatenate([c for _, c in chunks])[order]
    write_animation(args.out, rig, frames, cages, fps=info["fps"], name=info["name"],
                    units=units, up=up)
    meshes = deform(rig.weights, cages)
    write_usd(args.usd, name=info["name"], frames=frames, fps=info["fps"], mesh_points=meshes,
              mesh_faces=rig.template_faces, cage_points=cages, cage_faces=rig.cage_faces,
              up=up, units=units)
    args.sequence.mkdir(parents=True, exist_ok=True)
    write_sequence(args.sequence, frames, meshes, rig.template_faces, stem="mesh",
                   fmt=args.sequence_format)
    write_sequence(args.sequence, frames, cages, rig.cage_faces, stem="cage",
                   fmt=args.sequence_format)
    log.info("exported %d frames: %s (%d bytes), %s (%d bytes), %s/", frames.size, args.out,
             args.out.stat().st_size, args.usd, args.usd.stat().st_size, args.sequence)


parser = argparse.ArgumentParser(prog="export", description=__doc__)
parser.add_argument("--capture-json", required=True, type=Path)
parser.add_argument("--rig", required=True, type=Path)
parser.add_argument("--cages", required=True, type=Path, nargs="+")
parser.add_argument("--out", required=True, type=Path, help="cage animation .h5 to write")
parser.add_argument("--usd", required=True, type=Path,
                    help="USD file to write (.usd, .usdc, .usda)")
parser.add_argument("--sequence", required=True, type=Path,
                    help="folder for mesh_NNNN and cage_NNNN files")
parser.add_argument("--sequence-format", choices=SEQUENCE_FORMATS,
                    default=default("sequence_format"))

if __name__ == "__main__":
    run(main, parser)
