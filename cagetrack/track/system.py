"""The tracker's Gauss-Newton steps: (3n × 3n) least squares in cage space.

The energy of a cage ``c`` (n × 3) given the samples' matches
(:class:`cagetrack.track.correspondences.Matches`: plane weights ``w_i`` and targets
``t_i``, point weights ``u_i`` and targets ``q_i``) and their normals ``n_i`` is

    sum_i w_i (n_i·(H_i c - t_i))² + a sum_i u_i |H_i c - q_i|²
        + lambda ||L c - R(c_k) d||²,

point-to-plane and point-to-point data terms (relative weight ``a``) and the
rotation-aware Laplacian prior of the fit (:mod:`cagetrack.fit.solver`): the rotations
``R`` of every cage vertex's one-ring (:class:`cagetrack.geom.rotations.OneRings`) at
the current cage ``c_k`` turn intrinsic differential coordinates ``d`` (the rest
``delta``, or those the tracker keeps from the previous frame). Positions are linear in
the cage, so with normals and rotations frozen this is linear least squares. ``lambda``
is scale-free, as the fit's weight is (:func:`cagetrack.fit.solver.effective_weight`
over the plane-weighted rows of H).

The point-to-plane part couples the three coordinates: its normal matrix is ``A^T A``
with ``A = [diag(sqrt(w) n_x) H, diag(sqrt(w) n_y) H, diag(sqrt(w) n_z) H]``, (s × 3n);
the other two terms are the same n × n matrix for every coordinate. Building and
factoring it is most of a step's cost, so :meth:`CageSystem.factor` and
:meth:`CageSystem.step` are apart: a step takes the exact gradient of the current
matches and a factor built earlier in the same level (inexact Newton), which converges
to the same minimizer.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg as la
import scipy.sparse as sp

from cagetrack.fit.solver import effective_weight
from cagetrack.geom.rotations import OneRings
from cagetrack.track.correspondences import Matches


class CageSystem:
    """The tracker's normal equations for one rig.

    Parameters
    ----------
    h : (s, n) float array
        Rows of H of the tracked samples.
    laplacian : (n, n) sparse matrix
        The rest cage's cotangent Laplacian.
    rest : (n, 3) float array, scene units
        The rest cage.
    faces : (k, 3) int array
        Its triangles.
    delta : (n, 3) float array, scene units
        Rest differential coordinates ``L @ rest``.
    """

    def __init__(self, h: np.ndarray, laplacian: sp.spmatrix, rest: np.ndarray,
                 faces: np.ndarray, delta: np.ndarray):
        self.h = np.asarray(h, dtype=np.float64)
        self.laplacian = sp.csr_matrix(laplacian)
        self.lap_normal = (self.laplacian.T @ self.laplacian).toarray()
        # effective_weight(hw, L, w) = w |hw|_F² / |L|_F²: |L|_F² once, not every factor.
        self._per_weight = effective_weight(np.ones((1, 1)), self.laplacian, 1.0)
        self.delta = np.asarray(delta, dtype=np.float64)
        self.rings = OneRings(rest, faces)

    def intrinsic(self, cage: np.ndarray) -> np.ndarray:
        """Differential coordinates of ``cage`` rotated back to the rest pose, (n, 3).

        ``R_k^T (L c)_k``, R_k the rotation of vertex k's one-ring from the rest cage:
        the rest ``delta`` for the rest cage, and unchanged by a rotation of any part.
        """
        rotations = self.rings.rotations(cage[None])[0]
        return np.einsum("nji,nj->ni", rotations, self.laplacian @ cage)

    def factor(self, matches: Matches, normals: np.ndarray, *, point_weight: float,
               prior_weight: float, rows: int | None = None) -> "Factor":
        """Factor the normal matrix for the matches' weights and the samples' normals.

        Parameters
        ----------
        matches : cagetrack.track.correspondences.Matches
        normals : (s, 3) float array
            Unit normals of the samples at the current cage.
        point_weight : float, keyword-only
            ``a`` >= 0: weight of the point-to-point terms against the point-to-plane ones.
        prior_weight : float, keyword-only
            Scale-free Laplacian weight, > 0 (scaled by the plane terms' weights).
        rows : int or None, keyword-only
            Build the data part from the first ``rows`` samples only, weighted up by
            ``s / rows``: the factor only preconditions the steps, and when the samples
            are in farthest-point order their first ones are an even subsample.
        """
        n, s = self.h.shape[1], self.h.shape[0]
        used = s if rows is None else min(rows, s)
        scale = s / used
        h = self.h[:used]
        hw = np.sqrt(scale * matches.plane_weight[:used])[:, None] * h          # (rows, n)
        lam = prior_weight * float(np.square(hw).sum()) * self._per_weight
        # float32 for the one large product: the factor only preconditions the steps,
        # whose gradients are float64 (halves the factor's time on crane).
        plane = np.empty((hw.shape[0], 3 * n), dtype=np.float32)
        for k in range(3):
            np.multiply(hw, normals[:used, k:k + 1], out=plane[:, k * n:(k + 1) * n],
                        casting="same_kind")
        system = (plane.T @ plane).astype(np.float64)
        hp = np.sqrt(scale * point_weight * matches.point_weight[:used])[:, None] * h
        iso = hp.T @ hp + lam * self.lap_normal
        for k in range(3):
            system[k * n:(k + 1) * n, k * n:(k + 1) * n] += iso
        return Factor(la.cho_factor(system), lam)

    def step(self, cage: np.ndarray, factor: "Factor", matches: Matches,
             normals: np.ndarray, *, point_weight: float,
             shape: np.ndarray | None = None) -> np.ndarray:
        """One Gauss-Newton step from ``cage``: ``c + N^-1 g``.

        ``g`` is the energy's exact descent direction at ``cage`` for these matches
        (normals and one-ring rotations frozen at ``cage``) and ``N`` the factored normal
        matrix: with ``N`` factored for these same matches and normals the step lands on
        the minimizer; with one factored earlier in the same level (similar weights) it
        is an inexact Newton step at a fraction of the cost, converging to the same
        minimizer.

        Parameters
        ----------
        cage : (n, 3) float array, scene units
        factor : Factor
        matches : cagetrack.track.correspondences.Matches
        normals : (s, 3) float array
            Unit normals of the samples at ``cage``.
        point_weight : float, keyword-only
        shape : (n, 3) float array or None, keyword-only
            Intrinsic differential coordinates the prior keeps (:meth:`intrinsic`, e.g.
            of the previous frame); the rest ``delta`` by default.

        Returns
        -------
        (n, 3) float64, scene units.
        """
        n = self.h.shape[1]
        x = self.h @ cage                                                  # (s, 3)
        along = np.einsum("ij,ij->i", normals, matches.plane_target - x)
        pull = (matches.plane_weight * along)[:, None] * normals
        pull += (point_weight * matches.point_weight)[:, None] * (matches.point_target - x)
        kept = self.delta if shape is None else shape
        prior = self.laplacian.T @ (self.rings.rotate(kept, cage[None])[0]
                                    - self.laplacian @ cage)
        g = self.h.T @ pull + factor.prior_weight * prior                # (n, 3)
        delta = la.cho_solve(factor.cholesky, g.T.reshape(-1))
        return cage + delta.reshape(3, n).T


@dataclass(frozen=True)
class Factor:
    """A factored normal matrix of :class:`CageSystem`.

    Attributes
    ----------
    cholesky : tuple
        ``scipy.linalg.cho_factor`` of the (3n × 3n) matrix, coordinate-major unknowns.
    prior_weight : float
        The effective (scaled) Laplacian weight it was built with.
    """

    cholesky: tuple
    prior_weight: float
