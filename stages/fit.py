"""Fit the cage to a chunk of frames (eq. 3 with the precomputed solver)."""

import argparse
from pathlib import Path

from cagetrack.cage import write_cages
from cagetrack.capture import load_capture, parse_frames
from cagetrack.cli import log, run
from cagetrack.errors import InputError
from cagetrack.fit import fit_frames, read_solver
from cagetrack.io import read_json


def main(args):
    info = read_json(args.capture_json)
    capture = load_capture(info["root"])
    fitter, constraints, params = read_solver(args.solver)
    frames = parse_frames(args.frames)
    outside = sorted(set(frames) - set(capture.frames))
    if outside:
        raise InputError(capture.root / "capture.yaml", f"has no frame {outside[0]} (--frames)")
    cages = fit_frames(fitter, lambda f: capture.read_frame(
        f, expect_vertices=info["model_vertices"])[constraints], capture.frames, frames)
    write_cages(args.out, frames, cages, params)
    log.info("fitted %d frames (%d..%d)", len(frames), frames[0], frames[-1])


parser = argparse.ArgumentParser(prog="fit", description=__doc__)
parser.add_argument("--capture-json", required=True, type=Path)
parser.add_argument("--solver", required=True, type=Path)
parser.add_argument("--frames", required=True, help="e.g. 0-24, or 7, or 1,4,7")
parser.add_argument("--out", required=True, type=Path)

if __name__ == "__main__":
    run(main, parser)
