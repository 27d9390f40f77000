"""The paper's linear least-squares cage fit (eq. 3), as a precomputed affine map.

For fixed constraints S the minimizer of

    w ||L c - delta||^2 + ||H_S c - v_S||^2

is linear in the targets v_S: ``c = offset + P @ v_S``. :meth:`CageFitter.solve`
computes ``P`` (n × s) and ``offset`` (n × 3) once from a QR factorization of the stacked
system (better conditioned than the normal equations), so fitting a frame is one small
matrix product.
"""

from __future__ import annotations

import os
from dataclasses import dataclass

import numpy as np
import scipy.linalg as la
import scipy.sparse as sp

from cagetrack import h5store

FORMAT = "fit_solver"
FORMAT_VERSION = 1


def effective_weight(weights_s: np.ndarray, laplacian: sp.spmatrix, weight: float) -> float:
    """Scale-free Laplacian weight: ``weight * ||H_S||_F^2 / ||L||_F^2``.

    Both terms of eq. 3 are squared lengths, but their sizes grow with the number of
    constraints and with the cage's tessellation; normalizing by the two operators'
    Frobenius norms makes one ``weight`` mean the same balance for any capture.
    """
    lap_norm2 = float(sp.csr_matrix(laplacian).power(2).sum())
    return weight * float(np.square(weights_s).sum()) / lap_norm2


@dataclass(frozen=True)
class CageFitter:
    """The fit of eq. 3 for fixed constraints: ``cage = offset + matrix @ v_S``.

    Attributes
    ----------
    matrix : (n, s) float64
        P, from constraint positions to cage positions.
    offset : (n, 3) float64, scene units
        The cage for all-zero constraints (the Laplacian term's pull).
    weight_effective : float
        The Laplacian weight actually used (see :func:`effective_weight`).
    """

    matrix: np.ndarray
    offset: np.ndarray
    weight_effective: float

    @classmethod
    def solve(cls, weights_s: np.ndarray, laplacian: sp.spmatrix, delta: np.ndarray, *,
              weight: float) -> "CageFitter":
        """Precompute the fit by QR of the stacked system ``[sqrt(w) L; H_S]``.

        Parameters
        ----------
        weights_s : (s, n) float array
            The rows of H for the constrained vertices S.
        laplacian : (n, n) sparse matrix
            Cotangent Laplacian of the rest cage.
        delta : (n, 3) float array, scene units
            Rest differential coordinates ``laplacian @ rest_cage``.
        weight : float, keyword-only
            Scale-free Laplacian weight; 0 gives the plain least-squares projection onto
            span(H_S), which then must have full column rank.
        """
        hs = np.asarray(weights_s, dtype=np.float64)
        delta = np.asarray(delta, dtype=np.float64)
        s, n = hs.shape
        if weight < 0:
            raise ValueError(f"weight must be >= 0, got {weight}")
        w = effective_weight(hs, laplacian, weight) if weight else 0.0
        a = np.vstack([np.sqrt(w) * sp.csr_matrix(laplacian).toarray(), hs])
        q, r = la.qr(a, mode="economic")
        diag = np.abs(np.diag(r))
        if diag.min() <= 1e-12 * diag.max():
            raise ValueError(f"the {s} constraints do not determine the {n} cage vertices; "
                             "add constraints or a Laplacian weight")
        return cls(matrix=la.solve_triangular(r, q[n:].T),
                   offset=la.solve_triangular(r, q[:n].T @ (np.sqrt(w) * delta)),
                   weight_effective=w)

    def fit(self, targets: np.ndarray) -> np.ndarray:
        """Cage positions for one frame or a stack of frames.

        Parameters
        ----------
        targets : (s, 3) or (F, s, 3) float array, scene units
            Positions of the constrained vertices.

        Returns
        -------
        (n, 3) or (F, n, 3) float64, scene units.
        """
        v = np.asarray(targets, dtype=np.float64)
        if v.shape[-2:] != (self.matrix.shape[1], 3):
            raise ValueError(f"targets must be (..., {self.matrix.shape[1]}, 3), got {v.shape}")
        return self.offset + np.matmul(self.matrix, v)


def write_solver(path: str | os.PathLike, fitter: CageFitter, constraints: np.ndarray,
                 parameters: dict) -> None:
    """Write the precomputed fit (layout: ``schemas/fit_solver.yaml``), atomically."""
    with h5store.create(path, FORMAT, FORMAT_VERSION) as f:
        f["constraints"] = np.asarray(constraints, dtype=np.int64)
        f["matrix"] = fitter.matrix
        f["offset"] = fitter.offset
        h5store.put_json(f, "parameters",
                         {**parameters, "weight_effective": fitter.weight_effective})


def read_solver(path: str | os.PathLike) -> tuple[CageFitter, np.ndarray, dict]:
    """Read a solver file: ``(fitter, constraints (s,) int64, parameters)``."""
    with h5store.open_checked(path, FORMAT) as f:
        params = h5store.get_json(f, "parameters")
        fitter = CageFitter(matrix=f["matrix"][:], offset=f["offset"][:],
                            weight_effective=params["weight_effective"])
        return fitter, f["constraints"][:], params
