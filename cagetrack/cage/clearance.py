"""Move a cage the least (in L1) that clears the model by a given distance.

A sequence of small linear programmes: every model vertex near the cage must end up
inside with the requested clearance (linearized against its nearest face), nearby
non-adjacent parts of the cage (vertex-face and edge-edge pairs) may not approach each
other, and each pass moves a vertex at most a fraction of its shortest edge. A step that
still makes the cage cross itself is halved for the vertices involved.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp
from scipy.optimize import linprog

from cagetrack.geom.distance import closest_weights, self_intersecting_faces, signed_distance
from cagetrack.geom.kdtree import KDTree

# Fit: aim a little beyond the clearance so it ends in a few passes, not asymptotically.
_OVERSHOOT = 1.2
# Per pass each coordinate of a cage vertex moves at most this fraction of its shortest
# edge: small steps keep the linearization valid and fans from folding over.
_TRUST = 0.3
# Two nearby parts of the cage may approach each other down to this fraction of the
# clearance, and parts already closer may not approach further: they never touch.
_GAP_KEEP = 0.5
# Model vertices closer than the target plus this many clearances are constrained.
_BAND = 1.0
# L1 cost of a unit of unmet clearance against a unit of displacement: constraints first.
_SLACK_COST = 1e3
_MAX_PASSES = 30
_HALVINGS = 6
_VERTEX_TOLERANCE = 0.1


def _unit_face_normals(cage_v, cage_f):
    """Outward unit normals of the cage faces, (k, 3)."""
    tri = cage_v[cage_f]
    normals = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    return normals / np.linalg.norm(normals, axis=1, keepdims=True)


def _shortest_edges(cage_v, cage_f):
    """Length of the shortest edge at each cage vertex, (n,)."""
    start, end = cage_f.ravel(), np.roll(cage_f, -1, axis=1).ravel()
    length = np.linalg.norm(cage_v[start] - cage_v[end], axis=1)
    shortest = np.full(cage_v.shape[0], np.inf)
    np.minimum.at(shortest, start, length)
    np.minimum.at(shortest, end, length)
    return shortest


def _remeasure(model, cage_v, cage_f, state, band):
    """Refresh, in place, the clearance of the model vertices that may be below ``band``.

    ``state`` is (bound, face, weights): per model vertex a lower bound of its signed
    clearance (+ inside; exact where just measured), its nearest cage face and the
    barycentric weights of the nearest point.
    """
    bound, face, weights = state
    check = np.flatnonzero(bound < band)
    bound[check], face[check], weights[check] = signed_distance(model[check], cage_v, cage_f)


def _enclosure_rows(n, cage_f, normals, clear, face, weights, target):
    """Linearized ``clearance after the step >= target`` for the given model vertices.

    Moving the corners of a model vertex's nearest face by d moves the nearest point by
    sum_i w_i d_i, which changes the clearance by n_f . sum_i w_i d_i. Returns the sparse
    (r, 3n) matrix A and (r,) vector b of ``A d >= b`` (d the flattened (n, 3) step of
    the n cage vertices).
    """
    rows = clear.size
    corners = cage_f[face]                                               # (r, 3)
    values = weights[:, :, None] * normals[face][:, None, :]             # (r, 3, 3)
    cols = 3 * corners[:, :, None] + np.arange(3)
    matrix = sp.csr_matrix((values.ravel(), (np.repeat(np.arange(rows), 9), cols.ravel())),
                           shape=(rows, 3 * n))
    return matrix, target - clear


def _vertex_face_contacts(cage_v, cage_f, radius):
    """Pairs of a cage vertex and a face it is not a corner of, closer than ``radius``.

    Returns (p, 4) int64 corners (the vertex, then the face's three), (p, 4) float64
    coefficients and (p, 3) float64 offsets ``sum_i coef_i x_i``, the vector from the
    face's nearest point to the vertex.
    """
    n, k = cage_v.shape[0], cage_f.shape[0]
    vertex, face = np.repeat(np.arange(n), k), np.tile(np.arange(k), n)
    apart = ~(cage_f[face] == vertex[:, None]).any(axis=1)
    vertex, face = vertex[apart], face[apart]
    a = cage_v[cage_f[face, 0]]
    v, w = closest_weights(cage_v[vertex] - a, cage_v[cage_f[face, 1]] - a,
                           cage_v[cage_f[face, 2]] - a)
    corners = np.concatenate([vertex[:, None], cage_f[face]], axis=1)
    coefs = np.stack([np.ones_like(v), v + w - 1.0, -v, -w], axis=1)
    return _near(corners, coefs, cage_v, radius)


def _edge_edge_contacts(cage_v, cage_f, radius):
    """Pairs of cage edges without a common vertex, closer than ``radius``.

    Closest points of two segments (Ericson, *Real-Time Collision Detection*, 5.1.9).
    Returns (p, 4) int64 corners (both ends of the first edge, then of the second),
    (p, 4) float64 coefficients and (p, 3) float64 offsets between the closest points.
    """
    edges = np.unique(np.sort(np.concatenate([cage_f[:, [0, 1]], cage_f[:, [1, 2]],
                                              cage_f[:, [2, 0]]]), axis=1), axis=0)
    # Segments closer than radius have midpoints closer than radius plus both half-lengths.
    reach = radius + np.linalg.norm(cage_v[edges[:, 0]] - cage_v[edges[:, 1]], axis=1).max()
    pairs = KDTree(cage_v[edges].mean(axis=1)).query_pairs(reach)
    pairs = pairs[np.lexsort((pairs[:, 1], pairs[:, 0]))]  # a fixed row order for the LP
    e1, e2 = edges[pairs[:, 0]], edges[pairs[:, 1]]
    apart = ~((e1[:, :, None] == e2[:, None, :]).any(axis=(1, 2)))
    e1, e2 = e1[apart], e2[apart]
    p1, p2 = cage_v[e1[:, 0]], cage_v[e2[:, 0]]
    d1, d2 = cage_v[e1[:, 1]] - p1, cage_v[e2[:, 1]] - p2
    r = p1 - p2
    a, e = np.einsum("pi,pi->p", d1, d1), np.einsum("pi,pi->p", d2, d2)
    b, c, f = (np.einsum("pi,pi->p", x, y) for x, y in ((d1, d2), (d1, r), (d2, r)))
    denom = a * e - b * b
    with np.errstate(divide="ignore", invalid="ignore"):
        s = np.where(denom > 1e-12 * a * e, np.clip((b * f - c * e) / denom, 0, 1), 0.0)
        t = (b * s + f) / e
        s = np.where(t < 0, np.clip(-c / a, 0, 1), np.where(t > 1, np.clip((b - c) / a, 0, 1), s))
    t = np.clip(t, 0, 1)
    corners = np.concatenate([e1, e2], axis=1)
    coefs = np.stack([1.0 - s, s, t - 1.0, -t], axis=1)
    return _near(corners, coefs, cage_v, radius)


def _near(corners, coefs, cage_v, radius):
    """The contacts whose offset ``sum_i coef_i x_i`` is shorter than ``radius`` (and > 0)."""
    offset = np.einsum("pi,pij->pj", coefs, cage_v[corners])
    gap = np.linalg.norm(offset, axis=1)
    keep = (gap < radius) & (gap > 0)
    return corners[keep], coefs[keep], offset[keep]


def _separation_rows(cage_v, cage_f, radius, floor):
    """Linearized ``gap after the step >= kept gap`` for nearby, non-adjacent cage parts.

    The contacts are vertex-face and edge-edge pairs closer than ``radius`` (together they
    are every way two triangles can come to cross). Moving the corners by d changes the
    gap, the length of the offset between the two nearest points, by
    u . sum_i coef_i d_i with u the unit offset. After the step the gap must be at least
    ``min(gap, _GAP_KEEP * floor)``. Returns sparse (p, 3n) A and (p,) b of ``A d >= b``.
    """
    n = cage_v.shape[0]
    corners, coefs, offset = (np.concatenate(parts) for parts in zip(
        _vertex_face_contacts(cage_v, cage_f, radius),
        _edge_edge_contacts(cage_v, cage_f, radius)))
    gap = np.linalg.norm(offset, axis=1)
    values = coefs[:, :, None] * (offset / gap[:, None])[:, None, :]     # (p, 4, 3)
    cols = 3 * corners[:, :, None] + np.arange(3)
    matrix = sp.csr_matrix((values.ravel(), (np.repeat(np.arange(gap.size), 12),
                                             cols.ravel())), shape=(gap.size, 3 * n))
    return matrix, np.minimum(gap, _GAP_KEEP * floor) - gap


def _lp_step(cage_v, cage_f, clear, face, weights, trust, target, clearance):
    """The least L1 step (n, 3), each coordinate within ``trust``, meeting the constraints.

    ``target`` is the (r,) clearance aimed at for each row; ``clearance`` sets the gap
    nearby cage parts keep.

    Unmeetable clearance rows are relaxed with slack at a high cost, so the programme is
    always feasible (the zero step meets every separation row) and still makes progress.
    """
    n = cage_v.shape[0]
    enc_a, enc_b = _enclosure_rows(n, cage_f, _unit_face_normals(cage_v, cage_f), clear,
                                   face, weights, target)
    sep_a, sep_b = _separation_rows(cage_v, cage_f, 2.0 * np.sqrt(3.0) * trust.max(),
                                    clearance)
    rows, pairs = enc_b.size, sep_b.size
    eye = sp.identity(3 * n, format="csr")
    # Variables: step d (3n), its magnitude e >= |d| (3n), slack s (rows); "A x <= b" form.
    a_ub = sp.vstack([
        sp.hstack([-enc_a, sp.csr_matrix((rows, 3 * n)), -sp.identity(rows)]),
        sp.hstack([-sep_a, sp.csr_matrix((pairs, 3 * n + rows))]),
        sp.hstack([eye, -eye, sp.csr_matrix((3 * n, rows))]),
        sp.hstack([-eye, -eye, sp.csr_matrix((3 * n, rows))]),
    ], format="csc")
    b_ub = np.concatenate([-enc_b, -sep_b, np.zeros(6 * n)])
    cost = np.concatenate([np.zeros(3 * n), np.ones(3 * n), np.full(rows, _SLACK_COST)])
    limit = np.repeat(trust, 3)
    bounds = np.column_stack([np.concatenate([-limit, np.zeros(3 * n + rows)]),
                              np.concatenate([limit, np.full(3 * n + rows, np.inf)])])
    result = linprog(cost, A_ub=a_ub, b_ub=b_ub, bounds=bounds, method="highs")
    if result.status != 0:
        raise RuntimeError(f"cage fit: linear programme failed ({result.message})")
    return result.x[:3 * n].reshape(n, 3)


def _guarded(cage_v, cage_f, step):
    """The step, halved for the vertices of faces it makes cross (finally dropped there).

    Returns the (n, 3) safe step and an (n,) bool mask of the vertices it was cut for.
    """
    step = step.copy()
    cut = np.zeros(cage_v.shape[0], dtype=bool)
    for _ in range(_HALVINGS):
        crossing = self_intersecting_faces(cage_v + step, cage_f)
        if not crossing.any():
            return step, cut
        hit = np.unique(cage_f[crossing])
        step[hit] *= 0.5
        cut[hit] = True
    step[hit] = 0.0
    if self_intersecting_faces(cage_v + step, cage_f).any():
        return np.zeros_like(step), np.ones_like(cut)
    return step, cut


def _fit_clearance(cage_v, cage_f, model, clearance, spacing=None):
    """Move cage vertices until every model vertex is inside with its clearance.

    ``clearance`` is a float or an (m,) array, one per model vertex (model units);
    ``spacing`` the clearance that sets how close nearby cage parts may come (default:
    the least clearance; :func:`~cagetrack.cage.build.build_cage` passes its default
    clearance, since cage sheets much closer than that are more than fTetWild's envelope
    can keep apart).

    Returns
    -------
    (n, 3) float64 array
        Moved cage vertices (faces unchanged).

    Raises
    ------
    RuntimeError
        If the simplified cage crosses itself, or the fit stops moving or runs out of
        passes before all model vertices clear.
    """
    if self_intersecting_faces(cage_v, cage_f).any():
        raise RuntimeError("the simplified wrap crosses itself")
    cage_v = cage_v.copy()
    clearance = np.broadcast_to(np.asarray(clearance, dtype=np.float64), model.shape[:1])
    least = float(clearance.min())
    spacing = least if spacing is None else float(spacing)
    trust = _TRUST * _shortest_edges(cage_v, cage_f)
    target = _OVERSHOOT * clearance
    # Model vertices within this band get a constraint (and an exact measurement). One
    # far outside it may still be pushed below the clearance by a long step; its bound
    # then drops into the band and the next pass takes care of it. The loop ends only when
    # every bound, a true lower bound, clears, so the band only trades passes for time.
    band = target + _BAND * clearance
    state = (np.full(model.shape[0], -np.inf), np.zeros(model.shape[0], dtype=np.int64),
             np.zeros((model.shape[0], 3)))
    closest = -np.inf
    for _ in range(_MAX_PASSES):
        _remeasure(model, cage_v, cage_f, state, band)
        bound, face, weights = state
        short = bound - clearance                  # < 0: closer than its clearance
        if short.min() >= 0:
            return cage_v
        if short.min() <= closest:
            # No progress since the best pass: the linearization flips between nearby
            # faces (a 2-cycle in a swung pose). Smaller steps where it is still too close.
            trust[np.unique(cage_f[face[short < 0]])] *= 0.5
        closest = max(closest, float(short.min()))
        rows = np.flatnonzero(bound < band)
        step, cut = _guarded(cage_v, cage_f, _lp_step(cage_v, cage_f, bound[rows], face[rows],
                                                      weights[rows], trust, target[rows],
                                                      spacing))
        # Where the plan had to be cut, plan smaller steps from now on, so the next
        # programme routes the clearance through other vertices instead of repeating it.
        trust[cut] *= 0.5
        moved = float(np.linalg.norm(step, axis=1).max())
        if moved <= 1e-3 * least:
            raise RuntimeError(f"cage fit is stuck with {int((short < 0).sum())} model "
                               f"vertices closer than their clearance (closest "
                               f"{bound[np.argmin(short)]:.4g}, wanted "
                               f"{clearance[np.argmin(short)]:.4g})")
        cage_v += step
        bound -= moved
    raise RuntimeError(f"cage fit did not clear all model vertices in {_MAX_PASSES} passes")
