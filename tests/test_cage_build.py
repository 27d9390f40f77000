"""Tests for cagetrack.cage.build: a valid, tight cage on a closed mesh with a concave
waist; separate limbs stay separate; the motion of a sequence steers the cage."""

import numpy as np
import pymeshlab
import pytest
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components

from cagetrack.cage.build import build_cage, build_sequence_cage
from cagetrack.cage.check import check_cage
from cagetrack.cage.motion import limb_contacts, motion_frames, motion_nonrigidity
from cagetrack.geom.distance import surface_distance, winding_number
from cagetrack.synth.figures import bend, capsule


@pytest.fixture(scope="module")
def peanut():
    """Two-lobed closed genus-0 mesh (642 vertices): an icosphere pinched at x = 0.

    Lobes reach a radius of 0.82 from the x axis, the waist only 0.3.
    """
    ms = pymeshlab.MeshSet()
    ms.create_sphere(radius=1.0, subdiv=3)
    mesh = ms.current_mesh()
    v = np.array(mesh.vertex_matrix(), dtype=np.float64)
    f = np.array(mesh.face_matrix(), dtype=np.int64)
    v[:, 0] *= 2.0
    v[:, 1:] *= (0.3 + 0.6 * np.abs(v[:, 0]))[:, None]
    return v, f


@pytest.fixture(scope="module")
def cage(peanut):
    return build_cage(*peanut, target_vertices=60)


@pytest.fixture(scope="module")
def two_limbs():
    """Two parallel capsules along y (radius 0.07, 0.94 long), 3 cm apart: 964 vertices.

    The gap is 3 % of the bounding-box diagonal (1.0): wider than the wrap ball plus twice
    the clearance, narrower than what the earlier recipe (2 % ball, 1 % offset) bridged.
    """
    v, f = capsule(length=0.8, radius=0.07, around=16, along=24, cap_rings=4)
    v, f = v[:, [1, 0, 2]], f[:, [0, 2, 1]]  # along y; the axis swap mirrors, so flip faces
    shift = np.array([0.07 + 0.015, 0.0, 0.0])
    return np.vstack([v - shift, v + shift]), np.vstack([f, f + v.shape[0]])


def test_cage_is_valid_and_encloses(peanut, cage):
    v, _ = peanut
    cage_v, cage_f = cage
    assert cage_v.dtype == np.float64 and cage_f.dtype == np.int64
    report = check_cage(cage_v, cage_f, model_vertices=v)
    assert abs(report["vertices"] - 60) <= 6
    assert report["genus"] == 0 and report["components"] == 1
    clearance = 0.005 * np.linalg.norm(np.ptp(v, axis=0))
    assert report["min_clearance"] >= clearance
    # Coarse, but not a convex blob (radius 0.82 at the waist): the waist stays visible.
    waist = np.abs(cage_v[:, 0]) < 0.3
    assert waist.any() and np.linalg.norm(cage_v[waist, 1:], axis=1).max() < 0.6


def test_cage_follows_the_surface(peanut, cage):
    v, f = peanut
    # Every cage vertex lies near the model: no vertex pushed far out.
    dist, _, _ = surface_distance(cage[0], v, f)
    assert dist.max() < 0.05 * np.linalg.norm(np.ptp(v, axis=0))


@pytest.fixture(scope="module")
def bent_cage(peanut):
    """Cage of the peanut given a sequence that bends it at the waist."""
    v, f = peanut
    return build_cage(v, f, target_vertices=60, frames=bend(v, np.linspace(0.0, 0.8, 4)))


def test_build_is_deterministic_and_independent_of_earlier_builds(peanut, cage, bent_cage):
    # The weighted build ran in between (bent_cage): MeshLab remembers filter options
    # between calls, so one that left "quality weighting" on must not change this one.
    v, f = peanut
    again = build_cage(v, f, target_vertices=60)
    np.testing.assert_array_equal(again[0], cage[0])
    np.testing.assert_array_equal(again[1], cage[1])


def test_larger_clearance_is_respected(peanut):
    v, f = peanut
    cage_v, cage_f = build_cage(v, f, target_vertices=40, clearance=0.1)
    report = check_cage(cage_v, cage_f, model_vertices=v)
    assert report["min_clearance"] >= 0.1
    assert abs(report["vertices"] - 40) <= 4


def test_close_limbs_keep_separate_cages(two_limbs):
    v, f = two_limbs
    cage_v, cage_f = build_cage(v, f, target_vertices=40)
    report = check_cage(cage_v, cage_f, model_vertices=v)
    assert report["components"] == 2 and report["genus"] == 0
    assert abs(report["vertices"] - 40) <= 4
    assert report["min_clearance"] >= 0.005 * np.linalg.norm(np.ptp(v, axis=0))
    # Each component encloses exactly one limb.
    n_comp, label = connected_components(
        coo_matrix((np.ones(cage_f.size), (np.repeat(cage_f[:, 0], 3), cage_f.ravel())),
                   shape=(cage_v.shape[0],) * 2), directed=False)
    left = v[:, 0] < 0
    enclosed = [winding_number(v, cage_v, cage_f[label[cage_f[:, 0]] == part]) > 0.5
                for part in range(n_comp)]
    holds_left = [e[left].all() and not e[~left].any() for e in enclosed]
    holds_right = [e[~left].all() and not e[left].any() for e in enclosed]
    assert sorted(holds_left) == [False, True] and sorted(holds_right) == [False, True]


def test_nonrigidity_is_zero_for_rigid_motion_and_peaks_at_the_joint():
    v, _ = capsule(length=1.0, radius=0.12, around=16, along=24, cap_rings=4)
    angle = 0.7
    turn = np.array([[np.cos(angle), -np.sin(angle), 0.0], [np.sin(angle), np.cos(angle), 0.0],
                     [0.0, 0.0, 1.0]])
    rigid = np.stack([v, v @ turn.T + [0.3, -0.2, 0.1]])
    assert np.abs(motion_nonrigidity(v, rigid)).max() < 1e-6
    residual = motion_nonrigidity(v, bend(v, np.linspace(0.0, 1.2, 6)))
    joint, ends = residual[np.abs(v[:, 0]) < 0.1], residual[np.abs(v[:, 0]) > 0.4]
    assert joint.min() > 3.0 * ends.max()


def test_frames_keep_the_cage_valid(peanut, bent_cage):
    v, _ = peanut
    cage_v, cage_f = bent_cage
    report = check_cage(cage_v, cage_f, model_vertices=v)
    assert abs(report["vertices"] - 60) <= 6 and report["genus"] == 0


def test_bad_arguments():
    v = np.zeros((10, 3))
    f = np.zeros((10, 3), dtype=np.int64)
    with pytest.raises(ValueError, match=r"vertices must be \(m >= 4, 3\), got \(10, 2\)"):
        build_cage(v[:, :2], f)
    with pytest.raises(ValueError, match=r"faces must be \(f >= 4, 3\), got \(10,\)"):
        build_cage(v, f[:, 0])
    with pytest.raises(ValueError, match=r"faces index vertices outside 0\.\.9"):
        build_cage(v, f + 10)
    with pytest.raises(ValueError, match=r"setting cage.vertices: got 4; allowed: an integer >= 8"):
        build_cage(v, f, target_vertices=4)
    with pytest.raises(ValueError, match=r"clearance must be positive, got -1.0"):
        build_cage(v, f, clearance=-1.0)
    with pytest.raises(ValueError, match=r"frames must be \(t >= 1, 10, 3\), got \(2, 9, 3\)"):
        build_cage(v, f, frames=np.zeros((2, 9, 3)))
    with pytest.raises(ValueError, match=r"frames have NaN or infinite coordinates"):
        build_cage(v, f, frames=np.full((2, 10, 3), np.nan))


def test_limb_contacts_count_folds_not_neighbours():
    v, _ = capsule()
    # Straight, gently bent, folded back on itself (the two halves 30 degrees apart).
    seq = bend(v, np.radians([0.0, 40.0, 150.0]))
    counts = limb_contacts(seq)
    assert counts[0] == 0 and counts[1] == 0 and counts[2] > 50
    # Counted against the whole sequence: without the folded frame nothing ever touches.
    np.testing.assert_array_equal(limb_contacts(seq[:2]), [0, 0])
    np.testing.assert_array_equal(limb_contacts(seq[::-1]), counts[::-1])


def test_motion_frames_are_evenly_spaced_and_bounded():
    np.testing.assert_array_equal(motion_frames(5), np.arange(5))
    picks = motion_frames(175)
    assert picks.size == 35 and picks[0] == 0 and picks[-1] == 174
    assert np.ptp(np.diff(picks)) <= 1


@pytest.mark.slow
def test_sequence_cage_is_built_around_the_open_pose():
    v, f = capsule()
    folded, straight, bent = bend(v, np.radians([150.0, 0.0, 60.0]))
    frames = np.stack([straight, bent])
    cage_v, cage_f, index, contacts = build_sequence_cage(folded, f, frames, target_vertices=60)
    assert index == 0 and contacts["limb_contacts_template"] > 0
    assert contacts["limb_contacts_reference"] == 0
    check_cage(cage_v, cage_f, model_vertices=straight)          # encloses the chosen pose
    _, _, index, contacts = build_sequence_cage(folded, f, frames, target_vertices=60,
                                                reference="template")
    assert index is None and contacts == {}


def test_refinement_makes_the_cage_span_the_motion_better(peanut, bent_cage, monkeypatch):
    # The same build with the refinement's L-BFGS stopped before its first step.
    from cagetrack.cage import build as cage_build
    from cagetrack.cage import wrap as cage_wrap
    v, f = peanut
    frames = bend(v, np.linspace(0.0, 0.8, 4))
    monkeypatch.setattr(cage_build, "_REFINE_ITERATIONS", 0)
    plain_v, plain_f = build_cage(v, f, target_vertices=60, frames=frames)
    cage_v, cage_f = bent_cage
    np.testing.assert_array_equal(plain_f, cage_f)
    refined = cage_wrap._subspace_rms(cage_v, cage_f, v, frames)
    assert refined < 0.8 * cage_wrap._subspace_rms(plain_v, plain_f, v, frames)
