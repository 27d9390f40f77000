"""Make the player's camera pictures (player_pictures.h5): every frame's image of every
camera read once and downscaled to the size the player page shows it. They depend on the
capture alone, so that this job runs beside the cage, the rig and the fit, and the
player, at the end of the workflow, only cuts and encodes their crops."""

import argparse
from pathlib import Path

import numpy as np

from cagetrack.capture import load_capture
from cagetrack.cli import log, run
from cagetrack.errors import InputError
from cagetrack.io import read_image, read_json
from cagetrack.report import IMAGE_WIDTH, write_pictures


def main(args):
    capture = load_capture(read_json(args.capture_json)["root"])
    if not capture.has("images"):
        raise InputError(capture.root / "capture.yaml", "has no images for the player's "
                                                        "pictures")
    cameras = capture.load_cameras()
    sizes = {c.name: (c.width, c.height) for c in cameras}

    def image(camera, frame):
        return read_image(capture.image_path("images", camera, frame),
                          expect_size=sizes[camera], dtype=np.uint8)

    stats = write_pictures(args.out, cameras, capture.frames, image,
                           image_width=args.image_width, threads=args.threads,
                           progress=log.info)
    log.info("player pictures %s: %d pictures, %d bytes of PNG", args.out,
             stats["pictures"], stats["bytes"])


parser = argparse.ArgumentParser(prog="player_pictures", description=__doc__)
parser.add_argument("--capture-json", required=True, type=Path)
parser.add_argument("--out", required=True, type=Path, help="player_pictures.h5 to write")
parser.add_argument("--image-width", type=int, default=IMAGE_WIDTH,
                    help="width the player shows the full pictures at, pixels")
parser.add_argument("--threads", type=int, default=1,
                    help="images read and downscaled at once")

if __name__ == "__main__":
    run(main, parser)
