"""Distances and inside tests against a triangle surface.

The generalized winding number (inside test of any surface), the closest point on a
triangle as barycentric weights, the unsigned and the signed distance to a surface
(angle-weighted pseudo-normals: exact sign for closed 2-manifolds) and the per-face
self-intersection test. Vectorized over point x face pairs in cache-sized chunks.
"""

from __future__ import annotations

import numpy as np
import pymeshlab

# Point x face pairs evaluated at once: keeps the (chunk, faces) temporaries cache-sized.
_PAIR_BUDGET = 1 << 14
# A face is degenerate below this area, relative to the squared bounding-box diagonal.
_AREA_TOL = 1e-12


def _as_points(points: np.ndarray, name: str) -> np.ndarray:
    points = np.asarray(points, dtype=np.float64)
    if points.ndim != 2 or points.shape[1] != 3:
        raise ValueError(f"{name} must be (n, 3), got {points.shape}")
    return points


def _as_faces(faces: np.ndarray) -> np.ndarray:
    faces = np.asarray(faces, dtype=np.int64)
    if faces.ndim != 2 or faces.shape[1] != 3:
        raise ValueError(f"faces must be (f, 3), got {faces.shape}")
    return faces


def _corners(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """(3 corners, 3 coordinates, f) array, so per-pair maths runs on contiguous (c, f) rows."""
    return np.ascontiguousarray(vertices[faces].transpose(1, 2, 0))


def _chunks(n_points: int, n_faces: int):
    step = max(1, _PAIR_BUDGET // max(n_faces, 1))
    return (slice(i, i + step) for i in range(0, n_points, step))


def _dot(u, v):
    return u[0] * v[0] + u[1] * v[1] + u[2] * v[2]


def winding_number(points: np.ndarray, vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """Generalized winding number of a triangle surface at query points.

    Sum of the signed solid angles of the faces seen from each point (Van Oosterom &
    Strackee 1983), divided by 4 pi. For a closed, outward-oriented surface it is 1 inside,
    0 outside and 1/2 on the surface; evaluated in chunks so memory stays bounded.

    Parameters
    ----------
    points : (m, 3) float array
        Query positions, same units as ``vertices``.
    vertices : (n, 3) float array
        Surface vertex positions.
    faces : (f, 3) int array
        Zero-based triangle indices, counter-clockwise seen from outside.

    Returns
    -------
    (m,) float64 array
        Winding number of each point (dimensionless).
    """
    points = _as_points(points, "points")
    corners = _corners(_as_points(vertices, "vertices"), _as_faces(faces))
    out = np.empty(points.shape[0])
    for rows in _chunks(points.shape[0], corners.shape[2]):
        p = points[rows].T[:, :, None]
        a, b, c = (corners[k][:, None, :] - p for k in range(3))  # each (3, chunk, f)
        la, lb, lc = (np.sqrt(_dot(x, x)) for x in (a, b, c))
        det = (a[0] * (b[1] * c[2] - b[2] * c[1]) + a[1] * (b[2] * c[0] - b[0] * c[2])
               + a[2] * (b[0] * c[1] - b[1] * c[0]))
        den = la * lb * lc + _dot(a, b) * lc + _dot(b, c) * la + _dot(c, a) * lb
        out[rows] = np.arctan2(det, den).sum(axis=1) / (2 * np.pi)  # Omega = 2 atan2(det, den)
    return out


def closest_weights(ap: np.ndarray, ab: np.ndarray,
                    ac: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Weights (v, w) of b and c in the point of triangle abc closest to p, pairwise.

    Voronoi-region classification (Ericson, *Real-Time Collision Detection*, 5.1.5); the
    closest point is ``a + v (b - a) + w (c - a)``.

    Parameters
    ----------
    ap, ab, ac : (k, 3) float arrays
        ``p - a``, ``b - a`` and ``c - a`` for k (point, non-degenerate triangle) pairs.

    Returns
    -------
    v, w : (k,) float64 arrays
        Barycentric weights of b and c (that of a is ``1 - v - w``), all in [0, 1].
    """
    d1, d2 = np.einsum("ki,ki->k", ab, ap), np.einsum("ki,ki->k", ac, ap)
    ab_ab, ab_ac, ac_ac = (np.einsum("ki,ki->k", x, y) for x, y in ((ab, ab), (ab, ac), (ac, ac)))
    # Same dot products from b and c, since bp = ap - ab and cp = ap - ac.
    d3, d4 = d1 - ab_ab, d2 - ab_ac
    d5, d6 = d1 - ab_ac, d2 - ac_ac
    va, vb, vc = d3 * d6 - d5 * d4, d5 * d2 - d1 * d6, d1 * d4 - d3 * d2
    regions = [
        (d1 <= 0) & (d2 <= 0),                               # vertex a
        (d3 >= 0) & (d4 <= d3),                              # vertex b
        (d6 >= 0) & (d5 <= d6),                              # vertex c
        (vc <= 0) & (d1 >= 0) & (d3 <= 0),                   # edge ab
        (vb <= 0) & (d2 >= 0) & (d6 <= 0),                   # edge ac
        (va <= 0) & (d4 - d3 >= 0) & (d5 - d6 >= 0),         # edge bc
    ]
    with np.errstate(divide="ignore", invalid="ignore"):
        t_bc = (d4 - d3) / ((d4 - d3) + (d5 - d6))
        inv = 1.0 / (va + vb + vc)
        v = np.select(regions, [0, 1, 0, d1 / (d1 - d3), 0, 1 - t_bc], vb * inv)
        w = np.select(regions, [0, 0, 1, 0, d2 / (d2 - d6), t_bc], vc * inv)
    return v, w


def surface_distance(points: np.ndarray, vertices: np.ndarray,
                     faces: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Unsigned distance from points to a triangle surface, with the closest point.

    The nearest face is found from squared distances expanded into dot products, vectorized
    over (points x faces) in chunks; the distance to that face is then recomputed directly,
    so it is accurate even for points on the surface.

    Parameters
    ----------
    points : (m, 3) float array
        Query positions, same units as ``vertices``.
    vertices : (n, 3) float array
        Surface vertex positions.
    faces : (f, 3) int array
        Zero-based triangle indices; no degenerate (zero-area) faces.

    Returns
    -------
    distance : (m,) float64 array
        Distance to the nearest surface point, in the units of ``vertices``.
    face : (m,) int64 array
        Index of the face holding that nearest point.
    weights : (m, 3) float64 array
        Barycentric coordinates of the nearest point on that face (sum 1; non-negative up
        to rounding).
    """
    points = _as_points(points, "points")
    vertices, faces = _as_points(vertices, "vertices"), _as_faces(faces)
    corners = _corners(vertices, faces)
    a = corners[0][:, None, :]
    ab, ac = corners[1] - corners[0], corners[2] - corners[0]  # each (3, f)
    bc = ac - ab
    ab_ab, ab_ac, ac_ac, bc_bc = _dot(ab, ab), _dot(ab, ac), _dot(ac, ac), _dot(bc, bc)
    gram = ab_ab * ac_ac - ab_ac**2
    nearest = np.empty(points.shape[0], dtype=np.int64)
    for rows in _chunks(points.shape[0], corners.shape[2]):
        ap = points[rows].T[:, :, None] - a  # (3, chunk, f)
        ap_ap, d1, d2 = _dot(ap, ap), _dot(ab[:, None, :], ap), _dot(ac[:, None, :], ap)
        # Projection onto the plane, if inside the triangle; else the nearest of the 3 edges.
        v = (ac_ac * d1 - ab_ac * d2) / gram
        w = (ab_ab * d2 - ab_ac * d1) / gram
        inside = (v >= 0) & (w >= 0) & (v + w <= 1)
        t = np.clip(d1 / ab_ab, 0, 1)
        edge = ap_ap - t * (2 * d1 - t * ab_ab)
        t = np.clip(d2 / ac_ac, 0, 1)
        edge = np.minimum(edge, ap_ap - t * (2 * d2 - t * ac_ac))
        bp_bc, bp_bp = d2 - d1 - ab_ac + ab_ab, ap_ap - 2 * d1 + ab_ab
        t = np.clip(bp_bc / bc_bc, 0, 1)
        edge = np.minimum(edge, bp_bp - t * (2 * bp_bc - t * bc_bc))
        nearest[rows] = np.argmin(np.where(inside, ap_ap - v * d1 - w * d2, edge), axis=1)
    tri = vertices[faces[nearest]]
    ap, ab, ac = points - tri[:, 0], tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]
    v, w = closest_weights(ap, ab, ac)
    distance = np.linalg.norm(ap - v[:, None] * ab - w[:, None] * ac, axis=1)
    return distance, nearest, np.stack([1 - v - w, v, w], axis=1)


def signed_distance(points: np.ndarray, vertices: np.ndarray,
                    faces: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Signed distance from points to a closed, 2-manifold, outward-oriented surface.

    :func:`surface_distance`, signed by the angle-weighted pseudo-normal at the nearest
    point (Baerentzen & Aanaes 2005): the face normal inside a face, the sum of the two
    face normals on an edge, the angle-weighted vertex normal at a vertex. For a closed
    2-manifold this is an exact inside test, and far cheaper than the winding number.

    Parameters
    ----------
    points : (m, 3) float array
        Query positions, same units as ``vertices``.
    vertices : (n, 3) float array
        Surface vertex positions.
    faces : (f, 3) int array
        Zero-based triangles, counter-clockwise seen from outside; closed and 2-manifold.

    Returns
    -------
    distance : (m,) float64 array
        Distance to the surface, in the units of ``vertices``: positive inside, negative
        outside.
    face, weights : (m,) int64 and (m, 3) float64 arrays
        As :func:`surface_distance`.
    """
    points = _as_points(points, "points")
    vertices, faces = _as_points(vertices, "vertices"), _as_faces(faces)
    distance, face, weights = surface_distance(points, vertices, faces)
    tri = vertices[faces]
    normals = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    normals /= np.linalg.norm(normals, axis=1, keepdims=True)
    # Corner angles weight the vertex normals.
    edge_in = np.roll(tri, -1, axis=1) - tri                            # corner k -> k+1
    edge_out = np.roll(tri, 1, axis=1) - tri                            # corner k -> k-1
    cos = np.einsum("fki,fki->fk", edge_in, edge_out) / (
        np.linalg.norm(edge_in, axis=2) * np.linalg.norm(edge_out, axis=2))
    vertex_normals = np.zeros_like(vertices)
    np.add.at(vertex_normals, faces.ravel(),
              (np.arccos(np.clip(cos, -1.0, 1.0))[:, :, None] * normals[:, None, :])
              .reshape(-1, 3))
    # The face across the edge opposite each corner: both faces share its sorted key.
    first, second = np.roll(faces, -1, axis=1).ravel(), np.roll(faces, 1, axis=1).ravel()
    key = np.minimum(first, second) * vertices.shape[0] + np.maximum(first, second)
    order = np.argsort(key, kind="stable")
    across = np.empty(key.size, dtype=np.int64)
    across[order[0::2]], across[order[1::2]] = order[1::2] // 3, order[0::2] // 3
    # Region of the nearest point: on a vertex (two weights 0), an edge (one), or inside.
    zero = weights <= 1e-12
    corner = np.argmax(weights, axis=1)
    opposite = np.argmax(zero, axis=1)
    pseudo = np.where(
        (zero.sum(axis=1) >= 2)[:, None], vertex_normals[faces[face, corner]],
        np.where((zero.sum(axis=1) == 1)[:, None],
                 normals[face] + normals[across[3 * face + opposite]], normals[face]))
    nearest = np.einsum("mk,mki->mi", weights, tri[face])
    inside = np.einsum("mi,mi->m", nearest - points, pseudo) > 0
    return np.where(inside, distance, -distance), face, weights


def self_intersecting_faces(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """Faces that intersect another, non-adjacent part of the surface.

    Parameters
    ----------
    vertices : (n, 3) float array
        Vertex positions.
    faces : (f, 3) int array
        Zero-based triangle indices.

    Returns
    -------
    (f,) bool array
        True for each face that crosses another face (MeshLab's per-face test).
    """
    ms = pymeshlab.MeshSet()
    ms.add_mesh(pymeshlab.Mesh(_as_points(vertices, "vertices"), _as_faces(faces)))
    ms.compute_selection_by_self_intersections_per_face()
    return ms.current_mesh().face_selection_array().astype(bool)

