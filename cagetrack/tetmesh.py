"""Tetrahedralize the interior of a closed cage with fTetWild (pytetwild).

fTetWild does not keep the input surface exactly: its boundary lies within an envelope
of the cage, its tets may come out negatively oriented, and it writes a scratch file
(``__tracked_surface.stl``) into the working directory. This module hides all three:
it runs in a temporary directory, orients every tet positively, and snaps the boundary
vertices onto the cage so the boundary conforms to it. fTetWild is not reproducible
(two runs, even on one thread, give different meshes of about the same size), so the
workflow keeps the tet mesh it used (``cage/tetmesh.h5``) and the rig is reproducible
from it.
"""

from __future__ import annotations

import contextlib
import os
import tempfile
from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

from cagetrack.cage_check import surface_distance
from cagetrack.geometry import tet_signed_volumes


# fTetWild's optimization passes (its default 80): on crane the energy target was met or
# the weights were non-negative after 10, while the time of a pass varies widely.
_OPTIMIZATION_PASSES = 10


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
        The cage face each boundary vertex lies on.
    boundary_bary : (b, 3) float64
        Barycentric coordinates of each boundary vertex in that cage face.
    max_snap : float
        Largest distance a boundary vertex moved onto the cage, scene units.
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


def tetrahedralize_cage(cage_vertices: np.ndarray, cage_faces: np.ndarray, *,
                        edge_length: float = 0.05, epsilon: float = 1e-3,
                        stop_energy: float = 10.0, threads: int = 1) -> TetMesh:
    """Tetrahedralize the interior of a closed cage and snap its boundary onto the cage.

    Parameters
    ----------
    cage_vertices : (n, 3) float array
        Cage positions, scene units.
    cage_faces : (k, 3) int array
        Closed, outward-oriented cage triangles.
    edge_length : float, keyword-only
        Target tet edge length as a fraction of the cage's bounding-box diagonal
        (fTetWild's ``edge_length_fac``); smaller is finer.
    epsilon : float, keyword-only
        fTetWild's envelope, as a fraction of the diagonal.
    stop_energy : float, keyword-only
        fTetWild optimizes tet quality until the AMIPS energy falls below this, for at most
        ``_OPTIMIZATION_PASSES`` passes. On crane, 50 took half the time of 10 but left
        slivers: harmonic weights down to -0.013..-0.05 against none below -1e-4 with 10
        (and a 3 % lower subspace error).
    threads : int, keyword-only
        Threads fTetWild may use.

    Returns
    -------
    TetMesh
    """
    import pytetwild

    cv = np.asarray(cage_vertices, dtype=np.float64)
    cf = np.asarray(cage_faces, dtype=np.int64)
    with _in_temporary_directory():
        verts, tets = pytetwild.tetrahedralize(cv, cf.astype(np.int32),
                                               edge_length_fac=edge_length, epsilon=epsilon,
                                               stop_energy=stop_energy,
                                               num_opt_iter=_OPTIMIZATION_PASSES,
                                               num_threads=threads,
                                               quiet=True)
    verts = np.asarray(verts, dtype=np.float64)
    tets = np.asarray(tets, dtype=np.int64)
    flip = tet_signed_volumes(verts, tets) < 0
    tets[flip] = tets[flip][:, [0, 2, 1, 3]]
    bnd = np.unique(boundary_faces(tets))
    _, face, bary = surface_distance(verts[bnd], cv, cf)
    projected = np.einsum("bk,bkd->bd", bary, cv[cf[face]])
    # Pin the nearest boundary vertex onto each cage vertex, so the boundary passes through
    # the cage corners and h_k(c_k) = 1 holds exactly instead of up to a tet's size. A pin
    # moves a vertex up to half a tet edge; corners whose pin would invert a tet (or that
    # share their nearest vertex with another corner) stay unpinned.
    n = cv.shape[0]
    _, nearest = cKDTree(projected).query(cv)
    corner_face = np.empty(n, dtype=np.int64)
    corner_face[cf.ravel()] = np.repeat(np.arange(cf.shape[0]), 3)   # any face at the corner
    corner_bary = (cf[corner_face] == np.arange(n)[:, None]).astype(float)
    pinned = np.bincount(nearest, minlength=bnd.size)[nearest] == 1
    for _ in range(4):
        closest, faces_at, bary_at = projected.copy(), face.copy(), bary.copy()
        at = nearest[pinned]
        closest[at], faces_at[at], bary_at[at] = cv[pinned], corner_face[pinned], corner_bary[pinned]
        snapped = verts.copy()
        snapped[bnd] = closest
        inverted = tet_signed_volumes(snapped, tets) <= 0
        if not inverted.any():
            break
        pinned &= ~np.isin(bnd[nearest], tets[inverted])
    else:
        raise RuntimeError(f"snapping the tet boundary onto the cage inverted "
                           f"{int(inverted.sum())} tets; use a smaller tet edge length")
    max_snap = float(np.linalg.norm(closest - verts[bnd], axis=1).max())
    return TetMesh(vertices=snapped, tets=tets, boundary=bnd, boundary_face=faces_at,
                   boundary_bary=bary_at, max_snap=max_snap)
