"""Check a tracked capture's ground truth and write it as one file (ground_truth.h5):
every frame's registered mesh has the template's vertex count and triangles, and finite
positions.

The ground truth only scores the track (the tracker never reads it), so it is checked
beside the tracking instead of before it, by check_capture: a bad file still stops the
run with one line before any chunk is scored, and the track does not wait for the check.
"""

import argparse
from pathlib import Path

from cagetrack.capture import (corresponding_meshes, degenerate_edge_count,
                               degenerate_edge_warning, load_capture, write_truth)
from cagetrack.cli import log, run
from cagetrack.errors import InputError
from cagetrack.io import read_json, read_mesh


def main(args):
    capture = load_capture(read_json(args.capture_json)["root"])
    if capture.mode != "track" or capture.truth_key is None:
        raise InputError(capture.root / "capture.yaml", "has no ground truth to check "
                                                        "(only a track capture has one)")
    template, faces = read_mesh(capture.template_path)
    m = template.shape[0]
    edges = []

    def counted(meshes):
        for mesh in meshes:
            edges.append(degenerate_edge_count(mesh, faces))
            yield mesh

    write_truth(args.out, capture.frames, counted(corresponding_meshes(
        [capture.truth_path(f) for f in capture.frames], m, faces, progress=log.info,
        what="ground truth")), m)
    # The template's own were reported by check_capture.
    warning = degenerate_edge_warning(0, edges, "ground-truth meshes")
    if warning:
        log.warning("%s", warning)


parser = argparse.ArgumentParser(prog="check_truth", description=__doc__)
parser.add_argument("--capture-json", required=True, type=Path)
parser.add_argument("--out", required=True, type=Path, help="ground_truth.h5 to write")

if __name__ == "__main__":
    run(main, parser)
