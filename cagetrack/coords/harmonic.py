"""Harmonic coordinates (Joshi et al. 2007) of points inside a cage, by linear FEM on tets.

Each coordinate function h_k solves Laplace's equation in the cage interior with Dirichlet
values that are linear on every cage face and 1 at cage vertex k, 0 at the others. With
P1 elements the discrete solution reproduces linear functions exactly, so the weights
have partition of unity and linear precision up to the linear solver's accuracy.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from cagetrack import settings
from cagetrack.coords.tetmesh import TetMesh
from cagetrack.geom.mesh import locate_in_tets

SOLVERS = ("superlu", "cholespy")


def stiffness_matrix(vertices: np.ndarray, tets: np.ndarray) -> sp.csr_matrix:
    """P1 finite-element Laplacian (stiffness) matrix of a tet mesh.

    ``K_ij = sum_T vol(T) grad(phi_i) . grad(phi_j)``: symmetric positive semi-definite,
    rows summing to zero.

    Parameters
    ----------
    vertices : (p, 3) float array, scene units
    tets : (t, 4) int array, positively oriented

    Returns
    -------
    (p, p) scipy.sparse.csr_matrix, float64, scene units.
    """
    v = np.asarray(vertices, dtype=np.float64)
    t = np.asarray(tets, dtype=np.int64)
    p = v[t]
    d = p[:, 1:] - p[:, :1]                       # rows: edges from corner 0, (t, 3, 3)
    vol = np.linalg.det(d) / 6.0
    if (vol <= 0).any():
        raise ValueError(f"{int((vol <= 0).sum())} tets are degenerate or inverted")
    g = np.linalg.inv(d)                          # columns: gradients of lambda_1..3
    grads = np.concatenate([-g.sum(axis=2, keepdims=True), g], axis=2)   # (t, 3, 4)
    local = vol[:, None, None] * np.einsum("tdi,tdj->tij", grads, grads)
    rows = np.repeat(t, 4, axis=1).ravel()
    cols = np.tile(t, (1, 4)).ravel()
    n = v.shape[0]
    return sp.coo_matrix((local.ravel(), (rows, cols)), shape=(n, n)).tocsr()


def boundary_values(mesh: TetMesh, cage_faces: np.ndarray, n_cage: int) -> sp.csr_matrix:
    """Dirichlet values of all n coordinate functions at the boundary vertices.

    Returns
    -------
    (b, n) scipy.sparse.csr_matrix: row i holds the barycentric coordinates of boundary
    vertex ``mesh.boundary[i]`` in its cage face, at that face's three cage vertices.
    """
    cols = np.asarray(cage_faces, dtype=np.int64)[mesh.boundary_face]
    rows = np.repeat(np.arange(mesh.boundary.size), 3)
    return sp.coo_matrix((mesh.boundary_bary.ravel(), (rows, cols.ravel())),
                         shape=(mesh.boundary.size, n_cage)).tocsr()


def _solve_spd(a: sp.csr_matrix, b: np.ndarray, solver: str) -> np.ndarray:
    """Solve ``a x = b`` for all columns of b with one factorization of SPD ``a``."""
    if solver == "superlu":
        return spla.splu(a.tocsc()).solve(b)
    if solver == "cholespy":
        from cholespy import CholeskySolverD, MatrixType

        coo = a.tocoo()
        chol = CholeskySolverD(a.shape[0], coo.row.astype(np.int32), coo.col.astype(np.int32),
                               coo.data, MatrixType.COO)
        b = np.ascontiguousarray(b)
        x = np.empty_like(b)
        chol.solve(b, x)
        return x
    raise ValueError(f"solver must be one of {SOLVERS}, got {solver!r}")


def harmonic_weights_on_tets(mesh: TetMesh, cage_faces: np.ndarray, n_cage: int, *,
                             solver: str = settings.block_defaults("rig")["solver"]
                             ) -> np.ndarray:
    """Harmonic coordinates at every tet vertex.

    Parameters
    ----------
    mesh : TetMesh
        Interior of the cage, boundary snapped onto it.
    cage_faces : (k, 3) int array
    n_cage : int
        Number of cage vertices n.
    solver : {"superlu", "cholespy"}, keyword-only
        Sparse factorization used for the interior block.

    Returns
    -------
    (p, n) float64: the n coordinate functions at the p tet vertices.
    """
    k = stiffness_matrix(mesh.vertices, mesh.tets)
    p = mesh.vertices.shape[0]
    interior = np.setdiff1d(np.arange(p), mesh.boundary)
    hb = boundary_values(mesh, cage_faces, n_cage)
    rhs = -(k[interior][:, mesh.boundary] @ hb).toarray()
    weights = np.empty((p, n_cage))
    weights[mesh.boundary] = hb.toarray()
    weights[interior] = _solve_spd(k[interior][:, interior], rhs, solver)
    return weights


def interpolate_on_tets(points: np.ndarray, mesh: TetMesh, values: np.ndarray):
    """Interpolate per-tet-vertex values linearly at arbitrary points.

    Parameters
    ----------
    points : (q, 3) float array, scene units
    mesh : TetMesh
    values : (p, n) float array

    Returns
    -------
    interpolated : (q, n) float64
    outside : (q,) float64
        Barycentric shortfall of points outside the tet mesh (0 inside; see
        :func:`cagetrack.geom.mesh.locate_in_tets`).
    """
    tet, bary, outside = locate_in_tets(points, mesh.vertices, mesh.tets)
    corners = mesh.tets[tet]
    out = np.einsum("qc,qcn->qn", bary, np.asarray(values)[corners])
    return out, outside
