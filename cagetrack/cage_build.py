"""Build a coarse cage around a closed model mesh.

Recipe: wrap the model in an offset surface with CGAL's alpha wrap (through MeshLab; its
output is by construction closed, 2-manifold and free of self-intersections, and gaps
narrower than the ball are bridged instead of leaving thin webs), simplify it to the
target vertex count with topology-preserving quadric edge collapse, then push cage
vertices outward along their normals until every model vertex is inside with the
requested clearance, never accepting a step that makes the cage cross itself. The result
is validated with :func:`cagetrack.cage_check.check_cage` before it is returned.
"""

from __future__ import annotations

import numpy as np
import pymeshlab

from cagetrack.cage_check import (check_cage, self_intersecting_faces, surface_distance,
                                  winding_number)
from cagetrack.errors import InputError

# Alpha-wrap ball diameters tried in turn, as fractions of the bounding-box diagonal: the
# smallest keeps limbs apart; larger ones bridge narrow gaps the push cannot clear.
_ALPHAS = (0.02, 0.03, 0.04)
# Aim the push a little beyond the clearance so it ends in a few passes, not asymptotically.
_OVERSHOOT = 1.1
# Per pass a cage vertex moves at most this fraction of its shortest edge (and at most the
# clearance): small steps keep a fan from folding over its neighbours.
_STEP = 0.25
_MAX_PASSES = 100
_HALVINGS = 6
_VERTEX_TOLERANCE = 0.1


def build_cage(vertices: np.ndarray, faces: np.ndarray, *, target_vertices: int = 141,
               clearance: float | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Generate a coarse, closed, outward-oriented cage strictly enclosing a model.

    Parameters
    ----------
    vertices : (m, 3) float array
        Model vertex positions (e.g. metres).
    faces : (f, 3) int array
        Zero-based model triangles.
    target_vertices : int, optional
        Wanted cage vertex count; the result is within 10 %.
    clearance : float, optional
        Smallest allowed distance from a model vertex to the cage surface, model units.
        Default: 1 % of the model's bounding-box diagonal.

    Returns
    -------
    cage_vertices : (n, 3) float64 array
        Cage positions, model units.
    cage_faces : (k, 3) int64 array
        Zero-based triangles, counter-clockwise seen from outside.

    Raises
    ------
    ValueError
        On wrongly shaped arrays, out-of-range indices, non-finite positions, a too small
        ``target_vertices`` or a non-positive ``clearance``.
    RuntimeError
        If no valid cage with the requested size and clearance could be made.
    """
    vertices = np.asarray(vertices, dtype=np.float64)
    faces = np.asarray(faces, dtype=np.int64)
    if vertices.ndim != 2 or vertices.shape[1] != 3 or vertices.shape[0] < 4:
        raise ValueError(f"vertices must be (m >= 4, 3), got {vertices.shape}")
    if faces.ndim != 2 or faces.shape[1] != 3 or faces.shape[0] < 4:
        raise ValueError(f"faces must be (f >= 4, 3), got {faces.shape}")
    if faces.min() < 0 or faces.max() >= vertices.shape[0]:
        raise ValueError(f"faces index vertices outside 0..{vertices.shape[0] - 1}")
    if not np.isfinite(vertices).all():
        raise ValueError("vertices have NaN or infinite coordinates")
    if int(target_vertices) != target_vertices or target_vertices < 8:
        raise ValueError(f"target_vertices must be an integer >= 8, got {target_vertices!r}")
    target_vertices = int(target_vertices)
    diag = float(np.linalg.norm(np.ptp(vertices, axis=0)))
    clearance = 0.01 * diag if clearance is None else float(clearance)
    if not clearance > 0:
        raise ValueError(f"clearance must be positive, got {clearance!r}")

    failures = []
    for alpha in _ALPHAS:
        cage_v, cage_f = _simplified_wrap(vertices, faces, target_vertices, alpha * diag,
                                          clearance)
        try:
            cage_v = _push_out(cage_v, cage_f, vertices, clearance)
            report = check_cage(cage_v, cage_f, model_vertices=vertices)
        except InputError as exc:
            failures.append(f"alpha {alpha:g}: {exc.problem}")
            continue
        except RuntimeError as exc:
            failures.append(f"alpha {alpha:g}: {exc}")
            continue
        if abs(report["vertices"] - target_vertices) > _VERTEX_TOLERANCE * target_vertices:
            failures.append(f"alpha {alpha:g}: {report['vertices']} vertices")
            continue
        return cage_v, cage_f
    raise RuntimeError(f"could not build a valid {target_vertices}-vertex cage with clearance "
                       f"{clearance:.4g} ({'; '.join(failures)})")


def _simplified_wrap(vertices, faces, target, alpha, offset):
    """Alpha wrap of the model at ``offset``, simplified to about ``target`` vertices.

    Returns (n, 3) float64 positions and (k, 3) int64 outward-oriented triangles.
    """
    ms = pymeshlab.MeshSet()
    ms.add_mesh(pymeshlab.Mesh(vertices, faces))
    ms.generate_alpha_wrap(alpha=pymeshlab.PureValue(alpha), offset=pymeshlab.PureValue(offset))
    genus = ms.get_topological_measures()["genus"]
    # Closed genus-g triangle mesh: F = 2 (V + 2 g - 2).
    ms.meshing_decimation_quadric_edge_collapse(
        targetfacenum=2 * (target + 2 * genus - 2), preservetopology=True,
        preservenormal=True, planarquadric=True, optimalplacement=True, autoclean=True)
    mesh = ms.current_mesh()
    return (np.asarray(mesh.vertex_matrix(), dtype=np.float64),
            np.asarray(mesh.face_matrix(), dtype=np.int64))


def _vertex_normals(cage_v, cage_f):
    """Area-weighted unit vertex normals, (n, 3)."""
    tri = cage_v[cage_f]
    face_n = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    normals = np.zeros_like(cage_v)
    np.add.at(normals, cage_f, face_n[:, None, :])
    return normals / np.linalg.norm(normals, axis=1, keepdims=True)


def _push_out(cage_v, cage_f, model, clearance):
    """Move cage vertices outward until every model vertex clears the surface.

    Each pass takes the model vertices closer than the clearance (or outside) and gives
    the corners of their nearest face the least-norm displacement, along the vertex
    normals, that restores the clearance with a margin; each vertex takes the largest
    request, capped per pass. A step that makes the cage cross itself is halved for the
    vertices involved (and finally dropped). Vertices moving by at most ``d`` move the
    surface by at most ``d``, so a model vertex whose last measured clearance, minus the
    movement since, is still above the target needs no new measurement, and one that was
    inside by more than that movement is still inside.

    Returns
    -------
    (n, 3) float64 array
        Moved cage vertices (faces unchanged).

    Raises
    ------
    RuntimeError
        If the cage stops moving, or the passes run out, before all model vertices clear.
    """
    cage_v = cage_v.copy()
    target = _OVERSHOOT * clearance
    edges = np.concatenate([cage_f[:, [0, 1]], cage_f[:, [1, 2]], cage_f[:, [2, 0]]])
    edge_len = np.linalg.norm(cage_v[edges[:, 0]] - cage_v[edges[:, 1]], axis=1)
    cap = np.full(cage_v.shape[0], np.inf)
    np.minimum.at(cap, edges.ravel(), np.repeat(edge_len, 2))
    cap = np.minimum(_STEP * cap, clearance)
    # Per model vertex: signed clearance (+ inside) at its last measurement, then lowered
    # by each pass's largest move; nearest face and barycentric weights of the nearest point.
    bound = np.full(model.shape[0], -np.inf)
    face = np.zeros(model.shape[0], dtype=np.int64)
    weights = np.zeros((model.shape[0], 3))
    for _ in range(_MAX_PASSES):
        check = np.flatnonzero(bound < target)
        dist, face[check], weights[check] = surface_distance(model[check], cage_v, cage_f)
        unsure = bound[check] <= 0
        inside = np.ones(check.size, dtype=bool)
        inside[unsure] = winding_number(model[check[unsure]], cage_v, cage_f) > 0.5
        bound[check] = np.where(inside, dist, -dist)
        bad = np.flatnonzero(bound < clearance)
        if bad.size == 0:
            return cage_v
        w = weights[bad]
        request = (target - bound[bad])[:, None] * w / (w**2).sum(axis=1, keepdims=True)
        need = np.zeros(cage_v.shape[0])
        np.maximum.at(need, cage_f[face[bad]].ravel(), request.ravel())
        move = np.minimum(need, cap)
        normals = _vertex_normals(cage_v, cage_f)
        for _ in range(_HALVINGS):
            crossing = self_intersecting_faces(cage_v + move[:, None] * normals, cage_f)
            if not crossing.any():
                break
            hit = np.unique(cage_f[crossing])
            move[hit] *= 0.5
            cap[hit] *= 0.5  # this neighbourhood is tight: stay cautious in later passes
        else:
            move[hit] = 0.0
        if move.max() <= 1e-3 * clearance:
            raise RuntimeError(f"cage push-out is stuck with {bad.size} model vertices closer "
                               f"than the clearance (closest {bound[bad].min():.4g})")
        cage_v += move[:, None] * normals
        bound -= move.max()
    raise RuntimeError(f"cage push-out did not clear all model vertices in {_MAX_PASSES} passes")
