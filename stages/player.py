"""Write the animation player: one self-contained HTML page that regenerates every frame
of the cage animation in the browser and plays it, with a view through each capture
camera over its images (from player_pictures' downscaled pictures) and the mesh coloured
by its error against the input frames."""

import argparse
from pathlib import Path

import numpy as np

from cagetrack import settings
from cagetrack.capture import load_capture, read_truth
from cagetrack.cli import log, run
from cagetrack.errors import InputError
from cagetrack.export import read_animation
from cagetrack.io import read_json, write_json
from cagetrack.report import IMAGE_WIDTH, PictureFile, write_player


def main(args):
    player = settings.block("player", args.settings)
    info = read_json(args.capture_json)
    capture = load_capture(info["root"])
    animation = read_animation(args.animation)
    cameras = capture.load_cameras()
    pictures = None
    if args.pictures is not None and player["images"]:
        pictures = PictureFile(args.pictures)
        if pictures.image_width != args.image_width:
            raise InputError(args.pictures, f"has pictures for a width of "
                                            f"{pictures.image_width} pixels, not "
                                            f"{args.image_width} (--image-width)")
    m = animation["H"].shape[0]
    # The error colours need meshes in correspondence: the frames, or the ground truth
    # (from check_truth's file when given: one read instead of parsing every mesh).
    truth = None
    if args.truth is not None:
        def truth(frames):
            return read_truth(args.truth, frames)
    elif capture.truth_key:
        def truth(frames):
            out = np.empty((len(frames), m, 3))
            for i, f in enumerate(frames):
                out[i] = capture.read_truth(int(f), expect_vertices=m)
            return out
    try:
        stats = write_player(args.out, animation, k=player["weights"], cameras=cameras,
                             image=None if pictures is None else pictures.image,
                             truth=truth, image_width=args.image_width,
                             quality=args.jpeg_quality, threads=args.threads,
                             progress=log.info)
    finally:
        if pictures is not None:
            pictures.close()
    write_json(args.stats, {key: stats[key] for key in ("bytes", "image_bytes", "k", "rms",
                                                        "max", "diagonal")})
    log.info("player %s: %d bytes (%d of pictures), %d weights per vertex, regeneration "
             "error %.3g%% RMS, %.3g%% max of the diagonal", args.out, stats["bytes"],
             stats["image_bytes"], stats["k"], 100 * stats["rms"] / stats["diagonal"],
             100 * stats["max"] / stats["diagonal"])


parser = argparse.ArgumentParser(prog="player", description=__doc__)
parser.add_argument("--animation", required=True, type=Path, help="cage_animation.h5")
parser.add_argument("--capture-json", required=True, type=Path)
parser.add_argument("--truth", type=Path,
                    help="ground_truth.h5 of check_truth (default: the capture's meshes)")
parser.add_argument("--out", required=True, type=Path, help="player.html to write")
parser.add_argument("--stats", required=True, type=Path,
                    help="JSON to write: the page's size and compression error")
settings.add_option(parser, "player")
parser.add_argument("--pictures", type=Path,
                    help="player_pictures.h5 of player_pictures (default: no pictures)")
parser.add_argument("--image-width", type=int, default=IMAGE_WIDTH,
                    help="width of the embedded full pictures, pixels (the pictures' own)")
parser.add_argument("--jpeg-quality", type=int, default=60)
parser.add_argument("--threads", type=int, default=1,
                    help="camera pictures decoded and encoded at once")

if __name__ == "__main__":
    run(main, parser)
