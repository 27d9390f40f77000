import numpy as np

from cagetrack.geom.laplacian import cotangent_laplacian


def regular_tetrahedron():
    v = np.array([[1.0, 1, 1], [1, -1, -1], [-1, 1, -1], [-1, -1, 1]])
    f = np.array([[0, 1, 2], [0, 3, 1], [0, 2, 3], [1, 3, 2]])
    return v, f


def test_regular_tetrahedron_hand_values():
    # Every edge has two opposite angles of 60 degrees: w = (cot 60 + cot 60) / 2 = 1/sqrt(3).
    v, f = regular_tetrahedron()
    lap = cotangent_laplacian(v, f).toarray()
    w = 1 / np.sqrt(3)
    expected = np.full((4, 4), -w) + np.eye(4) * 4 * w
    np.testing.assert_allclose(lap, expected, atol=1e-14)


def test_symmetric_rows_sum_to_zero_scale_covariant():
    rng = np.random.default_rng(1)
    v, f = regular_tetrahedron()
    v = v + rng.normal(scale=0.2, size=v.shape)
    lap = cotangent_laplacian(v, f)
    np.testing.assert_allclose((lap - lap.T).toarray(), 0, atol=1e-14)
    np.testing.assert_allclose(lap.sum(axis=1), 0, atol=1e-14)
    # Cotangents are scale-free, so delta = L v scales with v.
    np.testing.assert_allclose(cotangent_laplacian(3 * v, f).toarray(), lap.toarray(), atol=1e-12)
