"""The tracker's Gauss-Newton steps: (3n × 3n) least squares in cage space.

Every data term of an iteration, whatever it comes from (a cloud's point-to-plane and
point-to-point matches, :mod:`cagetrack.track.correspondences`, or the silhouettes'
planes through the cameras' centres, :mod:`cagetrack.track.contours`), is a quadratic in
the tracked samples' positions ``x_i = H_i c``. Summed per sample they are one
:class:`Pull`: a symmetric 3 × 3 metric ``M_i`` and a force ``f_i = M_i (t_i - x_i)``
(``t_i`` the terms' combined target), so the energy of a cage ``c`` (n × 3) is

    sum_i (H_i c - t_i)^T M_i (H_i c - t_i) + lambda ||L c - R(c_k) d||²,

with the rotation-aware Laplacian prior of the fit (:mod:`cagetrack.fit.solver`): the
rotations ``R`` of every cage vertex's one-ring (:class:`cagetrack.geom.rotations.OneRings`)
at the current cage ``c_k`` turn intrinsic differential coordinates ``d`` (the rest
``delta``, or those the tracker keeps from the previous frame). Positions are linear in
the cage, so with the metrics, targets and rotations frozen this is linear least squares.
``lambda`` is scale-free, as the fit's weight is (:func:`cagetrack.fit.solver.effective_weight`
over the rows of H weighted by the plane terms' weights).

The normal matrix's (k, l) block is ``H^T diag(M[:, k, l]) H``: building and factoring it
is most of a step's cost, so :meth:`CageSystem.factor` and :meth:`CageSystem.step` are
apart: a step takes the exact gradient of the current terms and a factor built earlier in
the same level (inexact Newton), which converges to the same minimizer.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
from scipy.linalg import lapack

from cagetrack.fit.solver import effective_weight
from cagetrack.geom.rotations import OneRings

# The upper triangle of a 3 × 3 symmetric matrix, row by row.
_UPPER = ((0, 0), (0, 1), (0, 2), (1, 1), (1, 2), (2, 2))
_UPPER_FLAT = [3 * k + m for k, m in _UPPER]
# The strict lower triangle, rows and columns.
_LOWER = np.tril_indices(3, -1)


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
        self._row_norms = np.square(self.h).sum(axis=1)                # |H_i|²
        # float32 rows for the large products, the precision of the samples' positions
        # (:meth:`cagetrack.track.surface.TrackedSurface.evaluate`): half the memory
        # traffic of float64.
        self._h32 = np.ascontiguousarray(self.h, dtype=np.float32)
        self.delta = np.asarray(delta, dtype=np.float64)
        self.rings = OneRings(rest, faces)
        # Every cage edge once from each end (the one-ring it belongs to): rows c_j - c_k
        # of the edge prior (see :meth:`factor`'s ``edge_weight``), ``tail`` the k.
        undirected = self.rings.edges
        self.tail = np.concatenate([undirected[:, 0], undirected[:, 1]])
        head = np.concatenate([undirected[:, 1], undirected[:, 0]])
        rows = np.tile(np.arange(len(head)), 2)
        self.edge_op = sp.csr_matrix((np.repeat([1.0, -1.0], len(head)),
                                      (rows, np.concatenate([head, self.tail]))),
                                     shape=(len(head), self.h.shape[1]))
        self.edge_normal = (self.edge_op.T @ self.edge_op).toarray()
        self.rest_edges = self.edge_op @ np.asarray(rest, dtype=np.float64)
        self._per_edge = effective_weight(np.ones((1, 1)), self.edge_op, 1.0)

    def intrinsic(self, cage: np.ndarray) -> np.ndarray:
        """Differential coordinates of ``cage`` rotated back to the rest pose, (n, 3).

        ``R_k^T (L c)_k``, R_k the rotation of vertex k's one-ring from the rest cage:
        the rest ``delta`` for the rest cage, and unchanged by a rotation of any part.
        """
        rotations = self.rings.rotations(cage[None])[0]
        return np.einsum("nji,nj->ni", rotations, self.laplacian @ cage)

    def intrinsic_edges(self, cage: np.ndarray) -> np.ndarray:
        """Every directed cage edge ``c_j - c_k`` rotated back to the rest pose by its
        tail's one-ring rotation ``R_k^T``, (2e, 3): :attr:`rest_edges` for the rest cage."""
        rotations = self.rings.rotations(cage[None])[0]
        return np.einsum("eji,ej->ei", rotations[self.tail], self.edge_op @ cage)

    def factor(self, pull: "Pull", *, prior_weight: float, rows: np.ndarray | None = None,
               edge_weight: float = 0.0) -> "Factor":
        """Factor the normal matrix for the data terms' metrics.

        Parameters
        ----------
        pull : Pull
            The samples' data terms.
        prior_weight : float, keyword-only
            Scale-free Laplacian weight, >= 0 (scaled by the plane terms' weights).
        rows : (r,) int array or None, keyword-only
            Build the data part from these samples only (an even subsample, such as a
            farthest-point sampling's first ones), weighted up by ``s / r``: the factor
            only preconditions the steps.
        edge_weight : float, keyword-only
            Weight of the edge prior ``||D c - R(c) e||²`` (D the directed edges, ``e``
            their kept intrinsic vectors, :meth:`intrinsic_edges`), scale-free, >= 0,
            scaled as the Laplacian's (by ``|D|_F²`` instead of ``|L|_F²``). The Laplacian
            keeps only the sum of a one-ring's edges, so neighbouring one-rings may turn
            apart about a limb's axis (a twist, which silhouettes do not see) at little
            cost; every edge held in its one-ring's frame resists that shear.
        """
        n, s = self.h.shape[1], self.h.shape[0]
        rows = np.arange(s) if rows is None else np.asarray(rows, dtype=np.intp)
        scale = s / len(rows)
        norms = np.take(self._row_norms, rows)
        # With no plane term at all (nothing observed near the surface), the prior keeps
        # the scale of unit weights, so the step stays defined and leaves the cage.
        weighted = float(norms @ np.take(pull.scale, rows)) or float(norms.sum())
        lam = prior_weight * scale * weighted * self._per_weight
        mu = edge_weight * scale * weighted * self._per_edge
        metric = np.take(pull.metric.reshape(s, 9), rows, axis=0)[:, _UPPER_FLAT]
        # Only the rows with a data term add to the blocks (from silhouettes, the samples
        # off every camera's rim have none).
        live = np.flatnonzero(metric.any(axis=1))
        # float32 for the large products: the factor only preconditions the steps.
        h = np.take(self._h32, np.take(rows, live), axis=0)
        metric = (scale * np.take(metric, live, axis=0)).astype(np.float32)
        # All six blocks H^T diag(M_km) H in one matrix product: (n, 6n).
        blocks = h.T @ (h[:, None, :] * metric[:, :, None]).reshape(len(h), len(_UPPER) * n)
        # dpotrf reads the upper triangle only: the blocks above the diagonal, as they are.
        system = np.empty((3 * n, 3 * n))
        for b, (k, m) in enumerate(_UPPER):
            system[k * n:(k + 1) * n, m * n:(m + 1) * n] = blocks[:, b * n:(b + 1) * n]
        for k in range(3):
            system[k * n:(k + 1) * n, k * n:(k + 1) * n] += lam * self.lap_normal
            if mu:
                system[k * n:(k + 1) * n, k * n:(k + 1) * n] += mu * self.edge_normal
        # A Levenberg-Marquardt ridge, a millionth of the mean diagonal: where the terms
        # leave a motion undetermined (silhouettes that fix no translation along some
        # axis, the prior's null space) the step is zero instead of undefined.
        system[np.diag_indices(3 * n)] += 1e-6 * np.trace(system) / (3 * n)
        # LAPACK directly, as the step's dpotrs (scipy's cho_solve checks its inputs again
        # every step: 0.10 ms a solve against 0.07 ms).
        upper_factor, info = lapack.dpotrf(system, lower=False, clean=False, overwrite_a=True)
        if info:
            raise np.linalg.LinAlgError(f"the tracker's normal matrix is not positive "
                                        f"definite (LAPACK dpotrf info {info})")
        return Factor(upper_factor, lam, mu)

    def step(self, cage: np.ndarray, factor: "Factor", pull: "Pull", *,
             shape: np.ndarray | None = None, edges: np.ndarray | None = None
             ) -> np.ndarray:
        """One Gauss-Newton step from ``cage``: ``c + N^-1 g``.

        ``g`` is the energy's exact descent direction at ``cage`` for these data terms
        (their metrics, targets and the one-ring rotations frozen at ``cage``; the data
        part in float32 products, as the samples' positions are) and ``N``
        the factored normal matrix: with ``N`` factored for these same terms the step
        lands on the minimizer; with one factored earlier in the same level (similar
        weights) it is an inexact Newton step at a fraction of the cost, converging to
        the same minimizer.

        Parameters
        ----------
        cage : (n, 3) float array, scene units
        factor : Factor
        pull : Pull
            The data terms, with forces measured at ``cage``'s samples.
        shape : (n, 3) float array or None, keyword-only
            Intrinsic differential coordinates the prior keeps (:meth:`intrinsic`, e.g.
            of the previous frame); the rest ``delta`` by default.
        edges : (2e, 3) float array or None, keyword-only
            Intrinsic edge vectors the edge prior keeps (:meth:`intrinsic_edges`), if the
            factor has one; the rest edges by default.

        Returns
        -------
        (n, 3) float64, scene units.
        """
        n = self.h.shape[1]
        kept = self.delta if shape is None else shape
        g = (self._h32.T @ pull.force.astype(np.float32)).astype(np.float64)  # (n, 3)
        # Each prior only where it has a weight: from silhouettes alone the edges carry it.
        rotations = self.rings.rotations(cage[None])[0] if factor.edge_weight else None
        if factor.prior_weight:
            target = (self.rings.rotate(kept, cage[None])[0] if rotations is None
                      else np.einsum("nij,nj->ni", rotations, kept))
            g += factor.prior_weight * (self.laplacian.T @ (target - self.laplacian @ cage))
        if factor.edge_weight:
            along = np.einsum("eij,ej->ei", rotations[self.tail],
                              self.rest_edges if edges is None else edges)
            g += factor.edge_weight * (self.edge_op.T @ (along - self.edge_op @ cage))
        delta, _ = lapack.dpotrs(factor.cholesky, g.T.reshape(-1), lower=False)
        return cage + delta.reshape(3, n).T


@dataclass(frozen=True)
class Pull:
    """The data terms of one iteration, summed per tracked sample.

    Attributes
    ----------
    metric : (s, 3, 3) float64
        Symmetric positive semi-definite: the energy's Hessian in the sample's position.
    force : (s, 3) float64, scene units (times weight)
        ``M_i (t_i - x_i)``: half the energy's descent direction in the sample's position.
    scale : (s,) float64, >= 0
        The samples' plane terms' weights: what the prior's scale-free weight is
        measured against.
    """

    metric: np.ndarray
    force: np.ndarray
    scale: np.ndarray

    def __add__(self, other: "Pull") -> "Pull":
        return Pull(self.metric + other.metric, self.force + other.force,
                    self.scale + other.scale)

    def scaled(self, weight: float) -> "Pull":
        """The same terms with their weights times ``weight`` (>= 0)."""
        return Pull(weight * self.metric, weight * self.force, weight * self.scale)


def plane_pull(count: int, sample: np.ndarray, normal: np.ndarray, offset: np.ndarray,
               weight: np.ndarray) -> Pull:
    """Point-to-plane terms ``weight (normal·x_sample - (normal·x_sample + offset))²``.

    Parameters
    ----------
    count : int
        Number of tracked samples ``s``.
    sample : (r,) int array or None
        The sample each term pulls (any number of terms per sample); None: one term
        per sample, in order (``r = count``).
    normal : (r, 3) float array
        Unit normals of the planes.
    offset : (r,) float array, scene units
        Signed distance the sample should move along the normal to reach its plane.
    weight : (r,) float array, >= 0

    Returns
    -------
    Pull
    """
    wn = weight[:, None] * normal
    force = (weight * offset)[:, None] * normal
    if sample is None:
        metric = wn[:, :, None] * normal[:, None, :]
        metric[:, _LOWER[0], _LOWER[1]] = metric[:, _LOWER[1], _LOWER[0]]   # symmetric
        return Pull(metric=metric, force=force, scale=np.array(weight, dtype=np.float64))
    # The metric's six distinct entries, mirrored: three bincounts fewer.
    metric = np.empty((count, 3, 3))
    for k, m in _UPPER:
        metric[:, k, m] = np.bincount(sample, weights=wn[:, k] * normal[:, m], minlength=count)
        metric[:, m, k] = metric[:, k, m]
    return Pull(metric=metric,
                force=np.stack([np.bincount(sample, weights=force[:, k], minlength=count)
                                for k in range(3)], axis=1),
                scale=np.bincount(sample, weights=weight, minlength=count))


def point_pull(x: np.ndarray, target: np.ndarray, weight: np.ndarray) -> Pull:
    """Point-to-point terms ``weight |x_i - target_i|²``, one per sample.

    Parameters
    ----------
    x, target : (s, 3) float arrays, scene units
    weight : (s,) float array, >= 0

    Returns
    -------
    Pull, whose ``scale`` is zero (these terms do not set the prior's weight).
    """
    return Pull(metric=weight[:, None, None] * np.eye(3), force=weight[:, None] * (target - x),
                scale=np.zeros(len(weight)))


@dataclass(frozen=True)
class Factor:
    """A factored normal matrix of :class:`CageSystem`.

    Attributes
    ----------
    cholesky : (3n, 3n) float64
        The upper Cholesky factor of the (3n × 3n) matrix (LAPACK ``dpotrf``; the strict
        lower triangle is left over), coordinate-major unknowns.
    prior_weight : float
        The effective (scaled) Laplacian weight it was built with.
    edge_weight : float
        The effective edge prior's weight (0: none).
    """

    cholesky: np.ndarray
    prior_weight: float
    edge_weight: float = 0.0
