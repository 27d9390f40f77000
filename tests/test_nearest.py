"""The nearest-neighbour cache of the tracker's iterations (cagetrack.track.nearest)."""

import numpy as np
import pytest
from cagetrack.geom import KDTree

from cagetrack.track.nearest import NearestCache


@pytest.fixture
def cloud():
    rng = np.random.default_rng(3)
    data = rng.uniform(-1.0, 1.0, (2000, 3))
    queries = rng.uniform(-1.0, 1.0, (300, 3))
    return data, queries, rng


def test_without_tolerance_every_query_is_exact(cloud):
    data, queries, rng = cloud
    tree = KDTree(data, fast=True)
    cache = NearestCache(tree, 500)
    slots = rng.choice(500, len(queries), replace=False)
    for step in range(3):
        moved = queries + 1e-3 * step
        np.testing.assert_array_equal(cache.query(slots, moved, moved), tree.query(moved)[1])


def test_a_slot_keeps_its_neighbour_until_its_sample_moved_past_tol(cloud):
    data, queries, rng = cloud
    tree = KDTree(data, fast=True)
    tol = 0.05
    cache = NearestCache(tree, len(queries), tol=tol)
    slots = np.arange(len(queries))
    first = cache.query(slots, queries, queries)
    # Half the samples move by 0.9 tol, the other half by 1.1 tol, each in a random
    # direction: the first keep their neighbours, the others are found again.
    direction = rng.standard_normal(queries.shape)
    direction /= np.linalg.norm(direction, axis=1, keepdims=True)
    far = np.arange(len(queries)) % 2 == 1
    moved = queries + np.where(far, 1.1, 0.9)[:, None] * tol * direction
    again = cache.query(slots, moved, moved)
    np.testing.assert_array_equal(again[~far], first[~far])
    np.testing.assert_array_equal(again[far], tree.query(moved[far])[1])
    # A kept neighbour is at most 2 tol further than the nearest.
    kept = np.linalg.norm(data[again] - moved, axis=1)
    nearest = tree.query(moved)[0]
    assert np.all(kept <= nearest + 2 * tol + 1e-12)
    assert np.any(kept > nearest)             # some neighbour was kept, not the nearest


def test_movement_adds_up_from_where_the_neighbour_was_found(cloud):
    data, queries, _ = cloud
    tree = KDTree(data, fast=True)
    cache = NearestCache(tree, 1, tol=0.1)
    at = queries[:1]
    first = cache.query(np.array([0]), at, at)
    # Three steps of 0.04: the third passes 0.1 from the first position.
    for step, fresh in ((1, False), (2, False), (3, True)):
        moved = at + [[0.04 * step, 0.0, 0.0]]
        got = cache.query(np.array([0]), moved, moved)
        if fresh:
            np.testing.assert_array_equal(got, tree.query(moved)[1])
        else:
            np.testing.assert_array_equal(got, first)


def test_queries_and_positions_may_differ(cloud):
    """The queries may live in another space (a camera's image) than the positions."""
    data, _, rng = cloud
    tree = KDTree(data[:, :2], fast=True)
    cache = NearestCache(tree, 4, tol=0.01)
    positions = rng.uniform(size=(4, 3))
    image = rng.uniform(-1.0, 1.0, (4, 2))
    first = cache.query(np.arange(4), image, positions)
    np.testing.assert_array_equal(first, tree.query(image)[1])
    # The image points jump but the samples do not move: the neighbours are kept.
    np.testing.assert_array_equal(cache.query(np.arange(4), -image, positions), first)


def test_negative_tolerance_is_refused(cloud):
    with pytest.raises(ValueError, match="tol"):
        NearestCache(KDTree(cloud[0], fast=True), 3, tol=-1.0)
