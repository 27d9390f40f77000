"""Where a surface comes close to itself between parts that are far apart along it.

An arm hanging beside the body, the legs below the crotch, a hand on the hip: two vertices
close in space, facing each other across the outside, whose shortest path along the
surface (Dijkstra on the edge graph) is much longer than the distance between them. A
cage must pass between such a pair or it joins the two parts. These are the pairs the
build opens and clears when there is no motion to show which parts move apart
(:func:`~cagetrack.cage.motion.parting_pairs`).
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp
from scipy.sparse.csgraph import dijkstra

from cagetrack.geom.distance import closest_weights
from cagetrack.geom.kdtree import KDTree
from cagetrack.geom.mesh import unique_edges, vertex_normals

# A pair is a contact when its path along the surface is longer than _DETOUR times its
# distance plus _EDGES median edges: on one sheet the edge graph's path is at most about
# 1.2 times the distance plus an edge or two, whatever the resolution.
_DETOUR = 3.0
_EDGES = 2.0
# Dijkstra sources per batch: a batch holds a (sources, m) float64 array.
_BATCH = 256


def surface_contacts(vertices: np.ndarray, faces: np.ndarray,
                     radius: float) -> tuple[np.ndarray, np.ndarray]:
    """Pairs of vertices close in space, facing each other, and far apart along the surface.

    Pairs closer than ``radius`` whose outward normals both point towards the other
    vertex (the segment between them runs outside the surface, not through a thin part)
    and whose path along the edges is longer than 3 times their distance plus 2 median
    edge lengths.

    Parameters
    ----------
    vertices : (m, 3) float64 array
        Positions, model units.
    faces : (f, 3) int64 array
        Outward-oriented triangles.
    radius : float
        Largest distance considered, model units.

    Returns
    -------
    pairs : (p, 2) int64 array
        Vertex indices, ``pairs[:, 0] < pairs[:, 1]``.
    gaps : (p,) float64 array
        Their distance, model units.
    """
    pairs = KDTree(vertices).query_pairs(radius).astype(np.int64)
    offset = vertices[pairs[:, 1]] - vertices[pairs[:, 0]]
    gaps = np.linalg.norm(offset, axis=1)
    normals = vertex_normals(vertices, faces)
    facing = ((np.einsum("pi,pi->p", normals[pairs[:, 0]], offset) > 0)
              & (np.einsum("pi,pi->p", normals[pairs[:, 1]], offset) < 0))
    pairs, gaps = pairs[facing], gaps[facing]
    edges = unique_edges(faces)
    length = np.linalg.norm(vertices[edges[:, 0]] - vertices[edges[:, 1]], axis=1)
    margin = _EDGES * float(np.median(length))
    graph = sp.coo_matrix((np.concatenate([length, length]),
                           (edges.ravel(order="F"), edges[:, ::-1].ravel(order="F"))),
                          shape=(vertices.shape[0],) * 2).tocsr()
    # Paths longer than the limit count as infinite: long enough for every pair.
    limit = _DETOUR * radius + margin
    far = np.zeros(pairs.shape[0], dtype=bool)
    sources, first = np.unique(pairs[:, 0], return_inverse=True)
    order = np.argsort(first, kind="stable")
    bounds = np.searchsorted(first[order], np.arange(0, sources.size + _BATCH, _BATCH))
    for batch, (lo, hi) in enumerate(zip(bounds[:-1], bounds[1:])):
        rows = order[lo:hi]
        along = dijkstra(graph, indices=sources[batch * _BATCH:(batch + 1) * _BATCH],
                         limit=limit)
        far[rows] = (along[first[rows] - batch * _BATCH, pairs[rows, 1]]
                     > _DETOUR * gaps[rows] + margin)
    return pairs[far], gaps[far]


def nearest_across(vertices: np.ndarray, faces: np.ndarray,
                   pairs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Each vertex's distance to the surface on the other side of its pairs.

    For a pair (i, j), the points of the faces around j are the other side for i, and
    those around i for j; each vertex keeps the nearest such point over its pairs. On a
    coarse mesh this is the gap the surfaces leave, where the distance between the two
    vertices can be up to an edge longer.

    Parameters
    ----------
    vertices : (m, 3) float64 array
        Positions, model units.
    faces : (f, 3) int64 array
        Triangles.
    pairs : (p, 2) int64 array
        Vertex pairs across a gap (:func:`surface_contacts`,
        :func:`~cagetrack.cage.motion.parting_pairs`).

    Returns
    -------
    gaps : (m,) float64 array
        Distance to the nearest point on the other side, model units; ``inf`` for
        vertices in no pair.
    nearest : (m, 3) float64 array
        That point (the vertex itself where the gap is ``inf``).
    """
    m = vertices.shape[0]
    around = sp.csr_matrix((np.ones(faces.size), (faces.ravel(),
                                                  np.repeat(np.arange(faces.shape[0]), 3))),
                           shape=(m, faces.shape[0]))
    point = np.concatenate([pairs[:, 0], pairs[:, 1]])
    other = np.concatenate([pairs[:, 1], pairs[:, 0]])
    count = np.diff(around.indptr)[other]
    point = np.repeat(point, count)                               # one row per (point, face)
    start = np.repeat(around.indptr[other] - np.cumsum(count) + count, count)
    face = faces[around.indices[start + np.arange(point.size)]]
    a, ab, ac = (vertices[face[:, 0]], vertices[face[:, 1]] - vertices[face[:, 0]],
                 vertices[face[:, 2]] - vertices[face[:, 0]])
    v, w = closest_weights(vertices[point] - a, ab, ac)
    closest = a + v[:, None] * ab + w[:, None] * ac
    distance = np.linalg.norm(vertices[point] - closest, axis=1)
    order = np.lexsort((distance, point))
    first = order[np.r_[True, point[order][1:] != point[order][:-1]]] if order.size else order
    gaps, nearest = np.full(m, np.inf), vertices.copy()
    gaps[point[first]], nearest[point[first]] = distance[first], closest[first]
    return gaps, nearest
