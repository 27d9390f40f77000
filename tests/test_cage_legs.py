"""Tests for the cage between two legs that part: a procedural figure whose legs meet at
a crotch and swing apart; the cage keeps them apart almost as high as the body does,
given the motion or, from the figure alone, where the legs are far apart along the
surface."""

import numpy as np
import pymeshlab
import pytest

from cagetrack.cage.build import build_cage, local_clearance
from cagetrack.cage.check import bridged_pairs, check_cage
from cagetrack.cage.motion import parting_pairs
from cagetrack.synth.figures import capsule_union

pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def legs():
    """Hips and two legs (capsules, radius 6.5 cm) that touch under the hips and are 11 cm
    apart at the feet, so the gap between them narrows to nothing at a crotch (y about
    0.88 m), as a body's does. 12 frames swing the legs +-0.6 rad about the hips, in
    opposite phase, with the rotation blended in over 10 cm. Metres, y up; about 6000
    vertices, bounding-box diagonal 1.2.
    """
    parts = [((-0.08, 1.0, 0), (0.08, 1.0, 0), 0.12),
             ((-0.13, 0.08, 0), (-0.066, 0.92, 0), 0.065),
             ((0.13, 0.08, 0), (0.066, 0.92, 0), 0.065)]
    v, f = capsule_union(parts, box=((-0.3, -0.02, -0.15), (0.3, 1.15, 0.15)), voxel=0.015)
    s = np.clip((0.95 - v[:, 1]) / 0.1, 0.0, 1.0)
    angle = (0.6 * np.sin(2 * np.pi * np.arange(12) / 12)[:, None] * np.sign(v[:, 0])
             * s * s * (3 - 2 * s))                                          # (12, m)
    frames = np.repeat(v[None], 12, axis=0)
    y = v[:, 1] - 0.95
    frames[..., 1] = 0.95 + np.cos(angle) * y - np.sin(angle) * v[:, 2]
    frames[..., 2] = np.sin(angle) * y + np.cos(angle) * v[:, 2]
    clearance = 0.005 * np.linalg.norm(np.ptp(v, axis=0))
    pairs, gaps = parting_pairs(v, frames, 8 * clearance)
    return v, f, frames, clearance, pairs, gaps


@pytest.fixture(scope="module")
def cages(legs):
    v, f, frames, *_ = legs
    return (build_cage(v, f, target_vertices=80, frames=frames),
            build_cage(v, f, target_vertices=80))


def test_parting_pairs_are_the_two_legs_below_the_crotch(legs):
    v, f, frames, clearance, pairs, gaps = legs
    assert len(pairs) > 100
    assert (np.sign(v[pairs[:, 0], 0]) != np.sign(v[pairs[:, 1], 0])).all()   # left-right
    assert v[pairs, 1].max() < 0.95 and (gaps < 8 * clearance).all()
    # A rigid motion parts nothing, and then nothing gets less clearance.
    rigid = np.repeat(v[None] + 0.3, 3, axis=0)
    assert parting_pairs(v, rigid, 8 * clearance)[0].size == 0
    np.testing.assert_array_equal(local_clearance(v, f, rigid, clearance), clearance)
    # The clearance is cut only there, to a third of the gap, never below a quarter.
    local = local_clearance(v, f, frames, clearance)
    cut = local < clearance
    assert cut.any() and np.isin(np.flatnonzero(cut), pairs).all()
    assert local.min() >= 0.25 * clearance - 1e-12


def test_cage_keeps_the_legs_apart_up_to_the_crotch(legs, cages):
    v, _, _, clearance, pairs, _ = legs
    (cage_v, cage_f), (static_v, static_f) = cages
    report = check_cage(cage_v, cage_f, model_vertices=v)
    assert report["genus"] == 0 and report["components"] == 1
    assert report["min_clearance"] >= 0.25 * clearance
    mid_y = v[pairs, 1].mean(axis=1)
    crotch = 0.88                          # where the legs enter the hips, 8 mm apart
    bridged = bridged_pairs(cage_v, cage_f, v[pairs[:, 0]], v[pairs[:, 1]])
    static = bridged_pairs(static_v, static_f, v[pairs[:, 0]], v[pairs[:, 1]])
    # The cage keeps the legs apart up to within 6 clearances (3.6 cm) of the crotch and
    # bridges no pair lower than 22 below it. From the figure alone the legs, far apart
    # along the surface below the crotch, are kept apart as high, and fewer than half the
    # pairs are bridged.
    assert mid_y[~bridged].max() > crotch - 6 * clearance
    assert not bridged[mid_y < crotch - 22 * clearance].any()
    assert bridged.sum() < 0.3 * len(pairs)
    assert mid_y[~static].max() > crotch - 6 * clearance
    assert static.sum() < 0.45 * len(pairs)


def test_bridged_pairs_of_two_boxes():
    ms = pymeshlab.MeshSet()
    ms.create_cube(size=1.0)
    cube_v = np.asarray(ms.current_mesh().vertex_matrix(), dtype=np.float64)
    cube_f = np.asarray(ms.current_mesh().face_matrix(), dtype=np.int64)
    shift = np.array([1.0, 0.0, 0.0])
    two_v, two_f = np.vstack([cube_v - shift, cube_v + shift]), np.vstack([cube_f, cube_f + 8])
    first = np.array([[-1.0, 0.0, 0.0], [-1.0, 0.0, 0.0], [1.2, 0.1, 0.1]])
    second = np.array([[1.0, 0.0, 0.0], [-0.6, 0.2, -0.3], [0.9, -0.2, 0.3]])
    np.testing.assert_array_equal(bridged_pairs(two_v, two_f, first, second),
                                  [False, True, True])
    wide = cube_v * np.array([4.0, 1.0, 1.0])           # one box around both: all bridged
    assert bridged_pairs(wide, cube_f, first, second).all()
    with pytest.raises(ValueError, match="both be"):
        bridged_pairs(two_v, two_f, first, second[:2])
