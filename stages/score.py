"""Score a chunk of regenerated frames: 3-D errors, silhouette overlap in every camera and
the overlays of chosen views."""

import argparse
from pathlib import Path

import numpy as np

from cagetrack import settings
from cagetrack.capture import load_capture, parse_frames, read_truth
from cagetrack.cli import log, run
from cagetrack.errors import InputError
from cagetrack.io import read_json, read_mesh, write_image, write_table
from cagetrack.score import overlay_name, score_frames


def main(args):
    info = read_json(args.capture_json)
    capture = load_capture(info["root"])
    cameras = capture.load_cameras()
    frames = parse_frames(args.frames)
    names = [c.name for c in cameras]
    chosen = settings.block("score", args.settings)["overlay_cameras"]
    chosen = names if chosen == "all" else [str(n) for n in chosen]
    unknown = sorted(set(chosen) - set(names))
    if unknown:
        raise InputError(None, f"overlay cameras {', '.join(unknown)} are not cameras of "
                               f"capture {capture.name} ({', '.join(names)})")
    overlay_frames = parse_frames(args.overlay_frames) if args.overlay_frames else []
    regenerated, faces = zip(*(read_mesh(args.regenerated / f"mesh_{f:04d}.ply") for f in frames))
    # Vertex errors against meshes in correspondence: the frames (fit mode), the ground
    # truth (track mode, used for nothing else; from check_truth's file when given: one
    # read instead of parsing every mesh), or none.
    truth = (read_truth(args.truth, frames) if args.truth is not None else
             capture.read_truths(frames, expect_vertices=info["model_vertices"])
             if capture.truth_key else None)
    template = None if truth is not None else read_mesh(capture.template_path)[0]

    def write_overlays(frame, camera, pictures):
        for kind, picture in pictures.items():
            write_image(args.out / "overlays" / overlay_name(frame, camera, kind), picture)

    frame_rows, camera_rows = score_frames(
        capture, cameras, frames, np.stack(regenerated), truth, faces[0], template=template,
        overlay_views={(f, c) for f in overlay_frames for c in chosen},
        on_overlays=write_overlays)
    for row in frame_rows:
        log.info("frame %d: rms %s, silhouette overlap error %.4f (worst camera %.4f)",
                 row["frame"], "-" if row["rms_error"] is None else f"{row['rms_error']:.4g}",
                 row["silhouette_overlap_error"], row["silhouette_overlap_error_max"])
    write_table(args.out / "cameras.csv", "camera_metrics", camera_rows)
    write_table(args.out / "frames.csv", "frame_metrics", frame_rows)


parser = argparse.ArgumentParser(prog="score", description=__doc__)
parser.add_argument("--capture-json", required=True, type=Path)
parser.add_argument("--regenerated", required=True, type=Path, help="folder of mesh_NNNN.ply")
parser.add_argument("--truth", type=Path, nargs="?",
                    help="ground_truth.h5 of check_truth (none: the capture's meshes)")
parser.add_argument("--frames", required=True, help="frames of this chunk, e.g. 0-24")
parser.add_argument("--overlay-frames", default="",
                    help="frames of this chunk to draw overlays for, e.g. 0,12 (default none)")
settings.add_option(parser, "score")
parser.add_argument("--out", required=True, type=Path, help="folder for CSVs and overlays")

if __name__ == "__main__":
    run(main, parser)
