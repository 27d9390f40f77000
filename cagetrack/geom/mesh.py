"""Small vectorized geometric kernels shared by the stages."""

from __future__ import annotations

import numpy as np


def tet_signed_volumes(vertices: np.ndarray, tets: np.ndarray) -> np.ndarray:
    """Signed volumes of tetrahedra, positive when (p1-p0, p2-p0, p3-p0) is right-handed.

    Parameters
    ----------
    vertices : (p, 3) float array, scene units
    tets : (t, 4) int array

    Returns
    -------
    (t,) float64, cubic scene units.
    """
    p = np.asarray(vertices, dtype=np.float64)[np.asarray(tets)]
    d = p[:, 1:] - p[:, :1]
    return np.linalg.det(d) / 6.0


def mesh_volume(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """Signed volume enclosed by closed triangle meshes sharing one connectivity.

    Parameters
    ----------
    vertices : (..., n, 3) float array
        One mesh, or a stack of frames of it; scene units.
    faces : (f, 3) int array
        Outward-oriented triangles.

    Returns
    -------
    float64 array of shape ``vertices.shape[:-2]``, cubic scene units.
    """
    v = np.asarray(vertices, dtype=np.float64)
    a, b, c = (v[..., faces[:, k], :] for k in range(3))
    return np.einsum("...i,...i->...", a, np.cross(b, c)).sum(axis=-1) / 6.0


def unique_edges(faces: np.ndarray) -> np.ndarray:
    """Undirected edges of a triangle mesh, each once, as (e, 2) int64 with i < j."""
    f = np.asarray(faces, dtype=np.int64).reshape(-1, 3)
    if not f.size:
        return np.empty((0, 2), np.int64)
    a, b = f, f[:, [1, 2, 0]]
    # One int64 key per edge, i n + j: a 1-D unique is several times faster than unique
    # rows, and sorts the same (lexicographically).
    n = int(f.max()) + 1
    return np.stack(np.divmod(np.unique(np.minimum(a, b) * n + np.maximum(a, b)), n), axis=1)


# An edge shorter than this fraction of its mesh's bounding-box diagonal is degenerate:
# below the rounding of float32 coordinates (the mesh files' usual precision), its length
# and a relative change of it mean nothing.
DEGENERATE_EDGE = 1e-7


def edge_lengths(vertices: np.ndarray, edges: np.ndarray) -> np.ndarray:
    """Lengths of ``edges`` (e, 2) int of one mesh or a stack of frames ``vertices``
    (..., m, 3) float: (..., e) float64, scene units.

    ``np.linalg.norm(v[..., i, :] - v[..., j, :], axis=-1)``, computed coordinate by
    coordinate (gathers from contiguous rows: several times faster on a long sequence).
    """
    v = np.asarray(vertices, dtype=np.float64)
    dx, dy, dz = (c[..., edges[:, 0]] - c[..., edges[:, 1]]
                  for c in (np.ascontiguousarray(v[..., k]) for k in range(3)))
    return np.sqrt(dx * dx + dy * dy + dz * dz)


def degenerate_edges(vertices: np.ndarray, edges: np.ndarray, *,
                     lengths: np.ndarray | None = None) -> np.ndarray:
    """Which edges have (about) zero length, frame by frame.

    Parameters
    ----------
    vertices : (..., m, 3) float array
        One mesh, or a stack of frames of it; scene units.
    edges : (e, 2) int array
        E.g. :func:`unique_edges`.
    lengths : (..., e) float64, keyword-only, optional
        Their :func:`edge_lengths` when already known.

    Returns
    -------
    (..., e) bool: shorter than :data:`DEGENERATE_EDGE` of that frame's diagonal.
    """
    v = np.asarray(vertices, dtype=np.float64)
    length = edge_lengths(v, edges) if lengths is None else lengths
    diagonal = np.linalg.norm(v.max(axis=-2) - v.min(axis=-2), axis=-1)
    return length <= DEGENERATE_EDGE * diagonal[..., None]


def is_closed_oriented(faces: np.ndarray) -> bool:
    """Whether triangles (f, 3) int form a closed, consistently oriented surface: every
    directed edge is used once, and so is its reverse (the surface has no boundary, and
    the two faces of every edge traverse it in opposite directions)."""
    f = np.asarray(faces, dtype=np.int64).reshape(-1, 3)
    if not f.size:
        return False
    a, b = f.ravel(), f[:, [1, 2, 0]].ravel()
    n = int(f.max()) + 1
    edges = np.sort(a * n + b)
    return bool(np.all(edges[1:] != edges[:-1])
                and np.array_equal(edges, np.sort(b * n + a)))


def bbox_diagonal(vertices: np.ndarray) -> float:
    """Length of the axis-aligned bounding-box diagonal of (n, 3) points, scene units."""
    v = np.asarray(vertices, dtype=np.float64)
    return float(np.linalg.norm(v.max(axis=0) - v.min(axis=0)))


def locate_in_tets(points: np.ndarray, vertices: np.ndarray, tets: np.ndarray,
                   *, candidates: int = 24, chunk: int = 8192):
    """Find the tet containing each point and its barycentric coordinates.

    Candidate tets are the nearest by centroid; among them the one whose smallest
    barycentric coordinate is largest wins. A point no candidate contains (a long tet's
    centroid can be far from the point) is then tried against every tet. A point outside
    every tet (off the mesh, e.g. where a boundary triangle cuts a convex cage edge as a
    chord) keeps the raw coordinates of the tet it is least outside: interpolation
    extrapolates that tet's linear function, so partition of unity and linear precision
    still hold exactly (clipping would break both); how far outside it was is reported
    as ``outside``.

    Parameters
    ----------
    points : (q, 3) float array, scene units
    vertices : (p, 3) float array
    tets : (t, 4) int array
    candidates : int, keyword-only
        Nearest tets tried per point first.
    chunk : int, keyword-only
        Points per batch, bounding memory to about ``chunk * candidates * 200`` bytes.

    Returns
    -------
    tet : (q,) int64
    bary : (q, 4) float64, rows summing to one; negative entries only outside
    outside : (q,) float64
        How far below zero the smallest raw barycentric coordinate was (0 inside).
    """
    q = np.asarray(points, dtype=np.float64)
    v = np.asarray(vertices, dtype=np.float64)
    t = np.asarray(tets, dtype=np.int64)
    corners = v[t]                                              # (t, 4, 3)
    k = min(candidates, t.shape[0])
    # Imported here: scipy's k-d tree takes longer to import than most stages that use
    # this module take to run.
    from cagetrack.geom.kdtree import KDTree

    tree = KDTree(corners.mean(axis=1), fast=True)
    tet = np.empty(q.shape[0], dtype=np.int64)
    b = np.empty((q.shape[0], 4))
    for s in range(0, q.shape[0], chunk):
        qs = q[s:s + chunk]
        cand = tree.query(np.ascontiguousarray(qs), k=k)[1].reshape(qs.shape[0], k).astype(np.int64)
        tet[s:s + chunk], b[s:s + chunk] = _best_tet(qs, corners, cand)
    missed = np.flatnonzero(b.min(axis=1) < 0)
    if missed.size:
        # Every tet for each missed point, in batches of about 0.5M (point, tet) pairs
        # (~100 MB of temporaries).
        every = np.broadcast_to(np.arange(t.shape[0]), (missed.size, t.shape[0]))
        step = max(1, (1 << 19) // t.shape[0])
        for s in range(0, missed.size, step):
            rows = missed[s:s + step]
            tet[rows], b[rows] = _best_tet(q[rows], corners, every[s:s + step])
    return tet, b, np.maximum(-b.min(axis=1), 0.0)


def _best_tet(points, corners, cand):
    """Among candidate tets (c, k) of each point (c, 3), the one it is most inside.

    Returns the (c,) tet indices and (c, 4) barycentric coordinates in them.
    """
    cc = corners[cand]                                          # (c, k, 4, 3)
    d = np.swapaxes(cc[:, :, 1:] - cc[:, :, :1], -1, -2)        # columns p_i - p_0
    lam = np.linalg.solve(d, (points[:, None] - cc[:, :, 0])[..., None])[..., 0]
    bary = np.concatenate([1 - lam.sum(-1, keepdims=True), lam], axis=-1)
    best = bary.min(axis=-1).argmax(axis=1)
    rows = np.arange(points.shape[0])
    return cand[rows, best], bary[rows, best]


def vertex_normals(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """Area-weighted unit vertex normals of a triangle mesh.

    Parameters
    ----------
    vertices : (m, 3) float array, scene units
    faces : (f, 3) int array, outward-oriented

    Returns
    -------
    (m, 3) float64, unit length; zero for vertices on no face (or only on degenerate ones).
    """
    v = np.asarray(vertices, dtype=np.float64)
    f = np.asarray(faces, dtype=np.int64)
    tri = v[f]
    face_n = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    n = np.zeros_like(v)
    for k in range(3):
        np.add.at(n, f[:, k], face_n)
    length = np.linalg.norm(n, axis=1, keepdims=True)
    return np.divide(n, length, out=np.zeros_like(n), where=length > 0)
