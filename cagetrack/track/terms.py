"""One frame's data terms at any position of the tracked samples: the cloud's matches
and the silhouettes' rim pairs, the latter kept from step to step while the samples
moved little."""

from __future__ import annotations

import numpy as np

from cagetrack.track.contour_terms import ContourPairs, RimInsets, match_contours
from cagetrack.track.contours import Contours
from cagetrack.track.correspondences import Cloud, match
from cagetrack.track.nearest import NearestCache
from cagetrack.track.options import TrackOptions
from cagetrack.track.system import Pull


class FrameTerms:
    """The data terms of one frame's observations.

    Parameters
    ----------
    cloud : Cloud or None
        The frame's reconstruction.
    contours : Contours or None
        The frame's observed contours (None: no silhouette terms).
    options : TrackOptions
    samples : int
        Number of tracked samples.
    spacing : float
        Their median spacing, scene units.
    residual_gate : float
        Gate of the residual, scene units (the first level's): a frame lost by more
        than the finest gate still counts by how far it is.
    insets : callable() -> RimInsets
        The samples' rim insets, asked for only when there are contours.

    Attributes
    ----------
    matchings : int
        How many times the rims were matched against the contours.
    """

    def __init__(self, cloud: Cloud | None, contours: Contours | None, *,
                 options: TrackOptions, samples: int, spacing: float, residual_gate: float,
                 insets):
        self.cloud, self.contours, self.options = cloud, contours, options
        self.spacing, self.residual_gate = spacing, residual_gate
        self.matchings = 0
        self._pairs: ContourPairs | None = None
        self._found_at: np.ndarray | None = None
        if contours is not None:
            # A rim sample keeps its contour point while it moved less than half their
            # spacing; the pairs are kept while no sample moved ``contour_reuse`` spacings.
            self._insets: RimInsets = insets()
            self._nearest = NearestCache(contours.tree, len(contours.projections) * samples,
                                         tol=0.5 * contours.spacing)
            self._keep = options.contour_reuse * contours.spacing

    def at(self, x: np.ndarray, normals: np.ndarray, gate: float) -> tuple[Pull, float]:
        """The terms at samples ``x`` (s, 3) with unit ``normals`` (s, 3) for a level's
        ``gate`` (scene units), and their residual: the RMS of the cloud's and the
        silhouettes' residuals at the residual gate, each weighted as its terms are (a
        hull's by ``hull_weight`` where there are silhouettes), scene units."""
        opts = self.options
        scale = opts.scale_factor * gate
        terms, residuals, weights = [], [], []
        if self.cloud is not None:
            found = match(x, normals, self.cloud, gate=gate, scale=scale, spacing=self.spacing,
                          min_cosine=opts.min_normal_cosine, balance=opts.balance,
                          residual_gate=self.residual_gate)
            pull = found.pull(x, normals, point_weight=opts.point_weight)
            weight = opts.hull_weight if self.cloud.one_sided and self.contours else 1.0
            terms.append(pull.scaled(weight))
            residuals.append(found.residual)
            weights.append(weight)
        if self.contours is not None:
            if self._pairs is not None and np.abs(x - self._found_at).max() < self._keep:
                seen = self._pairs.terms(x, gate=gate, scale=scale,
                                         residual_gate=self.residual_gate)
            else:
                seen = match_contours(self.contours, x, normals, gate=gate, scale=scale,
                                      rim_cosine=opts.rim_cosine,
                                      min_cosine=opts.min_normal_cosine,
                                      weight=opts.silhouette_weight, insets=self._insets,
                                      nearest=self._nearest, residual_gate=self.residual_gate)
                self._pairs, self._found_at = seen.pairs, x
                self.matchings += 1
            terms.append(seen.pull)
            residuals.append(seen.residual)
            weights.append(1.0)
        residual = np.sqrt(np.dot(weights, np.square(residuals)) / sum(weights))
        return sum(terms[1:], terms[0]), float(residual)
