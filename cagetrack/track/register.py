"""Coarse-to-fine registration of the cage to one frame's data terms."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from cagetrack.track.options import Level, TrackOptions
from cagetrack.track.surface import TrackedSurface
from cagetrack.track.system import CageSystem
from cagetrack.track.terms import FrameTerms


@dataclass(frozen=True)
class Prior:
    """What the priors keep in one frame (:meth:`CageSystem.step`) and how the levels'
    prior weight is shared between them.

    Attributes
    ----------
    shape : (n, 3) float64 or None
        Intrinsic differential coordinates the Laplacian keeps (None: it has no share).
    edges : (2e, 3) float64 or None
        Intrinsic edge vectors the edge prior keeps (None: it has no share).
    edge_share : float
        Share of each level's prior weight on the edges, in [0, 1].
    """

    shape: np.ndarray | None
    edges: np.ndarray | None
    edge_share: float


@dataclass(frozen=True)
class Registration:
    """The cage one registration ended at, its residual and its work.

    Attributes
    ----------
    cage : (n, 3) float64, scene units
    residual : float
        The last step's data residual (:meth:`FrameTerms.at`), scene units.
    steps, factors : int
        Gauss-Newton steps taken and normal matrices factored.
    """

    cage: np.ndarray
    residual: float
    steps: int
    factors: int


def register(system: CageSystem, surface: TrackedSurface, start: np.ndarray,
             terms: FrameTerms, prior: Prior, levels: tuple[Level, ...], *,
             options: TrackOptions, diagonal: float, factor_rows: np.ndarray,
             extra_coarse: int = 0) -> Registration:
    """Gauss-Newton steps from ``start`` (n, 3), scene units, level after level.

    Each level steps at most its ``iterations`` (plus ``extra_coarse`` at the first),
    ending early once a step moved no sample by more than ``options.converged`` of its
    gate; the normal matrix is factored every ``options.refactor`` steps and reused in
    between (inexact Newton). ``diagonal`` turns the levels' gates into scene units;
    ``factor_rows`` are the samples the normal matrix is built from.
    """
    cage = np.asarray(start, dtype=np.float64).copy()
    x = moved = None                  # the samples at ``cage``, and before the last step
    steps = factors = 0
    residual = np.inf
    for k, level in enumerate(levels):
        gate = level.gate * diagonal
        factor, moved = None, None
        for i in range(level.iterations + (extra_coarse if k == 0 else 0)):
            if x is None:
                x, normals = surface.evaluate(cage)
            if moved is not None and np.abs(x - moved).max() < options.converged * gate:
                break                 # converged; x serves the next level
            pull, residual = terms.at(x, normals, gate)
            if factor is None or i % options.refactor == 0:
                factor = system.factor(
                    pull, prior_weight=(1.0 - prior.edge_share) * level.prior_weight,
                    rows=factor_rows, edge_weight=prior.edge_share * level.prior_weight)
                factors += 1
            cage = system.step(cage, factor, pull, shape=prior.shape, edges=prior.edges)
            steps += 1
            moved, x = x, None
    # The last step's residual: the finest level's steps are small, so it is the
    # frame's to well within the loss test's margins, at no further matching.
    return Registration(cage=cage, residual=residual, steps=steps, factors=factors)
