"""A lost track is noticed from the silhouettes alone and found again: a frame rate that
drops mid-sequence, a camera gone for a few frames."""

from dataclasses import replace

import numpy as np
import pytest

from cagetrack.geom import bbox_diagonal
from cagetrack.score.scoring import render_silhouette
from cagetrack.synth import DEFAULTS, KINDS, bend, reconstruct, ring_cameras
from cagetrack.track import Tracker, TrackOptions
from conftest import rigid_cages, surface_rms
from test_track import NO_SEARCH


def ring(rig, count=6, size=(320, 240)):
    centre = rig.template_vertices.mean(axis=0)
    return ring_cameras(count, center=centre, radius=4 * bbox_diagonal(rig.template_vertices),
                        height_offset=0.5, width=size[0], height=size[1], fov_deg=25.0)


def track(rig, frames, options, *, gone=()):
    """Track the rig's rigid motion (3 degrees and 1 % of the diagonal a frame) at the
    given frames from silhouettes alone, camera 0 seeing nothing at frames ``gone``;
    each frame's distance to the truth, fraction of the diagonal, and the results."""
    cameras = ring(rig)
    cages = rigid_cages(rig, max(frames) + 1)
    tracker = Tracker(rig, options)
    tracker.start([])
    errors, results = [], []
    for f in frames:
        truth = rig.weights @ cages[f]
        masks = [render_silhouette(truth, rig.template_faces, c) for c in cameras]
        if f in gone:
            masks[0] = np.zeros_like(masks[0])
        result = tracker.track(tracker.observe(masks=masks, cameras=cameras))
        errors.append(surface_rms(rig, result.cage, truth))
        results.append(result)
    return np.array(errors), results


@pytest.fixture(scope="module")
def dropped(small_rig):
    # Six frames at the full rate, then every fifteenth: 45 degrees and 15 % of the
    # diagonal between frames, three times the motion the prediction foresees.
    frames = list(range(6)) + list(range(20, 110, 15))
    return frames, {name: track(small_rig, frames, TrackOptions(**opts))
                    for name, opts in (("with", {}), ("without", NO_SEARCH))}


def test_a_frame_rate_drop_is_noticed_and_the_track_found_again(dropped):
    frames, runs = dropped
    errors, results = runs["with"]
    lost = [f for f, r in zip(frames, results) if r.lost]
    # The first frame after the drop is out of line with the frames before it, searched
    # for and found: the track holds as before the drop at every frame (the truth is in
    # the cage's subspace: a rigid motion of the cage).
    assert lost == [20] and all(r.reliable for r in results)
    assert errors.max() < 0.01
    # Without the wide searches the drop loses the track for several frames.
    without, missed = runs["without"]
    at = frames.index(20)
    assert (without[at:at + 3] > 0.05).all()
    assert max(r.fit for r in missed[at:at + 3]) > 0.1      # the silhouettes said so


def test_a_camera_gone_for_a_few_frames_does_not_lose_the_track(small_rig):
    frames = list(range(12))
    errors, results = track(small_rig, frames, TrackOptions(), gone={4, 5, 6})
    assert errors.max() < 0.01
    assert all(r.reliable for r in results)


@pytest.fixture(scope="module")
def bending(small_rig):
    """The template bending 40 degrees over 8 frames (not in the cage subspace), its
    silhouettes in 6 cameras, and every kind of synthetic reconstruction of it."""
    frames = bend(small_rig.template_vertices, np.radians(np.linspace(0, 40, 8)))
    cameras = ring(small_rig)
    masks = [[render_silhouette(v, small_rig.template_faces, c) for c in cameras]
             for v in frames]
    clouds = {}
    for kind in KINDS:
        rng = np.random.default_rng(7)
        options = replace(DEFAULTS[kind], points=3000)
        clouds[kind] = [reconstruct(kind, v, small_rig.template_faces, cameras, m, options,
                                    rng) for v, m in zip(frames, masks)]
    return frames, cameras, masks, clouds


def track_bending(rig, bending, kind):
    """RMS vertex error over the frames, fraction of the diagonal, tracked from the
    silhouettes and a reconstruction of ``kind`` (None: the silhouettes alone)."""
    frames, cameras, masks, clouds = bending
    tracker = Tracker(rig)
    tracker.start([])
    errors = []
    for k, (truth, m) in enumerate(zip(frames, masks)):
        points, normals = clouds[kind][k] if kind else (None, None)
        decided = "visual_hull" if kind == "visual-hull" else "surface"
        result = tracker.track(tracker.observe(points=points, normals=normals, kind=decided,
                                               masks=m, cameras=cameras))
        errors.append(np.sqrt(np.mean(np.sum((rig.weights @ result.cage - truth) ** 2, 1))))
    return np.sqrt(np.mean(np.square(errors))) / bbox_diagonal(rig.template_vertices)


@pytest.mark.parametrize("kind", KINDS)
def test_a_reconstruction_never_tracks_worse_than_the_silhouettes_alone(small_rig, bending,
                                                                         kind):
    alone = track_bending(small_rig, bending, None)
    assert track_bending(small_rig, bending, kind) <= alone
