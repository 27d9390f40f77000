import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from cagetrack.geom import rotations
from cagetrack.geom.rotations import OneRings, nearest_rotations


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
    cages = small_rig.cage_vertices + rng.normal(scale=0.05,
                                                 size=(4,) + small_rig.cage_vertices.shape)
    vectors = rng.normal(size=small_rig.cage_vertices.shape)
    expected = np.einsum("fnij,nj->fni", rings.rotations(cages), vectors)
    np.testing.assert_allclose(rings.rotate(vectors, cages), expected, atol=1e-12)
    with pytest.raises(ValueError, match="cages must be"):
        rings.rotations(cages[0])


def matrices_with_singular_values(sigma, seed, reflect=False):
    """Random rotations U, V around diag(sigma) (its last entry negated if ``reflect``)."""
    u = Rotation.random(len(sigma), random_state=seed).as_matrix()
    v = Rotation.random(len(sigma), random_state=seed + 1).as_matrix()
    s = np.asarray(sigma, dtype=float) * np.where(reflect, [1, 1, -1], 1)
    return u @ (s[:, :, None] * v.transpose(0, 2, 1))


@pytest.mark.parametrize("sigma, reflect", [
    ([1e3, 1, 1], False), ([1e8, 1e4, 1], False),        # ill-conditioned
    ([2, 1.1, 1], True), ([1, 1, 0.9], True),            # reflections, closed form
    ([2, 1 + 1e-6, 1], True), ([1, 1, 1], True),         # ambiguous reflections: the SVD
    ([1, 1e-3, 0], False), ([1, 0, 0], False),           # rank 2 and rank 1
])
def test_closed_form_matches_the_svd_on_hard_matrices(sigma, reflect):
    a = matrices_with_singular_values(np.tile(sigma, (300, 1)), seed=4, reflect=reflect)
    got = nearest_rotations(a)
    np.testing.assert_allclose(got, svd_rotations(a), atol=1e-10)
    np.testing.assert_allclose(got @ got.transpose(0, 2, 1), np.broadcast_to(np.eye(3), a.shape),
                               atol=1e-12)


def test_many_matrices_in_blocks_and_zero_matrices():
    a = np.random.default_rng(5).normal(size=(3 * rotations._BLOCK + 17, 3, 3))
    a[[3, rotations._BLOCK + 1]] = 0.0
    got = nearest_rotations(a)
    np.testing.assert_allclose(got[[3, rotations._BLOCK + 1]], [np.eye(3), np.eye(3)])
    np.testing.assert_allclose(got, svd_rotations(a), atol=1e-10)


def test_covariances_follow_their_definition(small_rig):
    # Vertex k: sum over its edges of (c_j - c_k)(r_j - r_k)ᵀ plus the outer product of
    # its deformed and rest area-weighted normals, both scaled to its mean rest edge.
    rest, faces = small_rig.cage_vertices, small_rig.cage_faces
    rings = OneRings(rest, faces)
    cages = rest + np.random.default_rng(6).normal(scale=0.05, size=(2,) + rest.shape)

    def normals(c):
        face_n = np.cross(c[faces[:, 1]] - c[faces[:, 0]], c[faces[:, 2]] - c[faces[:, 0]])
        vert_n = np.zeros_like(c)
        for i in range(3):
            np.add.at(vert_n, faces[:, i], face_n)
        return vert_n / np.linalg.norm(vert_n, axis=1, keepdims=True)

    neighbours = [set() for _ in rest]
    for i, j in rings.edges:
        neighbours[i].add(j)
        neighbours[j].add(i)
    expected = np.empty((2, rest.shape[0], 3, 3))
    for f, c in enumerate(cages):
        nc, nr = normals(c), normals(rest)
        for k, ring in enumerate(neighbours):
            ring = sorted(ring)
            scale = np.mean(np.linalg.norm(rest[ring] - rest[k], axis=1))
            expected[f, k] = ((c[ring] - c[k]).T @ (rest[ring] - rest[k])
                              + scale ** 2 * np.outer(nc[k], nr[k]))
    np.testing.assert_allclose(rings.rotations(cages), svd_rotations(expected), atol=1e-10)


def test_rotate_frames_last_in_chunks_equals_one_pass(small_rig, monkeypatch):
    rest = small_rig.cage_vertices
    rings = OneRings(rest, small_rig.cage_faces)
    rng = np.random.default_rng(7)
    cages = rest + rng.normal(scale=0.05, size=(9,) + rest.shape)
    vectors = rng.normal(size=rest.shape)
    whole = rings.rotate(vectors, cages)
    # Chunks of two frames.
    monkeypatch.setattr(rotations, "_BLOCK", 2 * rest.shape[0])
    chunked = rings.rotate_frames_last(vectors, np.ascontiguousarray(cages.transpose(1, 2, 0)))
    np.testing.assert_allclose(chunked.transpose(2, 0, 1), whole, atol=1e-13)
    with pytest.raises(ValueError, match=r"cages must be \("):
        rings.rotate_frames_last(vectors, cages)
