"""Score a chunk of regenerated frames: 3-D errors and silhouette overlap per camera."""

import argparse
import csv
import io
from pathlib import Path

import numpy as np

from cagetrack.atomic import write_text
from cagetrack.capture import load_capture
from cagetrack.cli import log, parse_frames, read_json, run
from cagetrack.images import read_image, write_image
from cagetrack.meshio import read_mesh
from cagetrack.metrics import shape_errors
from cagetrack.overlap import overlap_overlay, wireframe_overlay
from cagetrack.scoring import observed_silhouette, silhouette_scores

FRAME_COLUMNS = ["frame", "rms_error", "max_error", "edge_length_variation",
                 "volume_variation", "silhouette_overlap_error"]
CAMERA_COLUMNS = ["frame", "camera", "silhouette_overlap_error", "observed_pixels",
                  "rendered_pixels"]


def csv_text(columns, rows) -> str:
    buf = io.StringIO()
    writer = csv.DictWriter(buf, fieldnames=columns, lineterminator="\n")
    writer.writeheader()
    writer.writerows(rows)
    return buf.getvalue()


def main(args):
    info = read_json(args.capture_json)
    capture = load_capture(info["root"])
    cameras = capture.load_cameras()
    frames = parse_frames(args.frames)
    overlay_frames = set(parse_frames(args.overlay_frames)) if args.overlay_frames else set()
    regenerated, faces = zip(*(read_mesh(args.regenerated / f"mesh_{f:04d}.ply") for f in frames))
    faces = faces[0]
    truth = np.stack([capture.read_frame(f, expect_vertices=info["model_vertices"])
                      for f in frames])
    errors = shape_errors(np.stack(regenerated), truth, faces)
    frame_rows, camera_rows = [], []
    for k, frame in enumerate(frames):
        overlaps = []
        for cam in cameras:
            observed = observed_silhouette(capture, cam, frame)
            scores, rendered = silhouette_scores(regenerated[k], faces, cam, observed)
            overlaps.append(scores["silhouette_overlap_error"])
            camera_rows.append({"frame": frame, "camera": cam.name, **scores})
            if frame in overlay_frames:
                image = (read_image(capture.image_path("images", cam.name, frame))
                         if capture.has("images") else None)
                stem = args.out / "overlays" / f"cam{cam.name}_frame{frame:04d}"
                write_image(f"{stem}_overlap.png", overlap_overlay(observed, rendered, image=image))
                if image is not None:
                    write_image(f"{stem}_wireframe.png",
                                wireframe_overlay(image, cam.project(regenerated[k]), faces))
        frame_rows.append({"frame": frame, **{key: float(v[k]) for key, v in errors.items()},
                           "silhouette_overlap_error": float(np.mean(overlaps))})
        log.info("frame %d: rms %.4g, silhouette overlap error %.4f", frame,
                 errors["rms_error"][k], np.mean(overlaps))
    write_text(args.out / "cameras.csv", csv_text(CAMERA_COLUMNS, camera_rows))
    write_text(args.out / "frames.csv", csv_text(FRAME_COLUMNS, frame_rows))


parser = argparse.ArgumentParser(prog="score", description=__doc__)
parser.add_argument("--capture-json", required=True, type=Path)
parser.add_argument("--regenerated", required=True, type=Path, help="folder of mesh_NNNN.ply")
parser.add_argument("--frames", required=True)
parser.add_argument("--overlay-frames", default="", help="frames of this chunk to draw overlays for")
parser.add_argument("--out", required=True, type=Path, help="folder for CSVs and overlays")

if __name__ == "__main__":
    run(main, parser)
