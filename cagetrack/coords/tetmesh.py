"""Tetrahedralize the interior of a closed cage with fTetWild (pytetwild).

fTetWild does not keep the input surface exactly: its boundary lies within an envelope
of the cage, its tets may come out negatively oriented, and it writes a scratch file
(``__tracked_surface.stl``) into the working directory. This module hides all three:
it runs in a temporary directory, orients every tet positively, and snaps the boundary
vertices onto the cage so the boundary conforms to it (except the rare vertices whose move
would invert a tet, which stop short: :func:`stop_short`). fTetWild is not reproducible
(two runs, even on one thread, give different meshes of about the same size), so the
workflow keeps the tet mesh it used (``cage/tetmesh.h5``) and the rig is reproducible
from it.
"""

from __future__ import annotations

import contextlib
import dataclasses
import logging
import os
import tempfile
from dataclasses import dataclass

import numpy as np

from cagetrack import settings
from cagetrack.errors import InputError
from cagetrack.geom.distance import surface_distance
from cagetrack.geom.kdtree import KDTree
from cagetrack.geom.mesh import tet_signed_volumes

log = logging.getLogger(__name__)
# fTetWild differs from run to run, and a rare mesh cannot be snapped onto the cage
# without inverting a tet: tried again as it is, then 30 % finer.
_ATTEMPTS = (1.0, 1.0, 0.7)

# fTetWild's optimization passes (its default 80): 10 meet the energy target or leave
# non-negative weights, while the time of a pass varies widely.
_OPTIMIZATION_PASSES = 10
# The workflow's tets settings: the defaults and bounds of edge_length, refinements and
# stop_energy.
_SETTINGS = settings.block_defaults("tets")


@dataclass(frozen=True)
class TetMesh:
    """A tetrahedral mesh of the cage interior with its boundary on the cage.

    Attributes
    ----------
    vertices : (p, 3) float64
        Tet vertex positions, scene units.
    tets : (t, 4) int64
        Positively oriented tetrahedra.
    boundary : (b,) int64
        Indices of the vertices on the boundary surface.
    boundary_face : (b,) int64
        The cage face each boundary vertex lies on (for one that stopped short of the
        cage, the face of its nearest point).
    boundary_bary : (b, 3) float64
        Barycentric coordinates of each boundary vertex (or of that nearest point) in
        that cage face.
    max_snap : float
        Largest distance a boundary vertex moved towards the cage, scene units.
    """

    vertices: np.ndarray
    tets: np.ndarray
    boundary: np.ndarray
    boundary_face: np.ndarray
    boundary_bary: np.ndarray
    max_snap: float


@contextlib.contextmanager
def _in_temporary_directory():
    old = os.getcwd()
    with tempfile.TemporaryDirectory(prefix="cagetrack-tetwild-") as tmp:
        os.chdir(tmp)
        try:
            yield
        finally:
            os.chdir(old)


def boundary_faces(tets: np.ndarray) -> np.ndarray:
    """Faces of a tet mesh that belong to exactly one tet, outward for positive tets.

    Parameters
    ----------
    tets : (t, 4) int array
        Positively oriented tetrahedra.

    Returns
    -------
    (b, 3) int64 array of boundary triangles.
    """
    tets = np.asarray(tets, dtype=np.int64)
    # The faces opposite each corner, ordered so their normals point out of a positive tet.
    local = np.array([[1, 3, 2], [0, 2, 3], [0, 3, 1], [0, 1, 2]])
    faces = tets[:, local].reshape(-1, 3)
    key = np.sort(faces, axis=1)
    _, inverse, counts = np.unique(key, axis=0, return_inverse=True, return_counts=True)
    return faces[counts[inverse.ravel()] == 1]


# Red refinement: the corner tets and the octahedron around each of its three diagonals,
# in local edge numbering (0: v0v1, 1: v0v2, 2: v0v3, 3: v1v2, 4: v1v3, 5: v2v3; vertices
# 0-3 are the corners, 4-9 the midpoints of edges 0-5).
_EDGES = np.array([[0, 1], [0, 2], [0, 3], [1, 2], [1, 3], [2, 3]])
_CORNER_TETS = np.array([[0, 4, 5, 6], [4, 1, 7, 8], [5, 7, 2, 9], [6, 8, 9, 3]])
# Per diagonal (m01-m23, m02-m13, m03-m12): its ends and the equator's cycle around it.
_OCTAHEDRA = [((4, 9), (5, 7, 8, 6)), ((5, 8), (4, 6, 9, 7)), ((6, 7), (4, 5, 9, 8))]


def refine_tets(vertices: np.ndarray, tets: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Split every tet in eight at its edge midpoints (red refinement, Bey 1995).

    Four corner tets and four around the shortest diagonal of the inner octahedron, the
    choice that keeps the children's shapes within three similarity classes of the
    parent. Conforming: the two tets of a face split it the same way.

    Parameters
    ----------
    vertices : (p, 3) float array, scene units
    tets : (t, 4) int array

    Returns
    -------
    vertices : (p + e, 3) float64, the old ones first, then the e edge midpoints
    tets : (8 t, 4) int64, orientation as the parents'
    """
    v = np.asarray(vertices, dtype=np.float64)
    t = np.asarray(tets, dtype=np.int64)
    edges = np.sort(t[:, _EDGES], axis=2).reshape(-1, 2)
    unique, inverse = np.unique(edges, axis=0, return_inverse=True)
    out_v = np.vstack([v, v[unique].mean(axis=1)])
    local = np.hstack([t, v.shape[0] + inverse.reshape(-1, 6)])            # (t, 10)
    pieces = [local[:, corner] for corner in _CORNER_TETS]
    lengths = np.stack([np.linalg.norm(out_v[local[:, a]] - out_v[local[:, b]], axis=1)
                        for (a, b), _ in _OCTAHEDRA], axis=1)
    diagonal = np.argmin(lengths, axis=1)
    inner = np.empty((t.shape[0], 4, 4), dtype=np.int64)
    for k, ((a, b), cycle) in enumerate(_OCTAHEDRA):
        rows = diagonal == k
        for i in range(4):
            inner[rows, i] = local[rows][:, [a, b, cycle[i], cycle[(i + 1) % 4]]]
    out_t = np.concatenate(pieces + [inner[:, i] for i in range(4)])
    # The octahedron's tets come out with either orientation: match the parents'.
    parent = np.sign(tet_signed_volumes(v, t))
    sign = np.concatenate([np.tile(parent, 4), np.tile(parent, 4)])
    flip = np.sign(tet_signed_volumes(out_v, out_t)) != sign
    out_t[flip] = out_t[flip][:, [0, 2, 1, 3]]
    return out_v, out_t


def tetrahedralize_cage(cage_vertices: np.ndarray, cage_faces: np.ndarray, *,
                        edge_length: float = _SETTINGS["edge_length"],
                        refinements: int = _SETTINGS["refinements"],
                        epsilon: float = 1e-3, stop_energy: float = _SETTINGS["stop_energy"],
                        threads: int = 1) -> TetMesh:
    """Tetrahedralize the interior of a closed cage and snap its boundary onto the cage.

    Parameters
    ----------
    cage_vertices : (n, 3) float array
        Cage positions, scene units.
    cage_faces : (k, 3) int array
        Closed, outward-oriented cage triangles.
    edge_length : float, keyword-only
        Target tet edge length as a fraction of the cage's bounding-box diagonal; smaller
        is finer.
    refinements : int, keyword-only
        fTetWild meshes at ``edge_length * 2**refinements`` and every tet is then split in
        eight that many times (:func:`refine_tets`): a fraction of fTetWild's time at the
        final size for the same subspace error, with weights at the template vertices
        that may dip slightly below zero.
    epsilon : float, keyword-only
        fTetWild's envelope, as a fraction of the diagonal.
    stop_energy : float, keyword-only
        fTetWild optimizes tet quality until the AMIPS energy falls below this, for at most
        ``_OPTIMIZATION_PASSES`` passes; a high value leaves slivers and negative
        harmonic weights.
    threads : int, keyword-only
        Threads fTetWild may use.

    Returns
    -------
    TetMesh

    Raises
    ------
    InputError
        Naming the setting ``tets.edge_length`` when no attempt could be snapped onto the
        cage without inverting tets; naming the setting of ``edge_length``,
        ``refinements`` or ``stop_energy`` when it is out of its bounds.
    """
    settings.check("tets", {"edge_length": edge_length, "refinements": refinements,
                            "stop_energy": stop_energy})
    cv = np.asarray(cage_vertices, dtype=np.float64)
    cf = np.asarray(cage_faces, dtype=np.int64)
    for scale in _ATTEMPTS:
        try:
            return _tetrahedralize_once(cv, cf, edge_length * scale, refinements, epsilon,
                                        stop_energy, threads)
        except _SnapError as exc:
            log.warning("%s (edge length %.4g); trying again", exc, edge_length * scale)
    raise InputError("setting tets.edge_length", f"no tet mesh of the cage could be snapped "
                                                 f"onto it without inverting tets in "
                                                 f"{len(_ATTEMPTS)} attempts; try a smaller "
                                                 f"value than {edge_length:g}")


class _SnapError(RuntimeError):
    """Snapping the tet boundary onto the cage inverted tets."""


def _tetrahedralize_once(cv, cf, edge_length, refinements, epsilon, stop_energy, threads):
    import pytetwild

    with _in_temporary_directory():
        verts, tets = pytetwild.tetrahedralize(cv, cf.astype(np.int32),
                                               edge_length_fac=edge_length * 2**refinements,
                                               epsilon=epsilon,
                                               stop_energy=stop_energy,
                                               num_opt_iter=_OPTIMIZATION_PASSES,
                                               num_threads=threads,
                                               quiet=True)
    verts = np.asarray(verts, dtype=np.float64)
    tets = np.asarray(tets, dtype=np.int64)
    flip = tet_signed_volumes(verts, tets) < 0
    tets[flip] = tets[flip][:, [0, 2, 1, 3]]
    # Snap (and pin the corners) on fTetWild's own mesh, where the cage corners are
    # usually vertices already; refined meshes keep those and only need their new
    # boundary midpoints projected.
    mesh = _snapped(verts, tets, cv, cf)
    max_snap = mesh.max_snap
    for _ in range(int(refinements)):
        mesh = _snapped(*refine_tets(mesh.vertices, mesh.tets), cv, cf)
        max_snap = max(max_snap, mesh.max_snap)
    return dataclasses.replace(mesh, max_snap=max_snap)


def _snapped(verts, tets, cv, cf):
    """The tet mesh with its boundary vertices moved onto the cage, as a TetMesh."""
    bnd = np.unique(boundary_faces(tets))
    _, face, bary = surface_distance(verts[bnd], cv, cf)
    projected = np.einsum("bk,bkd->bd", bary, cv[cf[face]])
    # Pin the nearest boundary vertex onto each cage vertex, so the boundary passes through
    # the cage corners and h_k(c_k) = 1 holds exactly instead of up to a tet's size. A pin
    # moves a vertex up to half a tet edge; corners whose pin would invert a tet (or that
    # share their nearest vertex with another corner) stay unpinned.
    n = cv.shape[0]
    _, nearest = KDTree(projected).query(cv)
    corner_face = np.empty(n, dtype=np.int64)
    corner_face[cf.ravel()] = np.repeat(np.arange(cf.shape[0]), 3)   # any face at the corner
    corner_bary = (cf[corner_face] == np.arange(n)[:, None]).astype(float)
    pinned = np.bincount(nearest, minlength=bnd.size)[nearest] == 1

    def placed():
        closest, faces_at, bary_at = projected.copy(), face.copy(), bary.copy()
        at = nearest[pinned]
        closest[at], faces_at[at] = cv[pinned], corner_face[pinned]
        bary_at[at] = corner_bary[pinned]
        return closest, faces_at, bary_at

    for _ in range(4):
        closest, faces_at, bary_at = placed()
        snapped = verts.copy()
        snapped[bnd] = closest
        inverted = tet_signed_volumes(snapped, tets) <= 0
        if not inverted.any():
            break
        pinned &= ~np.isin(bnd[nearest], tets[inverted])
    else:
        # The projection itself inverts tets, not the pins: flat tets whose four
        # vertices are all on a fold of the cage, after a refinement (rare). Those
        # vertices stop short of the cage instead of a new fTetWild run.
        closest, faces_at, bary_at = placed()
        snapped = stop_short(verts, tets, bnd, closest)
    max_snap = float(np.linalg.norm(snapped[bnd] - verts[bnd], axis=1).max())
    return TetMesh(vertices=snapped, tets=tets, boundary=bnd, boundary_face=faces_at,
                   boundary_bary=bary_at, max_snap=max_snap)


def stop_short(vertices: np.ndarray, tets: np.ndarray, moving: np.ndarray,
               target: np.ndarray, *, rounds: int = 10) -> np.ndarray:
    """Move vertices to their targets, except those of tets the move would invert.

    A vertex of an inverted tet goes half as far, again while its tets stay inverted,
    at most ``rounds`` times. A boundary vertex that stops short keeps its target's cage
    face and barycentric coordinates: its boundary value is the cage's at the nearest
    point, off by the gap that is left, less than the distance it would have moved.

    Parameters
    ----------
    vertices : (p, 3) float array, scene units
    tets : (t, 4) int array
        Positively oriented at ``vertices``.
    moving : (b,) int array
        The vertices that move.
    target : (b, 3) float array, scene units
        Where they go.
    rounds : int, keyword-only
        Halvings of a vertex's move at most.

    Returns
    -------
    (p, 3) float64: the moved vertices, every tet positively oriented.

    Raises
    ------
    _SnapError
        If tets are still inverted after ``rounds`` halvings.
    """
    start = np.asarray(vertices, dtype=np.float64)
    way = np.asarray(target, dtype=np.float64) - start[moving]
    fraction = np.ones(len(moving))
    for _ in range(rounds + 1):
        moved = start.copy()
        moved[moving] += fraction[:, None] * way
        inverted = tet_signed_volumes(moved, tets) <= 0
        if not inverted.any():
            short = fraction < 1
            if short.any():
                gap = np.linalg.norm((1.0 - fraction[short])[:, None] * way[short], axis=1)
                log.warning("%d boundary vertices stop short of the cage by up to %.3g "
                            "(moving them onto it inverted tets)", int(short.sum()),
                            float(gap.max()))
            return moved
        fraction[np.isin(moving, tets[inverted])] *= 0.5
    raise _SnapError(f"snapping the tet boundary onto the cage inverted "
                     f"{int(inverted.sum())} tets")
