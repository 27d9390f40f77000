"""Tests for cagetrack.cage_build on a small closed mesh with a concave waist."""

import numpy as np
import pymeshlab
import pytest

from cagetrack.cage_build import build_cage
from cagetrack.cage_check import check_cage, surface_distance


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


def test_cage_is_valid_and_encloses(peanut, cage):
    v, _ = peanut
    cage_v, cage_f = cage
    assert cage_v.dtype == np.float64 and cage_f.dtype == np.int64
    report = check_cage(cage_v, cage_f, model_vertices=v)
    assert abs(report["vertices"] - 60) <= 6
    assert report["genus"] == 0 and report["components"] == 1
    clearance = 0.01 * np.linalg.norm(np.ptp(v, axis=0))
    assert report["min_clearance"] >= clearance
    # Coarse, but not a convex blob (radius 0.82 at the waist): the waist stays visible.
    waist = np.abs(cage_v[:, 0]) < 0.3
    assert waist.any() and np.linalg.norm(cage_v[waist, 1:], axis=1).max() < 0.7


def test_cage_follows_the_surface(peanut, cage):
    v, f = peanut
    # Every cage vertex lies near the model: no vertex pushed far out.
    dist, _, _ = surface_distance(cage[0], v, f)
    assert dist.max() < 0.1 * np.linalg.norm(np.ptp(v, axis=0))


def test_build_is_deterministic(peanut, cage):
    again = build_cage(*peanut, target_vertices=60)
    np.testing.assert_array_equal(again[0], cage[0])
    np.testing.assert_array_equal(again[1], cage[1])


def test_larger_clearance_is_respected(peanut):
    v, f = peanut
    cage_v, cage_f = build_cage(v, f, target_vertices=40, clearance=0.1)
    report = check_cage(cage_v, cage_f, model_vertices=v)
    assert report["min_clearance"] >= 0.1
    assert abs(report["vertices"] - 40) <= 4


def test_bad_arguments():
    v = np.zeros((10, 3))
    f = np.zeros((10, 3), dtype=np.int64)
    with pytest.raises(ValueError, match=r"vertices must be \(m >= 4, 3\), got \(10, 2\)"):
        build_cage(v[:, :2], f)
    with pytest.raises(ValueError, match=r"faces must be \(f >= 4, 3\), got \(10,\)"):
        build_cage(v, f[:, 0])
    with pytest.raises(ValueError, match=r"faces index vertices outside 0\.\.9"):
        build_cage(v, f + 10)
    with pytest.raises(ValueError, match=r"target_vertices must be an integer >= 8, got 4"):
        build_cage(v, f, target_vertices=4)
    with pytest.raises(ValueError, match=r"clearance must be positive, got -1.0"):
        build_cage(v, f, clearance=-1.0)
