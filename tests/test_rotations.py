import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from cagetrack.rotations import OneRings, nearest_rotations


def svd_rotations(a):
    u, _, vt = np.linalg.svd(a)
    u[..., :, 2] *= np.sign(np.linalg.det(u @ vt))[..., None]
    return u @ vt


def test_rotations_and_their_polar_factors_are_recovered():
    r = Rotation.random(50, random_state=0).as_matrix()
    np.testing.assert_allclose(nearest_rotations(r), r, atol=1e-12)
    rng = np.random.default_rng(0)
    b = rng.normal(size=(50, 3, 3))
    spd = b @ b.transpose(0, 2, 1) + 0.1 * np.eye(3)       # R · SPD: polar factor is R
    np.testing.assert_allclose(nearest_rotations(r @ spd), r, atol=1e-10)


def test_general_matrices_match_the_svd_answer_including_reflections():
    a = np.random.default_rng(1).normal(size=(4, 100, 3, 3))
    got = nearest_rotations(a)
    assert got.shape == a.shape and (np.linalg.det(a) < 0).any()
    np.testing.assert_allclose(got, svd_rotations(a), atol=1e-10)
    np.testing.assert_allclose(np.linalg.det(got), 1.0, atol=1e-12)
    rank2 = np.diag([1.0, 2.0, 0.0])[None]
    np.testing.assert_allclose(nearest_rotations(rank2), np.eye(3)[None], atol=1e-12)
    with pytest.raises(ValueError, match=r"got \(3, 2\)"):
        nearest_rotations(np.zeros((3, 2)))


def test_one_ring_rotations_of_a_rigid_motion(small_rig):
    # The subdivided box cage has flat one-rings: the normal term must still fix them.
    rings = OneRings(small_rig.cage_vertices, small_rig.cage_faces)
    r = Rotation.random(3, random_state=2).as_matrix()
    cages = np.einsum("fij,nj->fni", r, small_rig.cage_vertices) + np.array([1.0, -2.0, 0.5])
    got = rings.rotations(cages)
    assert got.shape == (3, small_rig.cage_vertices.shape[0], 3, 3)
    np.testing.assert_allclose(got, np.broadcast_to(r[:, None], got.shape), atol=1e-10)


def test_rotate_equals_applying_the_rotations(small_rig):
    rings = OneRings(small_rig.cage_vertices, small_rig.cage_faces)
    rng = np.random.default_rng(3)
    cages = small_rig.cage_vertices + rng.normal(scale=0.05, size=(4,) + small_rig.cage_vertices.shape)
    vectors = rng.normal(size=small_rig.cage_vertices.shape)
    expected = np.einsum("fnij,nj->fni", rings.rotations(cages), vectors)
    np.testing.assert_allclose(rings.rotate(vectors, cages), expected, atol=1e-12)
    with pytest.raises(ValueError, match="cages must be"):
        rings.rotations(cages[0])
