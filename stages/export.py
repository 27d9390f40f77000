"""Export the cage animation (rig + per-frame cages) as one HDF5 file."""

import argparse
from pathlib import Path

import numpy as np

from cagetrack.cagestore import read_cages
from cagetrack.cli import log, read_json, run
from cagetrack.export import write_animation
from cagetrack.rig import read_rig


def main(args):
    info = read_json(args.capture_json)
    rig = read_rig(args.rig)
    chunks = [read_cages(p) for p in args.cages]
    frames = np.concatenate([f for f, _ in chunks])
    cages = np.concatenate([c for _, c in chunks])
    order = np.argsort(frames)
    write_animation(args.out, rig, frames[order], cages[order], fps=info["fps"],
                    name=info["name"])
    log.info("exported %d frames to %s (%d bytes)", frames.size, args.out,
             args.out.stat().st_size)


parser = argparse.ArgumentParser(prog="export", description=__doc__)
parser.add_argument("--capture-json", required=True, type=Path)
parser.add_argument("--rig", required=True, type=Path)
parser.add_argument("--cages", required=True, type=Path, nargs="+")
parser.add_argument("--out", required=True, type=Path)

if __name__ == "__main__":
    run(main, parser)
