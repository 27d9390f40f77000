"""A lost track is noticed from the silhouettes alone and found again: a frame rate that
drops mid-sequence, a camera gone for a few frames."""

import numpy as np
import pytest

from cagetrack.geom.mesh import bbox_diagonal
from cagetrack.score.scoring import render_silhouette
from cagetrack.synth.cameras import ring_cameras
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
