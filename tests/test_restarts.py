"""A lost frame's restarts: the cameras' vertical, the turned cages, a body that turned
faster than it was followed found again, a shape gone astray found under the rest
shape, and the fresh attempt's silhouettes alone."""

import dataclasses

import numpy as np
from scipy.spatial.transform import Rotation

from cagetrack.geom.mesh import bbox_diagonal
from cagetrack.score.scoring import render_silhouette
from cagetrack.synth.cameras import ring_cameras
from cagetrack.track import Frame, Tracker
from cagetrack.track.restarts import TURNS, cameras_up, turned
from conftest import surface_rms


def ring(rig, count, up=(0.0, 1.0, 0.0)):
    return ring_cameras(count, center=rig.template_vertices.mean(axis=0),
                        radius=4 * bbox_diagonal(rig.template_vertices), height_offset=0.5,
                        up=up, width=320, height=240, fov_deg=25.0)


def test_the_cameras_up_is_the_rings_axis():
    for up in ((0.0, 1.0, 0.0), (0.0, 0.0, 1.0), (1.0, 2.0, -0.5)):
        cameras = ring_cameras(4, center=(0.0, 0.0, 0.0), radius=3.0, height_offset=0.8,
                               up=up, width=64, height=48)
        np.testing.assert_allclose(cameras_up(cameras), np.array(up) / np.linalg.norm(up),
                                   atol=1e-12)
    assert cameras_up([]) is None
    # Two cameras upside down to each other agree on no vertical.
    one = ring_cameras(1, center=(0.0, 0.0, 0.0), radius=3.0, height_offset=0.0,
                       width=64, height=48)[0]
    roll = np.diag([-1.0, -1.0, 1.0])           # half a turn about the viewing axis
    flipped = dataclasses.replace(one, R=roll @ one.R, t=roll @ one.t)
    assert cameras_up([one, flipped]) is None


def test_turned_cages_turn_about_the_vertical_through_the_centre():
    rng = np.random.default_rng(0)
    cage = rng.normal(size=(30, 3)) + [1.0, 2.0, 3.0]
    up = np.array([0.0, 0.6, 0.8])
    out = turned(cage, up)
    assert len(out) == 2 * len(TURNS)
    centre = cage.mean(axis=0)
    for k, moved in enumerate(out):
        angle = TURNS[k // 2] * (1 if k % 2 == 0 else -1)
        expected = Rotation.from_rotvec(np.radians(angle) * up).apply(cage - centre) + centre
        np.testing.assert_allclose(moved, expected, atol=1e-12)
        np.testing.assert_allclose(moved.mean(axis=0), centre, atol=1e-12)
        np.testing.assert_allclose((moved - centre) @ up, (cage - centre) @ up, atol=1e-12)


def test_a_body_that_turned_far_between_two_frames_is_found_again(small_rig):
    # From 4 cameras' silhouettes, a capsule turning 3 degrees a frame about the vertical
    # jumps 78 degrees: the wide search from the last cage stays lost (13 % of the
    # diagonal off); from the last cage turned, it is back within two frames.
    cameras = ring(small_rig, 4)
    centre = small_rig.cage_vertices.mean(axis=0)
    tracker = Tracker(small_rig)
    tracker.start([])
    errors, lost = [], []
    for angle in (0, 3, 6, 9, 12, 90, 93, 96, 99):
        turn = Rotation.from_rotvec(np.radians(angle) * np.array([0.0, 1.0, 0.0]))
        truth = small_rig.weights @ (turn.apply(small_rig.cage_vertices - centre) + centre)
        masks = [render_silhouette(truth, small_rig.template_faces, c) for c in cameras]
        result = tracker.track(tracker.observe(masks=masks, cameras=cameras))
        errors.append(surface_rms(small_rig, result.cage, truth))
        lost.append(result.lost)
    assert max(errors[:5]) < 0.01 and not any(lost[:5])
    assert lost[5] and errors[-1] < 0.01, errors


def test_a_shape_gone_astray_is_found_again_under_the_rest_shape(small_rig):
    # The capsule stands still before 4 cameras; after 6 frames the tracker's last cages
    # are bent (the far end aside by 0.6 of the length, a shape no silhouette shows). A
    # search whose prior keeps that shape stays 5 % of the diagonal off; one under the
    # rest shape alone finds the capsule at once.
    cameras = ring(small_rig, 4)
    truth = small_rig.weights @ small_rig.cage_vertices
    masks = [render_silhouette(truth, small_rig.template_faces, c) for c in cameras]
    tracker = Tracker(small_rig)
    tracker.start([])
    for _ in range(6):
        tracker.track(tracker.observe(masks=masks, cameras=cameras))
    cage = small_rig.cage_vertices
    length = np.ptp(cage[:, 0])
    bent = cage + np.outer(0.6 * length * ((cage[:, 0] - cage[:, 0].min()) / length) ** 2,
                           [0.0, 1.0, 0.0])
    tracker.start([bent, bent], residuals=tracker.residuals, misses=tracker.misses,
                  fits=tracker.fits, early_fits=tracker.early_fits)
    results = [tracker.track(tracker.observe(masks=masks, cameras=cameras)) for _ in range(2)]
    assert results[0].lost
    assert max(surface_rms(small_rig, r.cage, truth) for r in results) < 0.01


def test_a_fresh_attempt_fits_the_silhouettes_alone_and_measures_both(small_rig):
    # A frame whose reconstruction lies 10 % of the diagonal off its silhouettes: the
    # fresh attempt lands where the silhouettes alone put the cage, and its residual
    # still sees the reconstruction.
    cameras = ring(small_rig, 4)
    truth = small_rig.weights @ small_rig.cage_vertices
    masks = [render_silhouette(truth, small_rig.template_faces, c) for c in cameras]
    shift = np.array([0.1 * bbox_diagonal(small_rig.template_vertices), 0.0, 0.0])
    tracker = Tracker(small_rig)
    tracker.start([])
    both = tracker.observe(points=truth + shift, masks=masks, cameras=cameras)
    alone = Frame(contours=both.contours, grid=both.grid)
    fresh = tracker.register(small_rig.cage_vertices, both, wide=True, fresh=True)
    seen = tracker.register(small_rig.cage_vertices, alone, wide=True, fresh=True)
    np.testing.assert_array_equal(fresh.cage, seen.cage)
    assert fresh.residual > 5 * seen.residual
