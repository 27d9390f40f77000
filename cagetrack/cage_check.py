"""Validate a cage: a closed, 2-manifold, outward-oriented, non-self-intersecting triangle
mesh that strictly encloses the model (Savoye & Franco 2010).

Harmonic coordinates are only defined for such a cage, so every defect is reported as an
:class:`~cagetrack.errors.InputError` naming the file and saying how many elements are
wrong. Also home of the geometric queries cage code shares: the generalized winding
number (inside test of any surface), the unsigned and signed distance to a triangle
surface and the per-face self-intersection test.
"""

from __future__ import annotations

import os

import numpy as np
import pymeshlab
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components

from cagetrack.errors import InputError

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


def _edge_pairs(path, n_vertices: int, faces: np.ndarray) -> np.ndarray:
    """Half-edges grouped by edge, as (e, 2) half-edge ids ``3 * face + corner``.

    Half-edge ``3 * i + k`` runs from ``faces[i, k]`` to ``faces[i, (k + 1) % 3]``. Raises
    if some edge is not shared by exactly two faces.
    """
    start = faces.ravel()
    end = np.roll(faces, -1, axis=1).ravel()
    key = np.minimum(start, end) * n_vertices + np.maximum(start, end)
    order = np.argsort(key, kind="stable")
    count = np.unique(key[order], return_counts=True)[1]
    if (count > 2).any():
        raise InputError(path, f"cage is not 2-manifold: {int((count > 2).sum())} edges are "
                               "shared by more than two faces")
    if (count < 2).any():
        raise InputError(path, f"cage is not closed: {int((count < 2).sum())} boundary edges "
                               "(edges with a single face)")
    return order.reshape(-1, 2)


def _check_vertex_fans(path, faces: np.ndarray, pairs: np.ndarray) -> None:
    """Raise unless the faces around every vertex form a single disc."""
    start = faces.ravel()
    end_corner = 3 * (pairs // 3) + (pairs % 3 + 1) % 3
    h1, h2 = pairs[:, 0], pairs[:, 1]
    e1, e2 = end_corner[:, 0], end_corner[:, 1]
    # Across each edge, join the two corners at the same vertex: the corners of one fan.
    same = start[h1] == start[h2]
    links = np.concatenate([np.stack([h1, np.where(same, h2, e2)], axis=1),
                            np.stack([e1, np.where(same, e2, h2)], axis=1)])
    n_corners = start.size
    graph = coo_matrix((np.ones(len(links)), (links[:, 0], links[:, 1])),
                       shape=(n_corners, n_corners))
    _, fan = connected_components(graph, directed=False)
    fans_per_vertex = np.bincount(np.unique(np.stack([start, fan], axis=1), axis=0)[:, 0])
    bad = int((fans_per_vertex > 1).sum())
    if bad:
        raise InputError(path, f"cage is not 2-manifold: {bad} vertices whose faces do not "
                               "form a single disc")


def check_cage(vertices: np.ndarray, faces: np.ndarray, *,
               model_vertices: np.ndarray | None = None,
               path: str | os.PathLike | None = None) -> dict:
    """Check that a triangle mesh is a valid cage, optionally around a model.

    Parameters
    ----------
    vertices : (n, 3) float array
        Cage vertex positions (model units, e.g. metres).
    faces : (f, 3) int array
        Zero-based triangle indices, counter-clockwise seen from outside.
    model_vertices : (m, 3) float array, optional
        Model positions that must lie strictly inside the cage.
    path : str or os.PathLike, optional
        File the cage came from, named in error messages.

    Returns
    -------
    dict
        ``vertices``, ``faces``, ``edges`` (int counts); ``components`` (int); ``genus``
        (int, summed over components, from the Euler characteristic); ``volume`` (float,
        enclosed volume in cubic model units); ``min_clearance`` (float, smallest distance
        from a model vertex to the cage surface, model units; ``None`` without a model).

    Raises
    ------
    InputError
        ``"<path>: <defect>"`` for the first defect found: bad indices, non-finite
        coordinates, degenerate faces, unused vertices, non-manifold edges, boundary edges,
        non-manifold vertices, inconsistent orientation, inside-out components,
        self-intersections, or model vertices outside the cage.
    ValueError
        If an array has the wrong shape.
    """
    vertices = _as_points(vertices, "vertices")
    faces = _as_faces(faces)
    n = vertices.shape[0]
    if faces.shape[0] == 0:
        raise InputError(path, "cage has no faces")
    if faces.min() < 0 or faces.max() >= n:
        raise InputError(path, f"faces index vertices outside 0..{n - 1}")
    if not np.isfinite(vertices).all():
        raise InputError(path, f"{int((~np.isfinite(vertices).all(axis=1)).sum())} cage "
                               "vertices have NaN or infinite coordinates")

    tri = vertices[faces]
    cross = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    diag = np.linalg.norm(np.ptp(vertices, axis=0))
    repeated = ((faces[:, 0] == faces[:, 1]) | (faces[:, 1] == faces[:, 2])
                | (faces[:, 0] == faces[:, 2]))
    degenerate = repeated | (0.5 * np.linalg.norm(cross, axis=1) <= _AREA_TOL * diag**2)
    if degenerate.any():
        raise InputError(path, f"{int(degenerate.sum())} degenerate faces (zero area or repeated "
                               f"vertex; first: face {int(np.argmax(degenerate))})")
    unused = n - np.unique(faces).size
    if unused:
        raise InputError(path, f"{unused} cage vertices are not used by any face")

    pairs = _edge_pairs(path, n, faces)
    _check_vertex_fans(path, faces, pairs)
    start = faces.ravel()
    flipped = int((start[pairs[:, 0]] == start[pairs[:, 1]]).sum())
    if flipped:
        raise InputError(path, f"cage is inconsistently oriented: {flipped} edges are traversed "
                               "in the same direction by both their faces")

    face_of = pairs // 3
    n_faces = faces.shape[0]
    graph = coo_matrix((np.ones(len(face_of)), (face_of[:, 0], face_of[:, 1])),
                       shape=(n_faces, n_faces))
    n_comp, comp = connected_components(graph, directed=False)
    # Manifold vertices belong to one component, so per-component V - E + F is well defined.
    v_comp = np.bincount(comp[np.unique(faces.ravel(), return_index=True)[1] // 3],
                         minlength=n_comp)
    f_comp = np.bincount(comp, minlength=n_comp)
    genus = (2 - (v_comp - f_comp * 3 // 2 + f_comp)) // 2
    volume = np.bincount(comp, weights=np.einsum("fi,fi->f", tri[:, 0], cross) / 6,
                         minlength=n_comp)
    if (volume <= 0).any():
        raise InputError(path, f"cage is inside out: {int((volume <= 0).sum())} of {n_comp} "
                               f"components have non-positive signed volume "
                               f"(total {volume.sum():.6g}); faces must point outward")
    crossing = int(self_intersecting_faces(vertices, faces).sum())
    if crossing:
        raise InputError(path, f"cage self-intersects: {crossing} faces cross other faces")

    report = {"vertices": n, "faces": n_faces, "edges": len(pairs), "components": n_comp,
              "genus": int(genus.sum()), "volume": float(volume.sum()), "min_clearance": None}
    if model_vertices is None:
        return report
    model = _as_points(model_vertices, "model_vertices")
    signed, _, _ = signed_distance(model, vertices, faces)
    dist, outside = np.abs(signed), signed <= 0
    if outside.any():
        lo, hi = model[outside].min(axis=0), model[outside].max(axis=0)
        worst = int(np.flatnonzero(outside)[np.argmax(dist[outside])])
        box = ", ".join(f"{ax} [{a:.4g}, {b:.4g}]" for ax, a, b in zip("xyz", lo, hi))
        raise InputError(path, f"{int(outside.sum())} of {model.shape[0]} model vertices are "
                               f"outside the cage ({box}; worst: vertex {worst} at "
                               f"({', '.join(f'{x:.4g}' for x in model[worst])}), "
                               f"{dist[worst]:.4g} outside)")
    report["min_clearance"] = float(dist.min())
    return report
