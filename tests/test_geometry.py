import numpy as np

from cagetrack.geom.mesh import (
    bbox_diagonal,
    edge_lengths,
    is_closed_oriented,
    locate_in_tets,
    mesh_volume,
    tet_signed_volumes,
    unique_edges,
)

CUBE_V = np.array([[x, y, z] for x in (0.0, 1) for y in (0.0, 1) for z in (0.0, 1)])
CUBE_T = np.array([[0, 1, 3, 7], [0, 3, 2, 7], [0, 2, 6, 7], [0, 6, 4, 7], [0, 4, 5, 7],
                   [0, 5, 1, 7]])


def cube_surface():
    f = np.array([[0, 1, 3], [0, 3, 2], [4, 6, 7], [4, 7, 5], [0, 4, 5], [0, 5, 1],
                  [2, 3, 7], [2, 7, 6], [0, 2, 6], [0, 6, 4], [1, 5, 7], [1, 7, 3]])
    return CUBE_V, f


def test_volumes_and_edges():
    v, f = cube_surface()
    assert abs(mesh_volume(v, f) - 1.0) < 1e-14
    assert abs(mesh_volume(2 * v, f) - 8.0) < 1e-12
    assert unique_edges(f).shape == (18, 2)   # V - E + F = 8 - 18 + 12 = 2
    vol = tet_signed_volumes(CUBE_V, CUBE_T)
    np.testing.assert_allclose(np.abs(vol), 1 / 6)
    assert abs(bbox_diagonal(v) - np.sqrt(3)) < 1e-15
    # Each once, in the order of the unique sorted rows (the wireframe's drawing order).
    rng = np.random.default_rng(5)
    f = rng.integers(0, 40, size=(300, 3))
    np.testing.assert_array_equal(
        unique_edges(f), np.unique(np.sort(f[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2), axis=1),
                                   axis=0))


def test_locate_in_tets_reproduces_points():
    rng = np.random.default_rng(2)
    tets = CUBE_T.copy()
    neg = tet_signed_volumes(CUBE_V, tets) < 0
    tets[neg] = tets[neg][:, [0, 2, 1, 3]]
    q = rng.uniform(0, 1, size=(500, 3))
    tet, bary, outside = locate_in_tets(q, CUBE_V, tets, candidates=6)
    np.testing.assert_allclose(np.einsum("qc,qcd->qd", bary, CUBE_V[tets[tet]]), q, atol=1e-12)
    assert outside.max() == 0.0
    # Outside: the nearest tet's linear function is extrapolated, still reproducing the point.
    far = np.array([[1.3, 0.5, 0.5]])
    tet, bary, out = locate_in_tets(far, CUBE_V, tets, candidates=6)
    assert out[0] > 0.2
    np.testing.assert_allclose(bary.sum(axis=1), 1.0, atol=1e-14)
    np.testing.assert_allclose(np.einsum("qc,qcd->qd", bary, CUBE_V[tets[tet]]), far, atol=1e-12)


def test_locate_in_tets_finds_points_no_candidate_contains():
    # Delaunay tets of random points are uneven: the tet of the nearest centroid often
    # does not hold the point, and then every tet is tried.
    from scipy.spatial import Delaunay

    rng = np.random.default_rng(4)
    v = rng.uniform(0, 1, size=(60, 3))
    tets = Delaunay(v).simplices.astype(np.int64)
    neg = tet_signed_volumes(v, tets) < 0
    tets[neg] = tets[neg][:, [0, 2, 1, 3]]
    inside = rng.dirichlet(np.ones(4), size=2000)
    owner = rng.integers(0, tets.shape[0], size=2000)
    q = np.einsum("qc,qcd->qd", inside, v[tets[owner]])
    centroids = v[tets].mean(axis=1)
    nearest = np.argmin(((q[:, None] - centroids[None]) ** 2).sum(-1), axis=1)
    tet, bary, outside = locate_in_tets(q, v, tets, candidates=1)
    assert (tet != nearest).sum() > 100
    assert outside.max() == 0.0 and bary.min() >= 0.0
    np.testing.assert_allclose(np.einsum("qc,qcd->qd", bary, v[tets[tet]]), q, atol=1e-12)


def test_closed_oriented_surfaces():
    from cagetrack.coords.tetmesh import boundary_faces
    faces = boundary_faces(CUBE_T)              # the cube's 12 outward triangles
    assert is_closed_oriented(faces)
    assert is_closed_oriented(faces[:, ::-1])   # inside out is still consistent
    assert not is_closed_oriented(faces[1:])    # a hole
    flipped = faces.copy()
    flipped[0] = flipped[0, ::-1]               # one face against its neighbours
    assert not is_closed_oriented(flipped)
    assert not is_closed_oriented(np.vstack([faces, faces]))   # every edge used twice
    assert not is_closed_oriented(np.zeros((0, 3), int))


def test_edge_lengths_are_numpy_norms_bit_for_bit():
    # The cage's motion measures decide whether a pair parts or touches on these
    # lengths, so they must be numpy's norm's bits.
    rng = np.random.default_rng(3)
    points = rng.normal(size=(4, 500, 3)) * np.exp(rng.uniform(-8, 8, (4, 500, 3)))
    first, second = rng.integers(0, 500, (2, 2000))
    np.testing.assert_array_equal(
        edge_lengths(points, np.stack([first, second], axis=1)),
        np.linalg.norm(points[:, first] - points[:, second], axis=2))
    np.testing.assert_array_equal(
        edge_lengths(points[1], np.stack([first, second], axis=1)),
        np.linalg.norm(points[1][first] - points[1][second], axis=1))
