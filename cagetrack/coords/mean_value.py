"""Mean value coordinates of points inside a closed triangle cage (Ju, Schaefer, Warren 2005).

A closed-form alternative to harmonic coordinates: no tet mesh and no linear solve, with
partition of unity and linear precision exact, but weights may be negative where the
cage is concave. Same (m, n) layout as the harmonic weights, so the rig and fit do not
care which they get.
"""

from __future__ import annotations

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


def _chunk(x: np.ndarray, v: np.ndarray, f: np.ndarray) -> np.ndarray:
    q, n = x.shape[0], v.shape[0]
    # Per-component arrays: explicit dot and cross products on (q, k, 3) blocks are
    # several times faster than np.cross / np.linalg.det on stacked 3-vectors.
    d = [v[None, :, i] - x[:, None, i] for i in range(3)]          # 3 × (q, n)
    dist = np.sqrt(d[0] ** 2 + d[1] ** 2 + d[2] ** 2)
    at_vertex = dist < _EPS
    safe = np.where(at_vertex, 1.0, dist)
    u = [(di / safe)[:, f] for di in d]                              # 3 × (q, k, 3)
    df = dist[:, f]                                                  # (q, k, 3)
    nxt, prv = [1, 2, 0], [2, 0, 1]
    a, b = [ui[:, :, nxt] for ui in u], [ui[:, :, prv] for ui in u]
    cross = [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]
    # Angle at x subtended by the edge opposite each corner; atan2 stays accurate near
    # pi, where the paper's 2 arcsin(l / 2) loses half the digits (x on a face).
    theta = np.arctan2(np.sqrt(cross[0] ** 2 + cross[1] ** 2 + cross[2] ** 2),
                       a[0] * b[0] + a[1] * b[1] + a[2] * b[2])
    h = theta.sum(axis=2) / 2.0                                      # (q, k)
    sin_t = np.sin(theta)
    with np.errstate(divide="ignore", invalid="ignore"):
        c = (2.0 * np.sin(h)[..., None] * np.sin(h[..., None] - theta)
             / (sin_t[:, :, nxt] * sin_t[:, :, prv])) - 1.0
    # det[u1, u2, u3] = u1 . (u2 x u3), and u2 x u3 is the cross product at corner 0.
    det = u[0][:, :, 0] * cross[0][:, :, 0] + u[1][:, :, 0] * cross[1][:, :, 0] \
        + u[2][:, :, 0] * cross[2][:, :, 0]
    s = np.sign(det)[..., None] * np.sqrt(np.clip(1.0 - c * c, 0.0, None))
    on_face = np.pi - h < _EPS                                       # x inside the triangle
    planar = (np.abs(s) <= _EPS).any(axis=2) & ~on_face              # x in its plane, outside
    with np.errstate(divide="ignore", invalid="ignore"):
        w = ((theta - c[:, :, nxt] * theta[:, :, prv] - c[:, :, prv] * theta[:, :, nxt])
             / (df * sin_t[:, :, nxt] * s[:, :, prv]))
    w[planar | on_face] = 0.0
    w = np.nan_to_num(w, nan=0.0, posinf=0.0, neginf=0.0)
    corners_to_vertices = sp.csr_matrix((np.ones(f.size), (np.arange(f.size), f.ravel())),
                                        shape=(f.size, n))
    weights = np.asarray((corners_to_vertices.T @ w.reshape(q, -1).T).T)  # scatter, summed
    # Degenerate positions: on a cage face (barycentric there) or on a cage vertex.
    face_hit = on_face.any(axis=1)
    if face_hit.any():
        rows = np.flatnonzero(face_hit)
        tri = on_face[rows].argmax(axis=1)
        bary = sin_t[rows, tri] * df[rows, tri][:, prv] * df[rows, tri][:, nxt]
        weights[rows] = 0.0
        np.add.at(weights, (rows[:, None], f[tri]), bary)
    vertex_hit = at_vertex.any(axis=1)
    weights[vertex_hit] = at_vertex[vertex_hit].astype(float)
    return weights / weights.sum(axis=1, keepdims=True)
