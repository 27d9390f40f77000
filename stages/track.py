"""Track the cage through a chunk of frames from the capture's observations alone.

Each frame is tracked from its reconstruction (a point cloud or a mesh), if the capture
has them, and from its silhouettes in every camera (or the images cut against the
backgrounds), unless --silhouette-weight is 0. The first chunk starts from the rig's rest
cage (the template in the first frame's pose); a later chunk from the last two cages of
the chunk before (--previous), so the velocity carries over. Ground truth, if the capture
has any, is never read.
"""

import argparse
from pathlib import Path

import numpy as np

from cagetrack.cage.store import read_cage_parameters, read_cages, write_cages
from cagetrack.capture.folder import load_capture
from cagetrack.capture.frames import parse_frames
from cagetrack.capture.masks import read_observed
from cagetrack.capture.observations import read_observation
from cagetrack.cli import log, number_or_auto, run
from cagetrack.errors import InputError
from cagetrack.io.ahead import read_ahead
from cagetrack.io.jsonio import read_json
from cagetrack.rig.store import read_rig
from cagetrack.track import Tracker, TrackOptions, auto_temporal_shape, contour_views


def main(args):
    capture = load_capture(read_json(args.capture_json)["root"])
    manifest = capture.root / "capture.yaml"
    silhouettes = args.silhouette_weight > 0 and (
        capture.has("silhouettes") or capture.has("images") and capture.has("backgrounds"))
    if not capture.has("reconstructions") and not silhouettes:
        raise InputError(manifest, "has no reconstructions to track from, and silhouettes "
                                   "are off (track_silhouette_weight 0) or missing")
    frames = parse_frames(args.frames)
    outside = sorted(set(frames) - set(capture.frames))
    if outside:
        raise InputError(manifest, f"has no frame {outside[0]} (--frames)")
    shape = args.temporal_shape
    if shape == "auto":
        shape = auto_temporal_shape(clouds=capture.has("reconstructions"))
    try:
        options = TrackOptions(samples=args.samples, data_samples=args.data_samples,
                               temporal_shape=shape,
                               loss_factor=args.loss_factor, velocity=args.velocity,
                               silhouette_weight=args.silhouette_weight,
                               edge_prior=args.edge_prior, motion_gate=args.motion_gate)
    except ValueError as exc:
        parser.error(str(exc))
    rig = read_rig(args.rig)
    tracker = Tracker(rig, options)
    if args.previous is None:
        if frames[0] != capture.frames[0]:
            raise InputError(manifest, f"frame {frames[0]} is not the first frame: "
                                       "--previous must give the cages before it")
        tracker.start([])
    else:
        before, cages = read_cages(args.previous)
        if before.size == 0 or capture.frames.index(frames[0]) == 0 or \
                before[-1] != capture.frames[capture.frames.index(frames[0]) - 1]:
            raise InputError(args.previous, f"does not end just before frame {frames[0]}")
        # Its reliable frames, as one run over both chunks would have kept them (none
        # reliable: its last two cages all the same, closer than the rest cage).
        done = read_cage_parameters(args.previous)
        kept = np.flatnonzero(done["reliable"])
        tracker.start(list(cages[kept] if kept.size else cages[-2:]),
                      residuals=np.take(done["residual"], kept),
                      misses=[m for m in done.get("miss", []) if m is not None])
    tracked, residuals, lost, reliable, misses = [], [], [], [], []
    cameras = capture.load_cameras() if silhouettes else []

    def observe(frame):
        cloud = None
        if capture.has("reconstructions"):
            cloud = tracker.cloud(*read_observation(capture.reconstruction_path(frame)))
        contours = contour_views([read_observed(capture, c, frame) for c in cameras],
                                 cameras, reference=rig.template_vertices,
                                 sample_spacing=tracker.spacing)
        if cloud is None and contours is None:
            raise InputError(manifest, f"frame {frame}: no silhouette has a contour inside "
                                       "its image, and there is no reconstruction")
        return cloud, contours

    for frame, (cloud, contours) in zip(frames, read_ahead(observe, frames)):
        result = tracker.track(cloud, contours)
        tracked.append(result.cage)
        residuals.append(result.residual)
        lost.append(result.lost)
        reliable.append(result.reliable)
        misses.append(result.miss)
        log.info("frame %d: residual %.3g (%.3f%% of the diagonal)%s", frame, result.residual,
                 100 * result.residual / tracker.diagonal,
                 "" if not result.retried else ", tracked again from the last cage"
                 if not result.lost else ", lost and tracked again" if result.reliable
                 else ", lost (not used for the next frames)")
    params = {"source": "track", "options": tracker.options.as_dict(),
              "residual": residuals, "lost": lost, "reliable": reliable, "miss": misses}
    write_cages(args.out, frames, np.stack(tracked), params)
    log.info("tracked %d frames (%d..%d), %d lost, %d of them recovered", len(frames),
             frames[0], frames[-1], sum(lost), sum(a and b for a, b in zip(lost, reliable)))


parser = argparse.ArgumentParser(prog="track", description=__doc__)
parser.add_argument("--capture-json", required=True, type=Path)
parser.add_argument("--rig", required=True, type=Path)
parser.add_argument("--frames", required=True, help="consecutive frames, e.g. 0-24")
parser.add_argument("--previous", type=Path,
                    help="cages file of the chunk just before (absent for the first chunk)")
parser.add_argument("--out", required=True, type=Path)
_defaults = TrackOptions()
parser.add_argument("--samples", type=int, default=_defaults.samples,
                    help="template vertices tracked (default %(default)s)")
parser.add_argument("--data-samples", type=int, default=_defaults.data_samples,
                    help="data points matched to the surface per iteration (default "
                         "%(default)s)")
parser.add_argument("--temporal-shape", type=number_or_auto(0.0, 1.0), default="auto",
                    help="share of the previous frame's shape in the Laplacian prior, 0-1, "
                         "or auto: by what the capture is tracked from (default "
                         "%(default)s)")
parser.add_argument("--loss-factor", type=float, default=_defaults.loss_factor,
                    help="a frame whose residual passes this multiple of the recent median "
                         "is lost and tracked again (default %(default)s)")
parser.add_argument("--silhouette-weight", type=float, default=_defaults.silhouette_weight,
                    help="weight of the silhouette terms against the reconstruction's, 0: "
                         "reconstructions only (default %(default)s)")
parser.add_argument("--edge-prior", type=float, default=_defaults.edge_prior,
                    help="in frames without a reconstruction, share of the prior's weight on "
                         "the cage's edges rather than its Laplacian, 0-1 (default "
                         "%(default)s)")
parser.add_argument("--motion-gate", type=float, default=_defaults.motion_gate,
                    help="coarser levels first until the first gate is this many times the "
                         "recent frames' largest prediction miss, 0: the fixed levels "
                         "(default %(default)s)")
parser.add_argument("--velocity", action=argparse.BooleanOptionalAction,
                    default=_defaults.velocity,
                    help="start each frame from a constant-velocity prediction")

if __name__ == "__main__":
    run(main, parser)
