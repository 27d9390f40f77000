"""Validate a cage: a closed, 2-manifold, outward-oriented, non-self-intersecting triangle
mesh that strictly encloses the model (Savoye & Franco 2010).

Harmonic coordinates are only defined for such a cage, so every defect is reported as an
:class:`~cagetrack.errors.InputError` naming the file and saying how many elements are
wrong.
"""

from __future__ import annotations

import os

import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components

from cagetrack.errors import InputError
from cagetrack.geom.distance import (
    _AREA_TOL,
    _as_faces,
    _as_points,
    self_intersecting_faces,
    signed_distance,
    winding_number,
)

# Points tested along each segment by bridged_pairs (ends excluded).
_SEGMENT_SAMPLES = 9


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
    tri, cross = _checked_faces(path, vertices, faces)
    pairs = _edge_pairs(path, vertices.shape[0], faces)
    _check_vertex_fans(path, faces, pairs)
    start = faces.ravel()
    flipped = int((start[pairs[:, 0]] == start[pairs[:, 1]]).sum())
    if flipped:
        raise InputError(path, f"cage is inconsistently oriented: {flipped} edges are traversed "
                               "in the same direction by both their faces")
    n_comp, genus, volume = _components(path, faces, pairs, tri, cross)
    crossing = int(self_intersecting_faces(vertices, faces).sum())
    if crossing:
        raise InputError(path, f"cage self-intersects: {crossing} faces cross other faces")

    report = {"vertices": vertices.shape[0], "faces": faces.shape[0], "edges": len(pairs),
              "components": n_comp, "genus": int(genus.sum()), "volume": float(volume.sum()),
              "min_clearance": None}
    if model_vertices is not None:
        report["min_clearance"] = _min_clearance(path, model_vertices, vertices, faces)
    return report


def _checked_faces(path, vertices: np.ndarray, faces: np.ndarray
                   ) -> tuple[np.ndarray, np.ndarray]:
    """Raise unless the (f, 3) ``faces`` index the (n, 3) finite ``vertices``, each of them,
    and none is degenerate; return their corners (f, 3, 3) and the cross products of
    their edges (f, 3), twice their areas along their normals."""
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
    return tri, cross


def _components(path, faces: np.ndarray, pairs: np.ndarray, tri: np.ndarray,
                cross: np.ndarray) -> tuple[int, np.ndarray, np.ndarray]:
    """The connected components of a closed, manifold, consistently oriented cage: their
    count, and per component the genus (int) and the enclosed volume (cubic model
    units); raises if a component is inside out. ``pairs`` as of :func:`_edge_pairs`,
    ``tri`` and ``cross`` as of :func:`_checked_faces`."""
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
    return n_comp, genus, volume


def _min_clearance(path, model_vertices, vertices: np.ndarray, faces: np.ndarray) -> float:
    """The smallest distance from a model vertex to the cage surface, model units; raises
    unless every one of the (m, 3) ``model_vertices`` is strictly inside the cage."""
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
    return float(dist.min())


def bridged_pairs(cage_vertices: np.ndarray, cage_faces: np.ndarray, first: np.ndarray,
                  second: np.ndarray) -> np.ndarray:
    """Which straight segments between two model points stay inside the cage.

    Two points on opposite sides of a gap (the legs below the crotch) are kept apart by
    the cage only if the cage surface passes between them: a segment that stays inside
    means the cage bridges the gap, and its two ends share cage vertices.

    Parameters
    ----------
    cage_vertices : (n, 3) float array
    cage_faces : (k, 3) int array
        A closed, outward-oriented cage.
    first, second : (p, 3) float arrays
        Segment ends, model units (inside the cage).

    Returns
    -------
    (p,) bool array
        True where 9 evenly spaced points inside the segment are all inside the cage
        (winding number above 1/2).
    """
    first, second = np.asarray(first, dtype=np.float64), np.asarray(second, dtype=np.float64)
    if first.shape != second.shape or first.ndim != 2 or first.shape[1] != 3:
        raise ValueError(f"first and second must both be (p, 3), got {first.shape} and "
                         f"{second.shape}")
    t = np.arange(1, _SEGMENT_SAMPLES + 1) / (_SEGMENT_SAMPLES + 1)
    points = first[:, None] + t[None, :, None] * (second - first)[:, None]     # (p, q, 3)
    inside = winding_number(points.reshape(-1, 3), cage_vertices, cage_faces) > 0.5
    return inside.reshape(first.shape[0], t.size).all(axis=1)
