"""Frame-by-frame tracking of the cage from per-frame observations, in the cage subspace.

A frame's observations are a point cloud (a reconstruction of any topology), its
silhouettes' contours in every camera, or both. Each frame starts from a
constant-velocity prediction of the previous cages and is registered coarse to fine
(:func:`cagetrack.track.register.register`) on robust two-way matches with the cloud
and between the tracked surface's rim and the observed contours
(:class:`cagetrack.track.terms.FrameTerms`), under a rotation-aware prior that keeps
mostly the previous frame's intrinsic shape. A frame whose residual rises well above the
recent frames' is tracked again from the last cage without velocity and the better
attempt kept; one whose residual jumped counts as lost, and if even the better attempt
is out of line it is kept out of the next frames' prediction.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from functools import cached_property

import numpy as np
from pykdtree.kdtree import KDTree
from scipy.spatial import cKDTree

from cagetrack.geom.mesh import bbox_diagonal
from cagetrack.track.contour_terms import RimInsets
from cagetrack.track.contours import Contours
from cagetrack.track.correspondences import Cloud
from cagetrack.track.options import Level, TrackOptions
from cagetrack.track.register import Prior, Registration, register
from cagetrack.track.schedule import schedule
from cagetrack.track.surface import TrackedSurface, farthest_point_subsample
from cagetrack.track.system import CageSystem
from cagetrack.track.terms import FrameTerms


@dataclass
class FrameResult:
    """What tracking one frame gave.

    Attributes
    ----------
    cage : (n, 3) float64, scene units
    residual : float
        Truncated RMS distance of the frame's last matches to their planes at the first
        level's gate, scene units (:meth:`FrameTerms.at`).
    lost : bool
        Whether the first attempt's residual jumped past ``loss_factor``.
    retried : bool
        Whether it passed ``retry_factor`` (the frame was tracked a second time).
    reliable : bool
        Whether the final residual is back in line with the recent frames'; an
        unreliable frame is kept out of the next frames' prediction and prior.
    steps, factors, contour_matchings : int
        The frame's work, all attempts together: Gauss-Newton steps, normal matrices
        factored, matchings of the rims against the contours.
    levels : int
        Levels of its coarse-to-fine schedule.
    miss : float or None
        The samples' largest distance from the frame's prediction to its cage, fraction
        of the template's bounding-box diagonal; None for an unreliable frame.
    """

    cage: np.ndarray
    residual: float
    lost: bool = False
    retried: bool = False
    reliable: bool = True
    steps: int = 0
    factors: int = 0
    contour_matchings: int = 0
    levels: int = 0
    miss: float | None = None


class Tracker:
    """Tracks a rig's cage through a sequence of observations.

    Parameters
    ----------
    rig : cagetrack.rig.Rig
        Uses ``weights``, ``template_vertices``, ``template_faces``, ``cage_vertices``,
        ``cage_faces``, ``laplacian`` and ``delta``.
    options : TrackOptions

    Attributes
    ----------
    diagonal : float
        The template's bounding-box diagonal, scene units.
    spacing : float
        Median distance between neighbouring tracked samples at rest, scene units.
    """

    def __init__(self, rig, options: TrackOptions = TrackOptions()):
        self.options = options
        self.diagonal = bbox_diagonal(rig.template_vertices)
        chosen = farthest_point_subsample(rig.template_vertices, options.samples)
        # The samples in the order of a k-d tree's leaves, so that their k-d queries come
        # in space order; the normal matrix is built from the farthest-point sampling's
        # first ones, an even subsample.
        order = cKDTree(rig.template_vertices[chosen]).indices
        self.factor_rows = np.sort(np.argsort(order)[:options.factor_samples])
        self.surface = TrackedSurface(rig.weights, rig.template_vertices,
                                      rig.template_faces, chosen[order])
        at_rest = self.surface.points(rig.cage_vertices)
        self.spacing = float(np.median(KDTree(at_rest).query(at_rest, k=2)[0][:, 1]))
        self._template = (rig.template_vertices, rig.template_faces)
        self.system = CageSystem(self.surface.h, rig.laplacian, rig.cage_vertices,
                                 rig.cage_faces, rig.delta)
        self.rest = np.asarray(rig.cage_vertices, dtype=np.float64)
        self.history: list[np.ndarray] = []
        self.residuals: list[float] = []
        self.misses: list[float] = []

    @cached_property
    def insets(self) -> RimInsets:
        """The samples' rim insets, made when a frame first has silhouettes."""
        return RimInsets.of_template(*self._template, self.surface.samples, self.spacing)

    def start(self, cages: list[np.ndarray], *, residuals: list[float] = (),
              misses: list[float] = ()) -> None:
        """Set the last reliable frames: their cages (oldest first, (n, 3) each; none: the
        rest cage), and, to go on as if one run had tracked them, their
        :attr:`FrameResult.residual` and :attr:`FrameResult.miss` (a previous chunk's)."""
        self.history = [np.asarray(c, dtype=np.float64) for c in cages][-2:]
        self.residuals = [float(r) for r in residuals]
        self.misses = [float(m) for m in misses]

    def predict(self, *, velocity: bool) -> np.ndarray:
        """The start of the next frame, (n, 3): constant velocity from the last two cages."""
        if not self.history:
            return self.rest.copy()
        last = self.history[-1]
        if velocity and len(self.history) >= 2:
            return 2.0 * last - self.history[-2]
        return last.copy()

    def schedule(self) -> tuple[Level, ...]:
        """The next frame's levels (:func:`cagetrack.track.schedule.schedule`)."""
        opts = self.options
        foreseen = len(self.history) >= 2
        return schedule(opts.levels, motion_gate=opts.motion_gate,
                        misses=self.misses[-opts.loss_window:] if foreseen else None)

    def prior(self, *, clouds: bool) -> Prior:
        """What the priors keep in the next frame: the rest cage's shape blended by
        ``temporal_shape`` with the last cage's; the edge prior's share only in frames
        without a cloud, which fixes no twist."""
        share = 0.0 if clouds else self.options.edge_prior
        return Prior(shape=self._kept(self.system.delta, self.system.intrinsic)
                     if share < 1 else None,
                     edges=self._kept(self.system.rest_edges, self.system.intrinsic_edges)
                     if share else None,
                     edge_share=share)

    def _kept(self, rest: np.ndarray, intrinsic) -> np.ndarray:
        """``rest`` (the rest cage's differential coordinates, (n, 3), or edges, (2e, 3))
        blended by ``temporal_shape`` with the same of the last cage (``intrinsic``)."""
        beta = self.options.temporal_shape
        if not self.history or beta == 0:
            return rest
        return (1.0 - beta) * rest + beta * intrinsic(self.history[-1])

    def cloud(self, points: np.ndarray, normals: np.ndarray | None = None) -> Cloud:
        """A frame's reconstruction, points (p, 3) in scene units with unit normals
        (p, 3) or None, prepared for :meth:`track` (it may be made ahead, while an
        earlier frame is tracked)."""
        return Cloud.build(points, normals, samples=self.options.data_samples,
                           seed=self.options.seed)

    def register(self, start: np.ndarray, cloud: Cloud | None,
                 contours: Contours | None = None, *, levels: tuple[Level, ...] | None = None,
                 extra_coarse: int = 0) -> FrameResult:
        """Coarse-to-fine registration of the cage to one frame's observations.

        Parameters
        ----------
        start : (n, 3) float array, scene units
        cloud : Cloud or None
            The frame's reconstruction (:meth:`cloud`), if it has one.
        contours : Contours or None
            The frame's observed contours (None: no silhouette terms).
        levels : tuple of Level or None, keyword-only
            The schedule (None: the options' ``levels``).
        extra_coarse : int, keyword-only
            Iterations added to the first level.
        """
        opts = self.options
        levels = opts.levels if levels is None else levels
        terms = FrameTerms(cloud, contours, options=opts, samples=self.surface.samples.size,
                           spacing=self.spacing,
                           residual_gate=opts.levels[0].gate * self.diagonal,
                           insets=lambda: self.insets)
        done: Registration = register(
            self.system, self.surface, start, terms, self.prior(clouds=cloud is not None),
            levels, options=opts, diagonal=self.diagonal, factor_rows=self.factor_rows,
            extra_coarse=extra_coarse)
        return FrameResult(cage=done.cage, residual=done.residual, steps=done.steps,
                           factors=done.factors, contour_matchings=terms.matchings,
                           levels=len(levels))

    def track(self, cloud: Cloud | None = None, contours: Contours | None = None
              ) -> FrameResult:
        """Track the next frame and append it to the history.

        Parameters
        ----------
        cloud : Cloud or None
            The frame's reconstruction (:meth:`cloud`), if it has one.
        contours : Contours or None
            The frame's observed contours (:func:`cagetrack.track.contours.contour_views`).
        """
        if cloud is None and contours is None:
            raise ValueError("a frame needs a cloud or contours to track from")
        opts = self.options
        levels = self.schedule()
        start = self.predict(velocity=opts.velocity)
        result = self.register(start, cloud, contours, levels=levels)
        recent = self.residuals[-opts.loss_window:]
        # Residuals below a tenth of the finest gate all fit: no jump among them counts.
        floor = 0.1 * opts.levels[-1].gate * self.diagonal
        usual = max(float(np.median(recent)), floor) if recent else np.inf
        limit = opts.loss_factor * usual
        if result.residual > min(opts.retry_factor, opts.loss_factor) * usual:
            # The prediction may have thrown it off: start again from the last reliable
            # cage, with more coarse iterations, and keep the better of the two.
            retry = self.register(self.predict(velocity=False), cloud, contours,
                                  levels=levels, extra_coarse=2 * opts.levels[0].iterations)
            result = replace(
                min(result, retry, key=lambda r: r.residual), retried=True,
                lost=result.residual > limit, steps=result.steps + retry.steps,
                factors=result.factors + retry.factors,
                contour_matchings=result.contour_matchings + retry.contour_matchings)
            result.reliable = result.residual <= limit
        if result.reliable:
            moved = np.sqrt(np.square(self.system.h @ (result.cage - start)).sum(axis=1))
            result.miss = float(moved.max()) / self.diagonal
            self.misses.append(result.miss)
            self.history = (self.history + [result.cage])[-2:]
            self.residuals.append(result.residual)
        return result
