"""Frame-by-frame tracking of the cage from per-frame observations, in the cage subspace.

A frame's observations are a point cloud (a reconstruction of any topology), its
silhouettes' contours in every camera, or both. Each frame starts from a
constant-velocity prediction of the previous cages and is registered coarse to fine
(:func:`cagetrack.track.register.register`) on robust two-way matches with the cloud
and between the tracked surface's rim and the observed contours
(:class:`cagetrack.track.terms.FrameTerms`), under a rotation-aware prior that keeps
mostly the previous frame's intrinsic shape. A frame whose residual rises well above the
recent frames' is tracked again from the last cage without velocity and the better
attempt kept; one whose residual or silhouette misfit jumped counts as lost and is
searched for more widely (:meth:`Tracker.search`), and if even the best attempt is out
of line it is kept out of the next frames' prediction.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from functools import cached_property

import numpy as np

from cagetrack.geom.kdtree import KDTree
from cagetrack.geom.mesh import bbox_diagonal, unique_edges
from cagetrack.track.contour_terms import RimInsets
from cagetrack.track.contours import Contours, contour_views
from cagetrack.track.correspondences import Cloud
from cagetrack.track.monitor import SilhouetteGrid, misfit
from cagetrack.track.options import Level, TrackOptions
from cagetrack.track.quality import Judge, best
from cagetrack.track.reconstruction import pixel_footprint, prepare_points
from cagetrack.track.register import Prior, register
from cagetrack.track.restarts import STALE, cameras_up, turned
from cagetrack.track.schedule import WIDEST_GATE, schedule
from cagetrack.track.surface import TrackedSurface, farthest_point_subsample
from cagetrack.track.system import CageSystem
from cagetrack.track.terms import FrameTerms


@dataclass(frozen=True)
class Frame:
    """One frame's observations, prepared for :meth:`Tracker.track` (:meth:`Tracker.observe`).

    Attributes
    ----------
    cloud : Cloud or None
        Its reconstruction.
    contours : Contours or None
        Its silhouettes' contours in every camera.
    grid : SilhouetteGrid or None
        Its silhouettes on the monitor's grid (None: the fit is not measured).
    """

    cloud: Cloud | None = None
    contours: Contours | None = None
    grid: SilhouetteGrid | None = None


@dataclass
class FrameResult:
    """What tracking one frame gave.

    Attributes
    ----------
    cage : (n, 3) float64, scene units
    residual : float
        Truncated RMS distance of the frame's last matches to their planes at the first
        level's gate, scene units (:meth:`FrameTerms.at`).
    fit : float or None
        Mean over the cameras of the silhouettes' misfit
        (:func:`cagetrack.track.monitor.misfit`), share of the silhouette; None without
        silhouettes.
    lost : bool
        Whether the first attempt was out of line with the recent frames (its residual
        or its misfit jumped): the frame was then searched for more widely.
    retried : bool
        Whether the frame was tracked more than once.
    reliable : bool
        Whether the kept attempt is back in line with the recent frames; an unreliable
        frame is kept out of the next frames' prediction and prior.
    steps, factors, contour_matchings : int
        The frame's work, all attempts together: Gauss-Newton steps, normal matrices
        factored, matchings of the rims against the contours.
    levels : int
        Levels of its first attempt's coarse-to-fine schedule.
    miss : float or None
        The samples' largest distance from the frame's prediction to its cage, fraction
        of the template's bounding-box diagonal; None for an unreliable frame.
    """

    cage: np.ndarray
    residual: float
    fit: float | None = None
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
    edge : float
        The template's median edge length, scene units.
    """

    def __init__(self, rig, options: TrackOptions = TrackOptions()):
        self.options = options
        self.diagonal = bbox_diagonal(rig.template_vertices)
        chosen = farthest_point_subsample(rig.template_vertices, options.samples)
        # The samples in the order of a k-d tree's leaves, so that their k-d queries come
        # in space order; the normal matrix is built from the farthest-point sampling's
        # first ones, an even subsample.
        order = KDTree(rig.template_vertices[chosen]).leaf_order
        self.factor_rows = np.sort(np.argsort(order)[:options.factor_samples])
        self.surface = TrackedSurface(rig.weights, rig.template_vertices,
                                      rig.template_faces, chosen[order])
        at_rest = self.surface.points(rig.cage_vertices)
        self.spacing = float(np.median(KDTree(at_rest, fast=True).query(at_rest, k=2)[0][:, 1]))
        edges = unique_edges(np.asarray(rig.template_faces))
        v = np.asarray(rig.template_vertices, dtype=np.float64)
        self.edge = float(np.median(np.linalg.norm(v[edges[:, 0]] - v[edges[:, 1]], axis=1)))
        self._template = (rig.template_vertices, rig.template_faces)
        self._weights = np.asarray(rig.weights, dtype=np.float32)
        self.system = CageSystem(self.surface.h, rig.laplacian, rig.cage_vertices,
                                 rig.cage_faces, rig.delta)
        self.rest = np.asarray(rig.cage_vertices, dtype=np.float64)
        self.history: list[np.ndarray] = []
        self.latest: np.ndarray | None = None
        self.unreliable = 0
        self.residuals: list[float] = []
        self.misses: list[float] = []
        self.fits: list[float] = []
        self.early_fits: list[float] = []

    @cached_property
    def insets(self) -> RimInsets:
        """The samples' rim insets, made when a frame first has silhouettes."""
        return RimInsets.of_template(*self._template, self.surface.samples, self.spacing)

    def start(self, cages: list[np.ndarray], *, latest: np.ndarray | None = None,
              unreliable: int = 0, residuals: list[float] = (), misses: list[float] = (),
              fits: list[float] = (), early_fits: list[float] = ()) -> None:
        """Set the last reliable frames: their cages (oldest first, (n, 3) each; none: the
        rest cage), the last frame's cage if it was not reliable and how many frames in a
        row were not, and, to go on as if one run had tracked them, their
        :attr:`FrameResult.residual`, :attr:`~FrameResult.miss` and
        :attr:`~FrameResult.fit`, and the run's first reliable frames' fits (a previous
        chunk's :attr:`early_fits`)."""
        self.history = [np.asarray(c, dtype=np.float64) for c in cages][-2:]
        self.latest = None if latest is None else np.asarray(latest, dtype=np.float64)
        self.unreliable = int(unreliable) if latest is not None else 0
        self.residuals = [float(r) for r in residuals]
        self.misses = [float(m) for m in misses]
        self.fits = [float(f) for f in fits]
        self.early_fits = [float(f) for f in early_fits]

    def observe(self, *, points: np.ndarray | None = None, normals: np.ndarray | None = None,
                kind: str = "surface", masks: list[np.ndarray] | None = None,
                cameras: list = ()) -> Frame:
        """One frame's observations prepared for :meth:`track` (made ahead, while an
        earlier frame is tracked).

        Parameters
        ----------
        points, normals : (p, 3) float arrays or None, keyword-only
            The frame's reconstruction, scene units, and its unit normals if known.
        kind : {"surface", "visual_hull"}, keyword-only
            What the reconstruction is (:mod:`cagetrack.track.reconstruction`); a visual
            hull beside silhouette terms is left out at ``hull_weight`` 0.
        masks : list of (height, width) bool or None, keyword-only
            Its silhouettes in ``cameras`` (None: no silhouette terms, no misfit); they
            also drop the reconstruction's points that fall outside them. No silhouette
            terms either when ``silhouette_weight`` is 0.
        cameras : list of cagetrack.capture.cameras.Camera, keyword-only
        """
        cloud = contours = grid = None
        if masks is not None:
            template = self._template[0]
            if self.options.silhouette_weight > 0:
                contours = contour_views(masks, cameras, reference=template,
                                         sample_spacing=self.spacing)
            grid = SilhouetteGrid.build(masks, cameras, edge=self.edge, reference=template)
            grid = grid if grid.cameras else None
        # A hull without weight beside the silhouettes is not matched at all.
        hull = kind == "visual_hull"
        if points is not None and not (hull and contours is not None
                                       and self.options.hull_weight == 0):
            points, normals, oriented = prepare_points(points, normals, kind=kind,
                                                       masks=masks, cameras=cameras)
            # A hull is as precise as the silhouettes it was carved from.
            cloud = Cloud.build(points, normals, samples=self.options.data_samples,
                                seed=self.options.seed, oriented=oriented, one_sided=hull,
                                margin=pixel_footprint(points, cameras))
        return Frame(cloud=cloud, contours=contours, grid=grid)

    def predict(self, *, velocity: bool) -> np.ndarray:
        """The start of the next frame, (n, 3): constant velocity from the last two
        reliable cages."""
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

    def prior(self, *, surface: bool, recent: bool = True) -> Prior:
        """What the priors keep in the next frame: the rest cage's shape blended by
        ``temporal_shape`` with the last cage's (``recent`` False: the rest cage's
        alone); the edge prior's share only in frames without a surface cloud, which
        alone fixes a limb's twist."""
        share = 0.0 if surface else self.options.edge_prior
        beta = self.options.temporal_shape if recent else 0.0
        return Prior(shape=self._kept(self.system.delta, self.system.intrinsic, beta)
                     if share < 1 else None,
                     edges=self._kept(self.system.rest_edges, self.system.intrinsic_edges,
                                      beta) if share else None,
                     edge_share=share)

    def _kept(self, rest: np.ndarray, intrinsic, beta: float) -> np.ndarray:
        """``rest`` (the rest cage's differential coordinates, (n, 3), or edges, (2e, 3))
        blended by ``beta`` in [0, 1] with the same of the last cage (``intrinsic``)."""
        if not self.history or beta == 0:
            return rest
        return (1.0 - beta) * rest + beta * intrinsic(self.history[-1])

    def register(self, start: np.ndarray, frame: Frame, *,
                 levels: tuple[Level, ...] | None = None, extra_coarse: int = 0,
                 wide: bool = False, fresh: bool = False) -> FrameResult:
        """Coarse-to-fine registration of the cage to one frame's observations.

        Parameters
        ----------
        start : (n, 3) float array, scene units
        frame : Frame
        levels : tuple of Level or None, keyword-only
            The schedule (None: the options' ``levels``).
        extra_coarse : int, keyword-only
            Iterations added to the first level.
        wide : bool, keyword-only
            A lost frame's search: the silhouettes weigh ``wide_silhouettes`` times more.
        fresh : bool, keyword-only
            Trust only what cannot have gone astray with the track: the prior keeps the
            rest cage's shape alone (:meth:`prior`) and, in a frame with silhouettes, the
            reconstruction is left out (its nearest points may lie on another limb, a
            limb's outline is where the limb is); the residual is measured on both.
        """
        opts = self.options
        levels = opts.levels if levels is None else levels
        if wide:
            opts = replace(opts,
                           silhouette_weight=opts.silhouette_weight * opts.wide_silhouettes)

        def terms_of(cloud):
            return FrameTerms(cloud, frame.contours, options=opts,
                              samples=self.surface.samples.size, spacing=self.spacing,
                              residual_gate=opts.levels[0].gate * self.diagonal,
                              insets=lambda: self.insets)

        cloud = None if fresh and frame.contours is not None else frame.cloud
        terms = terms_of(cloud)
        surface = cloud is not None and not cloud.one_sided
        done = register(self.system, self.surface, start, terms,
                        self.prior(surface=surface, recent=not fresh),
                        levels, options=opts, diagonal=self.diagonal,
                        factor_rows=self.factor_rows, extra_coarse=extra_coarse)
        residual, matchings = done.residual, terms.matchings
        if cloud is not frame.cloud:
            both = terms_of(frame.cloud)
            residual = both.at(*self.surface.evaluate(done.cage),
                               levels[-1].gate * self.diagonal)[1]
            matchings += both.matchings
        fit = None if frame.grid is None else \
            float(np.mean(misfit(frame.grid, self._weights @ done.cage.astype(np.float32))))
        return FrameResult(cage=done.cage, residual=residual, fit=fit, steps=done.steps,
                           factors=done.factors, contour_matchings=matchings,
                           levels=len(levels))

    def judge(self) -> Judge:
        """The recent reliable frames, to judge the next one against."""
        opts = self.options
        return Judge(residuals=self.residuals[-opts.loss_window:],
                     fits=self.fits[-opts.loss_window:], early_fits=self.early_fits,
                     residual_floor=0.1 * opts.levels[-1].gate * self.diagonal,
                     retry_factor=opts.retry_factor, loss_factor=opts.loss_factor,
                     loss_fit=opts.loss_fit)

    def search(self, frame: Frame, start: np.ndarray, judge: Judge, attempts: list
               ) -> tuple[list, list]:
        """A lost frame's wide search, after ``attempts``: from the prediction ``start``
        and the last reliable cage (after more than ``STALE`` unreliable frames in a row,
        the last frame's cage), the schedule from the widest gate and the silhouettes
        weighted up (``register(wide=True)``), each start as usual and afresh
        (``fresh=True``: the rest shape and the silhouettes alone, which cannot have gone
        astray with the track); while all are lost, also from that cage turned about the
        cameras' vertical (:mod:`cagetrack.track.restarts`), each turn kept only if it is
        not lost. Returns the attempts to choose from and the turns set aside."""
        levels = schedule(self.options.levels, motion_gate=1.0, misses=[WIDEST_GATE])
        anchor = self.history[-1] if self.history else self.rest
        if self.latest is not None and self.unreliable > STALE:
            anchor = self.latest

        def from_each(starts):
            return [self.register(s, frame, levels=levels, wide=True, fresh=fresh)
                    for s in starts for fresh in (False, True)]

        found = from_each((start, anchor))
        up = cameras_up(frame.grid.cameras) if frame.grid is not None else None
        if up is None or not judge.lost((attempts + found)[best(attempts + found)]):
            return found, []
        turns = from_each(turned(anchor, up))
        return found + [a for a in turns if not judge.lost(a)], \
            [a for a in turns if judge.lost(a)]

    def track(self, frame: Frame) -> FrameResult:
        """Track the next frame and append it to the history.

        The first attempt starts from the prediction. An attempt out of line with the
        recent frames (:class:`cagetrack.track.quality.Judge`) is followed by one from
        the last frame's cage without velocity, with more coarse iterations; a lost one,
        also by a wide search (:meth:`search`), and the best attempt is kept
        (:func:`cagetrack.track.quality.best`). A frame still lost is kept out of the next
        frames' prediction and prior.
        """
        if frame.cloud is None and frame.contours is None:
            raise ValueError("a frame needs a cloud or contours to track from")
        opts, judge = self.options, self.judge()
        levels = self.schedule()
        start = self.predict(velocity=opts.velocity)
        attempts, discarded = [self.register(start, frame, levels=levels)], []
        first = attempts[0]
        if judge.suspicious(first):
            last = self.predict(velocity=False) if self.latest is None else self.latest
            attempts.append(self.register(last, frame, levels=levels,
                                          extra_coarse=2 * opts.levels[0].iterations))
            if judge.lost(first) and judge.lost(attempts[best(attempts)]):
                found, discarded = self.search(frame, start, judge, attempts)
                attempts += found
        made = attempts + discarded
        result = replace(
            attempts[best(attempts)], retried=len(made) > 1, lost=judge.lost(first),
            steps=sum(a.steps for a in made), factors=sum(a.factors for a in made),
            contour_matchings=sum(a.contour_matchings for a in made), levels=len(levels))
        result.reliable = not judge.lost(result)
        self.latest = None if result.reliable else result.cage
        self.unreliable = 0 if result.reliable else self.unreliable + 1
        if result.reliable:
            moved = np.sqrt(np.square(self.system.h @ (result.cage - start)).sum(axis=1))
            result.miss = float(moved.max()) / self.diagonal
            self.misses.append(result.miss)
            self.history = (self.history + [result.cage])[-2:]
            self.residuals.append(result.residual)
            if result.fit is not None:
                self.fits.append(result.fit)
                if len(self.early_fits) < opts.loss_window:
                    self.early_fits.append(result.fit)
        return result
