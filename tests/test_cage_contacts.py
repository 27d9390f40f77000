"""Tests for cagetrack.cage.contacts: where a surface comes close to itself between parts
far apart along it, and the gap the surfaces leave there."""

import numpy as np

from cagetrack.cage.contacts import nearest_across, surface_contacts
from cagetrack.synth.figures import arm_at_side, capsule, torus


def grid(n, cell, height, shift, up):
    """An n x n square grid of triangles in the plane y = height, shifted in x and z."""
    x, z = np.meshgrid(np.arange(n) * cell + shift, np.arange(n) * cell + shift, indexing="ij")
    v = np.stack([x.ravel(), np.full(n * n, height), z.ravel()], axis=1)
    i, j = np.meshgrid(np.arange(n - 1), np.arange(n - 1), indexing="ij")
    a = (i * n + j).ravel()
    f = np.concatenate([np.stack([a, a + 1, a + n], 1), np.stack([a + 1, a + n + 1, a + n], 1)])
    return v, (f if up else f[:, ::-1])


def test_the_forearm_hanging_beside_the_torso_is_found():
    gap = 0.004
    v, f = arm_at_side(gap=gap)
    diag = np.linalg.norm(np.ptp(v, axis=0))
    pairs, gaps = surface_contacts(v, f, 0.02 * diag)
    assert len(pairs) > 100
    np.testing.assert_allclose(gaps, np.linalg.norm(v[pairs[:, 0]] - v[pairs[:, 1]], axis=1))
    assert (gaps <= 0.02 * diag).all() and (pairs[:, 0] < pairs[:, 1]).all()
    # Every pair has one end on the torso (radius 0.15 about the y axis) and one off it,
    # level with the forearm (y 0.3 to 0.625, its capped end reaching 0.255); the
    # figure's gap is the least: its closest vertex is on the torso's axis plane.
    on_torso = np.abs(np.hypot(v[:, 0], v[:, 2]) - 0.15) < 1e-9
    assert (on_torso[pairs].sum(axis=1) == 1).all()
    assert v[pairs, 1].min() > 0.25 and v[pairs, 1].max() < 0.7
    np.testing.assert_allclose(gaps.min(), gap * diag, rtol=1e-6)


def test_no_contacts_on_convex_or_thin_parts():
    # Everything on a capsule or a torus is near along the surface; the opposite sides
    # of a thin plate are far along it, but the space between them is inside.
    for v, f in (capsule(), torus()):
        assert len(surface_contacts(v, f, 0.05)[0]) == 0
    top, bottom = grid(30, 0.02, 0.01, 0.0, True), grid(30, 0.02, 0.0, 0.0, False)
    plate_v = np.vstack([top[0], bottom[0]])
    plate_f = np.vstack([top[1], bottom[1] + len(top[0])])
    assert len(surface_contacts(plate_v, plate_f, 0.05)[0]) == 0
    # The same two sheets facing each other across the outside: every vertex has a partner.
    facing_f = np.vstack([top[1][:, ::-1], bottom[1][:, ::-1] + len(top[0])])
    pairs, _ = surface_contacts(plate_v, facing_f, 0.05)
    assert np.unique(pairs).size == len(plate_v)


def test_nearest_across_is_the_gap_between_the_surfaces():
    # Two parallel grids 5 mm apart, one shifted by half a 2 cm cell: vertex to vertex
    # they are sqrt(5^2 + 10^2 + 10^2) = 15 mm apart at the least, surface to surface 5 mm.
    low, high = grid(12, 0.02, 0.0, 0.0, True), grid(12, 0.02, 0.005, 0.01, False)
    v = np.vstack([low[0], high[0]])
    f = np.vstack([low[1], high[1] + len(low[0])])
    pairs, gaps = surface_contacts(v, f, 0.03)
    assert gaps.min() > 0.0149
    across, nearest = nearest_across(v, f, pairs)
    inner = np.isfinite(across) & (np.abs(v[:, [0, 2]] - 0.11).max(axis=1) < 0.09)
    assert inner.sum() > 120                      # both grids but their outer rows
    np.testing.assert_allclose(across[inner], 0.005, atol=1e-12)
    np.testing.assert_allclose(nearest[inner][:, 1], 0.005 - v[inner, 1], atol=1e-12)
    np.testing.assert_allclose(nearest[inner][:, [0, 2]], v[inner][:, [0, 2]], atol=1e-12)
    # A vertex in no pair keeps an infinite gap and itself as the nearest point.
    far = nearest_across(v, f, pairs[:0])
    assert np.isinf(far[0]).all() and np.array_equal(far[1], v)
