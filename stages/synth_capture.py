r"""Write a synthetic capture folder.

Procedural (the tiny default capture):
    python stages/synth_capture.py --out DIR
From a mesh sequence on disk (mesh_NNNN.obj files), e.g. the MIT crane meshes:
    python stages/synth_capture.py --meshes ../shared/data/crane/meshes --out DIR \
        --cameras 8 --width 1600 --height 1200
A capture to track (no meshes in correspondence; they become its ground truth, and the
first frame its template), with silhouettes and a point cloud per frame of one kind:
    python stages/synth_capture.py --meshes DIR --out DIR --track-from KIND
  points       ideal: uniform on the true surface, with normals, 0.1 % noise, 1 % outliers
               spread in the bounding box;
  silhouettes  no point clouds: the silhouettes alone;
  visual-hull  on the surface of the hull carved from the silhouettes (--hull-voxels
               along the diagonal), no normals, no noise: it contains the body and bulges
               out between the legs, in concavities, where few cameras look;
  stereo       multi-view-stereo-like: the true surface only where two cameras see it
               (holes elsewhere), no normals, 0.15 % noise (3 mm on a 2 m diagonal), 1 %
               outliers in a few clusters floating off the surface.
Frame f's cloud depends only on (--seed, f). --ragged-silhouettes writes silhouettes as a
background subtraction cuts them (a visual hull is then carved from those).
"""

import argparse
import dataclasses
import re
from pathlib import Path

import numpy as np

from cagetrack.cli import log, run
from cagetrack.errors import InputError
from cagetrack import synth
from cagetrack.io import read_mesh


def main(args):
    given = {key: value for key, value in (("points", args.points_per_frame),
                                            ("noise", args.point_noise),
                                            ("outliers", args.outliers),
                                            ("voxels", args.hull_voxels)) if value is not None}
    try:
        points = dataclasses.replace(synth.DEFAULTS.get(args.track_from, synth.DEFAULTS["points"]),
                                     **given)
    except ValueError as exc:
        parser.error(str(exc))
    tracking = {"track_from": args.track_from, "points": points,
                "ragged": args.ragged_silhouettes, "seed": args.seed}
    if args.meshes is None:
        path = synth.default_capture(args.out, name=args.name or "synthetic",
                                     cameras=args.cameras or 4, width=args.width or 160,
                                     height=args.height or 120, frames=args.frames or 6,
                                     **tracking)
        log.info("wrote %s", path)
        return
    found = sorted((int(m.group(1)), p) for p in Path(args.meshes).iterdir()
                   if (m := re.fullmatch(r"mesh_(\d+)\.(?:obj|ply)", p.name)))
    if not found:
        raise InputError(args.meshes, "no mesh_NNNN.obj or mesh_NNNN.ply files")
    if args.frames:
        found = found[:args.frames]
    frames = [f for f, _ in found]
    if frames != list(range(frames[0], frames[0] + len(frames))):
        raise InputError(args.meshes, "frame numbers are not consecutive")
    _, faces = read_mesh(found[0][1])
    sequence = np.stack([read_mesh(p)[0] for _, p in found])
    cams = synth.ring_rig(sequence, cameras=args.cameras or 8, width=args.width or 1600,
                          height=args.height or 1200)
    path = synth.write_capture(args.out, name=args.name or Path(args.meshes).resolve().parent.name,
                               frames=frames, sequence=sequence, faces=faces, cameras=cams,
                               mesh_sources=[p for _, p in found], mit_layout=True,
                               images=not args.no_images, fps=args.fps,
                               progress=log.info, **tracking)
    log.info("wrote %s", path)


parser = argparse.ArgumentParser(prog="synth_capture", description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
parser.add_argument("--out", required=True, type=Path, help="capture folder to write")
parser.add_argument("--meshes", type=Path, help="folder of mesh_NNNN.obj files (else procedural)")
parser.add_argument("--name",
                    help="capture name (default: synthetic, or the meshes' parent folder)")
parser.add_argument("--cameras", type=int, help="number of cameras (4 procedural, 8 from meshes)")
parser.add_argument("--width", type=int, help="image width in pixels (160 / 1600)")
parser.add_argument("--height", type=int, help="image height in pixels (120 / 1200)")
parser.add_argument("--frames", type=int,
                    help="number of frames (procedural 6; from meshes: the first N)")
parser.add_argument("--fps", type=float, default=30.0, help="frame rate for a mesh sequence")
parser.add_argument("--no-images", action="store_true", help="write silhouettes only")
parser.add_argument("--track-from", choices=synth.TRACK_SOURCES,
                    help="write a capture to track from the silhouettes and point clouds of "
                         "this kind (see above); default: a fit capture with meshes")
parser.add_argument("--points-per-frame", type=int,
                    help=f"points per frame's cloud, outliers included (default "
                         f"{synth.DEFAULTS['points'].points})")
parser.add_argument("--point-noise", type=float,
                    help="Gaussian noise per coordinate, fraction of the frame's bounding-box "
                         "diagonal (default " + ", ".join(
                             f"{o.noise:g} for {k}" for k, o in synth.DEFAULTS.items()) + ")")
parser.add_argument("--outliers", type=float,
                    help="fraction of the points that are outliers: spread in the bounding "
                         "box for points, in clusters otherwise (default " + ", ".join(
                             f"{o.outliers:g} for {k}" for k, o in synth.DEFAULTS.items()) + ")")
parser.add_argument("--hull-voxels", type=int,
                    help=f"visual-hull grid cells along the frame's bounding-box diagonal "
                         f"(default {synth.DEFAULTS['visual-hull'].voxels})")
parser.add_argument("--ragged-silhouettes", action="store_true",
                    help="silhouettes as a background subtraction cuts them: ragged "
                         "outlines, blobs and bites (a few per cent of a silhouette wrong)")
parser.add_argument("--seed", type=int, default=0,
                    help="seed of the point clouds and the ragged silhouettes")

if __name__ == "__main__":
    run(main, parser)
