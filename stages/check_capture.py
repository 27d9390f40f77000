"""Validate a capture folder and write its summary (capture.json) for the workflow.

Checks the manifest against its schema, that every promised file exists, that the
template is a readable mesh, that the cameras parse and see the template in front of
them, and that the first silhouette of each camera has the camera's image size.
"""

import argparse
from pathlib import Path

from cagetrack.capture.cameras import check_in_front
from cagetrack.capture.folder import load_capture, missing_files
from cagetrack.cli import log, run
from cagetrack.errors import InputError
from cagetrack.geom.mesh import bbox_diagonal
from cagetrack.io.images import read_mask
from cagetrack.io.jsonio import write_json
from cagetrack.io.meshio import read_mesh


def main(args):
    capture = load_capture(args.capture)
    cameras = capture.load_cameras()
    names = [c.name for c in cameras]
    missing = missing_files(capture, names)
    if missing:
        shown = ", ".join(str(p.relative_to(capture.root)) for p in missing[:3])
        more = f" and {len(missing) - 3} more" if len(missing) > 3 else ""
        raise InputError(capture.root, f"{len(missing)} files are missing: {shown}{more}")
    template, faces = read_mesh(capture.template_path)
    for cam in cameras:
        check_in_front(cam, template, path=capture.root / "capture.yaml")
        if capture.has("silhouettes"):
            read_mask(capture.image_path("silhouettes", cam.name, capture.frames[0]),
                      expect_size=(cam.width, cam.height))
    meshes = [capture.mesh_path(f) for f in capture.frames]
    summary = {
        "name": capture.name,
        "root": str(capture.root),
        "frames": capture.frames,
        "fps": capture.fps,
        "units": capture.manifest.get("units", "m"),
        "model_vertices": int(template.shape[0]),
        "model_faces": int(faces.shape[0]),
        "template_diagonal": bbox_diagonal(template),
        "cameras": names,
        "silhouettes": capture.has("silhouettes"),
        "images": capture.has("images"),
        "bytes_mesh_sequence": sum(p.stat().st_size for p in meshes),
    }
    write_json(args.out, summary)
    log.info("capture %s: %d frames, %d vertices, %d cameras", capture.name,
             len(capture.frames), template.shape[0], len(cameras))


parser = argparse.ArgumentParser(prog="check_capture", description=__doc__)
parser.add_argument("--capture", required=True, type=Path, help="capture folder")
parser.add_argument("--out", required=True, type=Path, help="capture.json to write")

if __name__ == "__main__":
    run(main, parser)
