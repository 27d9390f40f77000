"""Validate a capture folder and write its summary (capture.json) for the workflow.

Everything cheap to check is checked here, before any expensive stage: the manifest
against its schema, that its paths stay inside the folder, that every promised file
exists, that every frame's mesh parses and matches the template (or every reconstruction
parses), that every image has its camera's size and is complete, and that the cameras
parse and see the template in front of them. A track capture's ground truth, which only
scores the track, is checked beside the tracking (check_truth).
"""

import argparse
import time
from pathlib import Path

from cagetrack.capture import (check_cameras_see, check_files_exist, check_frame_files,
                               check_paths, degenerate_edge_count, degenerate_edge_warning,
                               load_capture, load_checked_cameras)
from cagetrack.cli import log, run
from cagetrack.geom import bbox_diagonal
from cagetrack.io import read_mesh, write_json


def main(args):
    start = time.perf_counter()
    capture = load_capture(args.capture)
    check_paths(capture)
    cameras = load_checked_cameras(capture)
    names = [c.name for c in cameras]
    check_files_exist(capture, names)
    template, faces = read_mesh(capture.template_path)
    check_cameras_see(capture, cameras, template)
    frame_edges, images = check_frame_files(capture, cameras, template, faces,
                                            threads=args.threads, progress=log.info)
    warning = degenerate_edge_warning(degenerate_edge_count(template, faces), frame_edges,
                                      "meshes")
    if warning:
        log.warning("%s", warning)
    log.info("%d images checked", images)
    observed = ([capture.mesh_path(f) for f in capture.frames] if capture.mode == "fit"
                else [capture.reconstruction_path(f) for f in capture.frames]
                if capture.has("reconstructions") else [])
    summary = {
        "name": capture.name,
        "root": str(capture.root),
        "mode": capture.mode,
        "frames": capture.frames,
        "fps": capture.fps,
        "units": capture.manifest.get("units", "m"),
        "model_vertices": int(template.shape[0]),
        "model_faces": int(faces.shape[0]),
        "template_diagonal": bbox_diagonal(template),
        "cameras": names,
        "silhouettes": capture.has("silhouettes"),
        "images": capture.has("images"),
        "reconstructions": capture.has("reconstructions"),
        "ground_truth": capture.truth_key is not None,
        "bytes_mesh_sequence": sum(p.stat().st_size for p in observed),
    }
    write_json(args.out, summary)
    log.info("capture %s (%s mode): %d frames, %d vertices, %d cameras, checked in %.2f s",
             capture.name, capture.mode, len(capture.frames), template.shape[0], len(cameras),
             time.perf_counter() - start)


parser = argparse.ArgumentParser(prog="check_capture", description=__doc__)
parser.add_argument("--capture", required=True, type=Path, help="capture folder")
parser.add_argument("--threads", type=int, default=1, help="files checked in parallel")
parser.add_argument("--out", required=True, type=Path, help="capture.json to write")

if __name__ == "__main__":
    run(main, parser)
