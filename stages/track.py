"""Track the cage through a chunk of frames from the capture's observations alone.

Each frame is tracked from its reconstruction (a point cloud or a mesh), if the capture
has them, and from its silhouettes in every camera (or the images cut against the
backgrounds), unless the setting silhouette_weight is 0; the silhouettes also drop the
points of the reconstruction outside them and measure how well every frame fits. The
first chunk starts from the rig's rest cage (the template in the first frame's pose) and
decides what the reconstructions are (reconstruction: auto); a later chunk goes on from
the chunk before (--previous). Ground truth, if the capture has any, is never read.
"""

import argparse
from pathlib import Path

import numpy as np

from cagetrack import settings
from cagetrack.cage import read_cage_parameters, read_cages, write_cages
from cagetrack.capture import load_capture, parse_frames, read_observation, read_observed
from cagetrack.cli import log, run
from cagetrack.errors import InputError
from cagetrack.geom import bbox_diagonal
from cagetrack.io import read_ahead, read_json
from cagetrack.rig import read_rig
from cagetrack.track import Tracker, TrackOptions, auto_settings, classify


def main(args):
    track = settings.block("track", args.settings)
    capture = load_capture(read_json(args.capture_json)["root"])
    manifest = capture.root / "capture.yaml"
    silhouettes = capture.has("silhouettes") or (capture.has("images")
                                                 and capture.has("backgrounds"))
    clouds = capture.has("reconstructions")
    if not clouds and not (silhouettes and track["silhouette_weight"] > 0):
        raise InputError(manifest, "has no reconstructions to track from, and silhouettes "
                                   "are off (track.silhouette_weight 0) or missing")
    frames = parse_frames(args.frames)
    outside = sorted(set(frames) - set(capture.frames))
    if outside:
        raise InputError(manifest, f"has no frame {outside[0]} (--frames)")
    rig = read_rig(args.rig)
    cameras = capture.load_cameras() if silhouettes else []
    previous = None if args.previous is None else read_cage_parameters(args.previous)
    decision = reconstruction_kind(track["reconstruction"], capture, frames, cameras,
                                   previous, diagonal=bbox_diagonal(rig.template_vertices))
    kind = decision["kind"] if decision else "surface"
    tracker = Tracker(rig, track_options(track, args, surface=clouds and kind == "surface"))
    start_tracker(tracker, args, capture, frames, previous)

    def observe(frame):
        points = normals = None
        if clouds:
            points, normals = read_observation(capture.reconstruction_path(frame))
        masks = [read_observed(capture, c, frame) for c in cameras] if cameras else None
        observed = tracker.observe(points=points, normals=normals, kind=kind,
                                   masks=masks, cameras=cameras)
        if observed.cloud is None and observed.contours is None:
            raise InputError(manifest, f"frame {frame}: no silhouette has a contour inside "
                                       "its image, and there is no reconstruction")
        return observed

    results = []
    for frame, observed in zip(frames, read_ahead(observe, frames)):
        results.append(tracker.track(observed))
        log_result(frame, results[-1], tracker.diagonal)
    params = {"source": "track", "options": tracker.options.as_dict(),
              "reconstruction": decision, "early_fits": tracker.early_fits,
              **{key: [getattr(r, key) for r in results]
                 for key in ("residual", "fit", "lost", "reliable", "miss")}}
    write_cages(args.out, frames, np.stack([r.cage for r in results]), params)
    lost = [r.lost for r in results]
    log.info("tracked %d frames (%d..%d), %d lost, %d of them found again", len(frames),
             frames[0], frames[-1], sum(lost),
             sum(r.lost and r.reliable for r in results))


def track_options(track: dict, args, *, surface: bool) -> TrackOptions:
    """The tracker's options: the track block ``track``'s and ``--data-samples``, its
    ``auto`` settings decided by whether the frames are tracked from ``surface`` point
    clouds. A value out of range stops the stage with a usage error."""
    auto = auto_settings(clouds=surface)
    chosen = {"samples": track["samples"], "temporal_shape": track["temporal_shape"]}
    try:
        return TrackOptions(**{key: auto[key] if value == "auto" else value
                               for key, value in chosen.items()},
                            data_samples=args.data_samples, loss_factor=track["loss_factor"],
                            velocity=track["velocity"],
                            silhouette_weight=track["silhouette_weight"],
                            edge_prior=track["edge_prior"], motion_gate=track["motion_gate"])
    except ValueError as exc:
        parser.error(str(exc))


def log_result(frame: int, result, diagonal: float) -> None:
    """Log how a frame was tracked: its residual (model units and % of the template's
    ``diagonal``), its silhouette misfit, and whether it was tracked again or lost."""
    log.info("frame %d: residual %.3g (%.3f%% of the diagonal)%s%s", frame,
             result.residual, 100 * result.residual / diagonal,
             "" if result.fit is None else f", silhouette misfit {100 * result.fit:.2f}%",
             "" if not result.retried else ", tracked again" if not result.lost
             else ", lost and found again" if result.reliable
             else ", lost (not used for the next frames)")


def reconstruction_kind(setting, capture, frames, cameras, previous, *,
                        diagonal) -> dict | None:
    """What the reconstructions are (``KindDecision.as_dict()`` with ``"source"``; None
    without reconstructions): as set (``setting``, the track block's ``reconstruction``),
    as the chunk before decided, or decided from up to three of the chunk's frames against
    their silhouettes."""
    if not capture.has("reconstructions"):
        return None
    if setting != "auto":
        return {"kind": setting, "share_off_cones": None, "points": 0, "source": "setting"}
    if previous is not None and "reconstruction" in previous:
        return previous["reconstruction"]
    if not cameras:
        return {"kind": "surface", "share_off_cones": None, "points": 0,
                "source": "auto (no silhouettes)"}
    seen = [(read_observation(capture.reconstruction_path(f))[0],
             [read_observed(capture, c, f) for c in cameras]) for f in frames[:3]]
    decision = classify(seen, cameras, diagonal=diagonal).as_dict()
    log.info("the reconstructions are %s (auto: %.1f%% of their points off the "
             "silhouettes' cones)", decision["kind"].replace("_", " "),
             100 * decision["share_off_cones"])
    return {**decision, "source": "auto"}


def start_tracker(tracker, args, capture, frames, previous) -> None:
    """Start from the rest cage (the first chunk) or from the chunk before's reliable
    frames, as one run over both chunks would have kept them."""
    manifest = capture.root / "capture.yaml"
    if args.previous is None:
        if frames[0] != capture.frames[0]:
            raise InputError(manifest, f"frame {frames[0]} is not the first frame: "
                                       "--previous must give the cages before it")
        tracker.start([])
        return
    before, cages = read_cages(args.previous)
    at = capture.frames.index(frames[0])
    if before.size == 0 or at == 0 or before[-1] != capture.frames[at - 1]:
        raise InputError(args.previous, f"does not end just before frame {frames[0]}")
    # None reliable: its last two cages all the same, closer than the rest cage.
    kept = np.flatnonzero(previous["reliable"])
    tracker.start(list(cages[kept] if kept.size else cages[-2:]),
                  latest=None if previous["reliable"][-1] else cages[-1],
                  unreliable=len(cages) - 1 - (kept[-1] if kept.size else -1),
                  residuals=np.take(previous["residual"], kept),
                  misses=[m for m in previous.get("miss", []) if m is not None],
                  fits=[f for f, ok in zip(previous.get("fit", []), previous["reliable"])
                        if ok and f is not None],
                  early_fits=previous.get("early_fits", []))


parser = argparse.ArgumentParser(prog="track", description=__doc__)
parser.add_argument("--capture-json", required=True, type=Path)
parser.add_argument("--rig", required=True, type=Path)
parser.add_argument("--frames", required=True, help="consecutive frames, e.g. 0-24")
parser.add_argument("--previous", type=Path,
                    help="cages file of the chunk just before (absent for the first chunk)")
parser.add_argument("--out", required=True, type=Path)
settings.add_option(parser, "track")
parser.add_argument("--data-samples", type=int, default=TrackOptions().data_samples,
                    help="data points matched to the surface per iteration (default "
                         "%(default)s)")

if __name__ == "__main__":
    run(main, parser)
