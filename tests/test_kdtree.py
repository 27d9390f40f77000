"""The k-d tree entry point against brute force on random points."""

import numpy as np
import pytest
from scipy.spatial import cKDTree

from cagetrack.geom.kdtree import KDTree


@pytest.fixture
def cloud():
    rng = np.random.default_rng(3)
    return rng.normal(size=(400, 3)), rng.normal(size=(60, 3))


def brute(points, queries):
    return np.linalg.norm(queries[:, None] - points[None], axis=2)       # (q, n)


@pytest.mark.parametrize("fast", [False, True])
@pytest.mark.parametrize("k", [1, 5])
def test_query_gives_the_k_nearest_in_order(cloud, k, fast):
    points, queries = cloud
    dist, index = KDTree(points, fast=fast).query(queries, k=k)
    full = brute(points, queries)
    expect = np.argsort(full, axis=1)[:, :k]
    assert index.dtype == np.intp
    np.testing.assert_array_equal(index.reshape(-1, k), expect)   # no ties in random data
    np.testing.assert_allclose(dist.reshape(-1, k),
                               np.take_along_axis(full, expect, axis=1), rtol=1e-12)


def test_equidistant_neighbours_are_scipys_unless_fast():
    # A grid: most queries at grid centres have 8 neighbours at the same distance. The
    # default keeps scipy's choice among them (what the library's results were made
    # with); fast may choose others, at the same distances.
    axis = np.arange(6.0)
    grid = np.stack(np.meshgrid(axis, axis, axis, indexing="ij"), -1).reshape(-1, 3)
    centres = grid[:50] + 0.5
    expect = cKDTree(grid).query(centres, k=3)
    got = KDTree(grid).query(centres, k=3)
    np.testing.assert_array_equal(got[1], expect[1])
    np.testing.assert_array_equal(got[0], expect[0])
    np.testing.assert_allclose(KDTree(grid, fast=True).query(centres, k=3)[0], expect[0],
                               rtol=1e-15)


def test_float32_tree_and_upper_bound(cloud):
    points, queries = cloud
    tree = KDTree(points, float32=True)
    assert tree.points.dtype == np.float32 and tree.fast and tree.n == len(points)
    bound = 0.2
    dist, index = tree.query(queries, distance_upper_bound=bound)
    assert dist.dtype == np.float32
    full = brute(points.astype(np.float32).astype(np.float64), queries)
    near = full.min(axis=1)
    far = near > bound * (1 + 1e-6)          # float32 distances: seven digits
    assert far.any() and (~far).any()
    assert np.isinf(dist[far]).all() and (index[far] == len(points)).all()
    np.testing.assert_array_equal(index[~far], full.argmin(axis=1)[~far])


def test_pairs_and_ball_match_brute_force(cloud):
    points, _ = cloud
    tree = KDTree(points)
    full = brute(points, points)
    r = 0.3
    i, j = np.nonzero(np.triu(full <= r, k=1))
    pairs = tree.query_pairs(r)
    assert pairs.shape[1] == 2 and (pairs[:, 0] < pairs[:, 1]).all()
    assert set(map(tuple, pairs.tolist())) == set(zip(i.tolist(), j.tolist()))
    ball = tree.query_ball_point(points[7], 0.5)
    np.testing.assert_array_equal(np.sort(ball), np.flatnonzero(full[7] <= 0.5))


def test_leaf_order_is_a_permutation_that_keeps_neighbours_together(cloud):
    points, _ = cloud
    order = KDTree(points).leaf_order
    np.testing.assert_array_equal(np.sort(order), np.arange(len(points)))
    step = np.linalg.norm(np.diff(points[order], axis=0), axis=1).mean()
    shuffled = np.linalg.norm(np.diff(points, axis=0), axis=1).mean()
    assert step < 0.8 * shuffled          # leaves are compact: well below random steps


def test_empty_or_flat_points_are_refused():
    with pytest.raises(ValueError, match="non-empty"):
        KDTree(np.empty((0, 3)))
    with pytest.raises(ValueError, match="non-empty"):
        KDTree(np.zeros(3))
