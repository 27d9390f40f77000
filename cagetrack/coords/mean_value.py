"""Mean value coordinates of points inside a closed triangle cage (Ju, Schaefer, Warren 2005).

A closed-form alternative to harmonic coordinates: no tet mesh and no linear solve, with
partition of unity and linear precision exact, but weights may be negative where the
cage is concave. Same (m, n) layout as the harmonic weights, so the rig and fit do not
care which they get.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

# Below this, a point is taken to lie on a face's plane (skip the face) or on the face.
_EPS = 1e-10


def mean_value_coordinates(points: np.ndarray, cage_vertices: np.ndarray,
                           cage_faces: np.ndarray, *, chunk: int = 1024) -> np.ndarray:
    """Mean value coordinates of points with respect to a closed, outward cage.

    Parameters
    ----------
    points : (m, 3) float array, scene units
        Points strictly inside the cage (on the surface they get the face's barycentric
        coordinates).
    cage_vertices : (n, 3) float array, scene units
    cage_faces : (k, 3) int array
        Closed, consistently oriented triangles.
    chunk : int, keyword-only
        Points per batch; memory is about ``chunk * k * 300`` bytes.

    Returns
    -------
    (m, n) float64; rows sum to one.
    """
    x = np.asarray(points, dtype=np.float64)
    v = np.asarray(cage_vertices, dtype=np.float64)
    f = np.asarray(cage_faces, dtype=np.int64)
    if x.ndim != 2 or x.shape[1] != 3:
        raise ValueError(f"points must be (m, 3), got {x.shape}")
    if f.ndim != 2 or f.shape[1] != 3:
        raise ValueError(f"cage_faces must be (k, 3), got {f.shape}")
    out = np.zeros((x.shape[0], v.shape[0]))
    for s in range(0, x.shape[0], chunk):
        out[s:s + chunk] = _chunk(x[s:s + chunk], v, f)
    return out


@dataclass(frozen=True)
class FaceTerms:
    """One evaluation of the mean value formulas, per point, face and corner.

    Every array is (q, k, 3) float64 (point, face, corner) unless said otherwise; the
    lists hold the x, y, z components. Kept whole because the reverse-mode gradient of
    :mod:`cagetrack.cage.refine` runs back through them.
    """

    length: np.ndarray            # distance from the point to the corner, model units
    u: list                       # unit vectors from the point to the corners
    a: list                       # u at the next corner
    b: list                       # u at the previous corner
    cross: list                   # a x b
    sin_edge: np.ndarray          # |a x b|
    cos_edge: np.ndarray          # a . b
    theta: np.ndarray             # angle at the point subtended by the opposite edge
    half: np.ndarray              # (q, k, 1): half the sum of the face's three thetas
    sin_half: np.ndarray          # (q, k, 1): sin(half)
    sin_rest: np.ndarray          # sin(half - theta)
    sin_t: np.ndarray             # sin(theta)
    sin_pair: np.ndarray          # sin_t at the next corner times sin_t at the previous
    c: np.ndarray
    sign: np.ndarray              # (q, k, 1): side of the face's plane the point is on
    root: np.ndarray              # sqrt(1 - c^2)
    s: np.ndarray                 # sign * root
    denominator: np.ndarray       # of w
    w: np.ndarray                 # the face's unnormalized weight of each corner
    skip: np.ndarray              # (q, k, 1) bool: point in the face's plane (w is 0)


NXT, PRV = [1, 2, 0], [2, 0, 1]   # corner i's neighbours: the one after it, the one before


def cross3(a: list, b: list) -> list:
    """a x b of two vectors given as lists of their x, y, z component arrays."""
    return [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]


def face_terms(x: np.ndarray, tri: np.ndarray) -> FaceTerms:
    """Each triangle's unnormalized mean value weights of its corners, for each point.

    Parameters
    ----------
    x : (q, 3) float64 array, model units
    tri : (k, 3, 3) float64 array (face, corner, axis)
        Triangles, counter-clockwise seen from outside the cage.

    Returns
    -------
    FaceTerms; ``w`` summed onto the cage vertices and normalized are the coordinates.
    Points on a face or a corner give non-finite or meaningless entries there (the
    caller handles them).
    """
    nxt, prv = NXT, PRV
    # Per-component arrays: explicit dot and cross products on (q, k, 3) blocks are
    # several times faster than np.cross / np.linalg.det on stacked 3-vectors.
    d = [tri[None, :, :, i] - x[:, None, None, i] for i in range(3)]
    length = np.sqrt(d[0] ** 2 + d[1] ** 2 + d[2] ** 2)
    with np.errstate(divide="ignore", invalid="ignore"):
        u = [di / length for di in d]
        a, b = [ui[:, :, nxt] for ui in u], [ui[:, :, prv] for ui in u]
        cross = cross3(a, b)
        sin_edge = np.sqrt(cross[0] ** 2 + cross[1] ** 2 + cross[2] ** 2)
        cos_edge = a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
        # atan2 stays accurate near pi, where the paper's 2 arcsin(l / 2) loses half the
        # digits (x on a face).
        theta = np.arctan2(sin_edge, cos_edge)
        # Sums over the three corners written out: the same additions as sum(axis=2) in
        # the same order, without its slow reduction over a length-3 axis.
        half = (theta[:, :, :1] + theta[:, :, 1:2] + theta[:, :, 2:]) / 2.0
        sin_half, sin_rest, sin_t = np.sin(half), np.sin(half - theta), np.sin(theta)
        sin_pair = sin_t[:, :, nxt] * sin_t[:, :, prv]
        c = 2.0 * sin_half * sin_rest / sin_pair - 1.0
        # det[u1, u2, u3] = u1 . (u2 x u3), and u2 x u3 is the cross product at corner 0.
        det = u[0][:, :, 0] * cross[0][:, :, 0] + u[1][:, :, 0] * cross[1][:, :, 0] \
            + u[2][:, :, 0] * cross[2][:, :, 0]
        sign = np.sign(det)[..., None]
        root = np.sqrt(np.clip(1.0 - c * c, 0.0, None))
        s = sign * root
        denominator = length * sin_t[:, :, nxt] * s[:, :, prv]
        w = (theta - c[:, :, nxt] * theta[:, :, prv] - c[:, :, prv] * theta[:, :, nxt]) \
            / denominator
    flat = np.abs(s) <= _EPS
    bad = ~np.isfinite(w)
    skip = flat[:, :, :1] | flat[:, :, 1:2] | flat[:, :, 2:] \
        | bad[:, :, :1] | bad[:, :, 1:2] | bad[:, :, 2:]
    np.copyto(w, 0.0, where=skip)
    return FaceTerms(length, u, a, b, cross, sin_edge, cos_edge, theta, half, sin_half,
                     sin_rest, sin_t, sin_pair, c, sign, root, s, denominator, w, skip)


def _chunk(x: np.ndarray, v: np.ndarray, f: np.ndarray) -> np.ndarray:
    q, n = x.shape[0], v.shape[0]
    t = face_terms(x, v[f])
    on_face = np.pi - t.half[..., 0] < _EPS                           # x inside the triangle
    at_corner = t.length < _EPS
    corners_to_vertices = sp.csr_matrix((np.ones(f.size), (np.arange(f.size), f.ravel())),
                                        shape=(f.size, n))
    weights = np.asarray((corners_to_vertices.T @ t.w.reshape(q, -1).T).T)  # scatter, summed
    # Degenerate positions: on a cage face (barycentric there) or on a cage vertex.
    face_hit = on_face.any(axis=1)
    if face_hit.any():
        rows = np.flatnonzero(face_hit)
        tri = on_face[rows].argmax(axis=1)
        length = t.length[rows, tri]
        bary = t.sin_t[rows, tri] * length[:, PRV] * length[:, NXT]
        weights[rows] = 0.0
        np.add.at(weights, (rows[:, None], f[tri]), bary)
    vertex_hit = np.flatnonzero(at_corner.any(axis=(1, 2)))
    if vertex_hit.size:
        corner = at_corner[vertex_hit].reshape(vertex_hit.size, -1).argmax(axis=1)
        weights[vertex_hit] = 0.0
        weights[vertex_hit, f.ravel()[corner]] = 1.0
    return weights / weights.sum(axis=1, keepdims=True)
