"""Frame-by-frame tracking of the cage from per-frame observations, in the cage subspace.

A frame's observations are a point cloud (a reconstruction of any topology), its
silhouettes' contours in every camera, or both. Each frame: a constant-velocity
prediction from the two previous cages, then Gauss-Newton iterations
(:class:`cagetrack.track.system.CageSystem`) on robust two-way correspondences with the
cloud (:func:`cagetrack.track.correspondences.match`) and between the tracked surface's
rim and the observed contours (:func:`cagetrack.track.contours.match_contours`), coarse to
fine: a wide gate and a stiff rotation-aware Laplacian prior first, so the first steps
move whole parts, then narrower gates and a softer prior for the detail. The cloud is
matched again every step; the contours' pairs are kept from step to step while the
samples moved little (``TrackOptions.contour_reuse``). The prior keeps mostly the
previous frame's intrinsic shape (``TrackOptions.temporal_shape``), not the rest shape: a
cloud fixes the surface along its normals only, and on crane the rest shape pulled the
vertices along the surface by 1 % of the diagonal within 25 frames.

A frame whose data residual rises well above the recent frames' (``retry_factor``) is
tracked again from the previous cage without velocity (the prediction may have thrown it
off) and with more iterations at the coarse level, and the better of the two is kept; a
frame whose residual jumped (``loss_factor``) counts as lost, and if even the better
attempt is out of line (a garbage reconstruction) it is not used to predict the next ones.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field
from functools import cached_property

import numpy as np
from pykdtree.kdtree import KDTree
from scipy.spatial import cKDTree

from cagetrack.geom.mesh import bbox_diagonal
from cagetrack.track.contours import Contours, ContourPairs, RimInsets, match_contours
from cagetrack.track.correspondences import Cloud, match
from cagetrack.track.nearest import NearestCache
from cagetrack.track.surface import TrackedSurface, farthest_point_subsample
from cagetrack.track.system import CageSystem, Pull


@dataclass(frozen=True)
class Level:
    """One stage of the coarse-to-fine schedule.

    Attributes
    ----------
    gate : float
        Correspondence gate, fraction of the template's bounding-box diagonal.
    prior_weight : float
        Scale-free weight of the rotation-aware Laplacian prior.
    iterations : int
        Gauss-Newton steps at this stage (at most, see ``TrackOptions.converged``).
    """

    gate: float
    prior_weight: float
    iterations: int


# The coarsest gate, fraction of the diagonal: half the figure's size already matches
# across the whole of it.
_WIDEST_GATE = 0.5


def _default_levels() -> tuple[Level, ...]:
    # The fine levels' steps are small (they start near the minimizer): two each do as
    # well as three (crane, 175 frames: 0.929 % RMS against 0.931 % from points; from
    # silhouettes alone within the run-to-run spread), at 15 % less time.
    return (Level(0.08, 3.0, 3), Level(0.04, 1.0, 3), Level(0.02, 0.3, 2),
            Level(0.01, 0.1, 2))


def auto_temporal_shape(*, clouds: bool) -> float:
    """``TrackOptions.temporal_shape`` by what the frames are tracked from.

    A cloud fixes the surface along its normals wherever it was seen, and the previous
    frame's shape is the better guess for the rest: 0.9. Silhouettes fix the rims only:
    most of the surface follows the prior alone frame after frame, and a firmer pull back
    to the rest shape bounds how far it drifts: 0.7 (crane from silhouettes alone, 3
    perturbed runs of 175 frames, before the rim insets: 1.89-1.91 % RMS at 0.7 against
    2.26-2.67 % at 0.9; with them, 0.5-0.8 all give 1.62-1.63 %; from clouds 0.93 % at 0.9
    against 1.09 % at 0.7).
    """
    return 0.9 if clouds else 0.7


@dataclass(frozen=True)
class TrackOptions:
    """How the tracker runs; every length is relative to the template's size.

    Attributes
    ----------
    samples : int
        Template vertices tracked (farthest-point subsample), >= 4.
    data_samples : int
        Data points matched data -> surface per iteration (a fixed random subsample of
        each frame's cloud), >= 1.
    factor_samples : int
        Samples the normal matrix is built from (the first ones in farthest-point order,
        weighted up), >= 4: it only preconditions the Gauss-Newton steps, whose
        gradients use every sample.
    levels : tuple of Level
        The coarse-to-fine schedule, for motion the prediction foresees to within its
        first gate (see ``motion_gate``).
    motion_gate : float
        Coarser levels go before ``levels`` (gates doubling from the first's, with its
        prior weight and iterations, up to half the diagonal) until the first gate is
        this many times the largest miss of the recent frames' predictions (``loss_window``
        reliable frames; the samples' largest distance from the prediction to the
        result), and one goes before them while a prediction has no velocity or no miss
        yet (a sequence's first two frames); >= 0, 0: ``levels`` alone. A gate smaller
        than the miss drops the matches of the limbs that moved most, and the prediction
        misses by more in faster motion or at a lower frame rate. Crane tracked at every
        second frame (15 fps), points + silhouettes: 5.24 % RMS, worst frame 10.3 %, with
        ``levels`` alone; 1.15 %, worst 1.78 % at 2. At every third, 10.9 % against 3.06 %.
        At 30 fps the misses stay under 4.4 % of the diagonal (a coarser level in about
        a fifth of the frames: the same RMS, 1.02 of the time); the procedural capsule,
        which bends 14 degrees a frame at 10 fps, 2.37-2.51 % against 3.69-3.72 %.
    point_weight : float
        Weight of the point-to-point terms against the point-to-plane ones, >= 0.
    min_normal_cosine : float
        Normal agreement gate, cosine of the largest angle between matched normals.
    balance : float
        Weight of the data -> surface matches against the surface -> data ones, > 0.
    scale_factor : float
        Geman-McClure scale as a fraction of the level's gate, > 0.
    velocity : bool
        Start each frame from a constant-velocity prediction.
    temporal_shape : float
        In [0, 1]: how much the Laplacian prior keeps the previous frame's intrinsic
        differential coordinates rather than the rest cage's. The data fix the surface
        along its normals only; along it (a limb sliding in its own skin) the prior
        decides, and the previous frame's shape is closer to this one's than the rest
        shape is (crane, 60 frames: 0.71 % RMS at 0.9, 0.75 % at 1, 1.12 % at 0).
    refactor : int
        Refactor the normal matrix every this many iterations of a level, >= 1; in
        between, steps reuse the level's last factorization (inexact Newton steps).
    converged : float
        A level ends early when a step moved no sample by more than this fraction of
        its gate, >= 0 (0: always its full iterations).
    silhouette_weight : float
        Weight of the silhouette terms (:func:`cagetrack.track.contours.match_contours`)
        in units of one sample's plane term: 1 gives them half the weight of a cloud's
        two directions, >= 0.
    edge_prior : float
        Share of every level's prior weight that goes, in frames without a cloud, to the
        edge prior instead of the Laplacian, in [0, 1]
        (:meth:`cagetrack.track.system.CageSystem.factor`): every cage edge kept in its
        one-ring's frame, where the Laplacian keeps the one-ring's sum, blended between
        rest and previous frame by ``temporal_shape`` as the Laplacian's. The Laplacian
        lets a limb's one-rings turn apart about its axis (a twist: the shears of the
        edges to the next and the previous ring cancel in the sum), which silhouettes do
        not see; the edges resist it (crane from silhouettes alone, 175 frames, 3
        perturbed runs: 1.61 % RMS, worst frame 2.46-2.52 % with the Laplacian alone;
        1.44-1.45 % (worst 2.3 %) with the edges at the levels' weights added to the
        Laplacian, 1.43 % with the Laplacian halved, 1.41 % (worst 2.24-2.28 %) with it
        at a tenth, a hundredth or none (1); the edges alone at half the levels' weights
        1.42-1.43 %, at twice 1.45 %; doubling the Laplacian instead, 1.57-1.58 %). With a
        cloud, which fixes the surface along its normals wherever it was seen, the edges
        only stiffen the fit (crane from points, and from points with silhouettes: 0.93 %
        RMS with the Laplacian alone, 1.02-1.04 % with the edges added), so frames with a
        cloud keep the Laplacian alone.
    rim_cosine : float
        A sample is on a camera's rim where its normal's cosine with the viewing ray is
        below this, in (0, 1]. A wide band keeps rim samples on every part's outline in
        every camera, and held at their insets (:class:`~cagetrack.track.contours.RimInsets`)
        the samples deep in the band fit as well as those on the rim (crane from
        silhouettes alone, 175 frames, 3 perturbed runs: 1.76-1.82 % RMS at 0.5,
        1.60-1.63 % at 0.7, 1.57-1.58 % at 0.85, 1.59-1.60 % at 1; before the insets,
        5-8 % at 0.3, where limbs lost their rims); with clouds 0.944 % at 0.5, 0.934 %
        at 0.7, 0.933 % at 0.85. A wider band has more rim samples to match: 0.7 takes
        1.17 times the time of 0.5 from silhouettes, 0.85 1.40 times.
    contour_reuse : float
        The silhouettes' pairs are kept from one step to the next (their terms measured
        again at the samples' new positions: distances, gates, robust weights) until some
        sample moved more than this many contour spacings since they were found, >= 0
        (0: found every step). The contours' k-d queries and gathers are three fifths of
        a step's matching, and within a level most steps move the samples by much less
        than a contour spacing. Crane, 175 frames, 2 runs each: points + silhouettes
        0.932-0.934 % RMS found every step, 0.934-0.938 % at 0.5, in 0.81 of the time a
        frame; silhouettes alone 1.41 % (worst frame 2.25 %) found every step, 1.41-1.42 %
        (2.21-2.25 %) at 0.25 in 0.89 of the time, 1.42-1.43 % (2.27-2.28 %) at 0.5 in
        0.84; the capture whose clouds have holes 1.0869 % at 0, 1.0866 % at 0.5. The
        procedural capsule through the workflow test (3 runs each, each with its own rig):
        4.7-5.5 % RMS and 1.7-1.9 % silhouette error at 0, 3.4-4.2 % and 1.1-1.3 % at 0.5
        (in session 11, on code that gated the surface -> data pairs by normals, it lost
        frames at 0.5); from its silhouettes alone 0.97 % at the last frame either way.
    retry_factor : float
        A frame whose data residual exceeds this multiple of the median of the recent
        frames' (``loss_window``; at least a tenth of the finest gate) is tracked again
        from the last cage without velocity, and the attempt with the lower residual is
        kept; > 1, and a lost frame (``loss_factor``) is always tracked again. A second
        start costs one more registration and can only lower the residual, so it is
        tried well before a frame counts as lost. From silhouettes alone a lost limb
        barely shows in the residual (crane, frames 85-89 of one run: 3-7.9 % error while
        the residual rose 1.26-1.5 times; 1.92 % RMS over the sequence at 1.5, 1.63 % at
        1.25, with 4 of 175 frames tracked again; from clouds no frame passes 1.25).
    loss_factor : float
        A frame is treated as lost when its first attempt's residual exceeds this multiple
        of that median, and kept out of the next frames' prediction when even the better
        attempt does, > 1.
    loss_window : int
        Recent frames for that median, >= 1.
    seed : int
        Seed of the data subsample.
    """

    samples: int = 1500
    data_samples: int = 2500
    factor_samples: int = 500
    levels: tuple[Level, ...] = field(default_factory=_default_levels)
    point_weight: float = 0.1
    min_normal_cosine: float = 0.5
    balance: float = 1.0
    scale_factor: float = 0.5
    velocity: bool = True
    temporal_shape: float = 0.9
    refactor: int = 3
    converged: float = 0.05
    silhouette_weight: float = 1.0
    edge_prior: float = 1.0
    rim_cosine: float = 0.7
    contour_reuse: float = 0.5
    retry_factor: float = 1.25
    loss_factor: float = 3.0
    loss_window: int = 10
    seed: int = 0
    motion_gate: float = 2.0

    def __post_init__(self):
        if int(self.samples) != self.samples or self.samples < 4:
            raise ValueError(f"samples must be an integer >= 4, got {self.samples}")
        if int(self.factor_samples) != self.factor_samples or self.factor_samples < 4:
            raise ValueError(f"factor_samples must be an integer >= 4, got "
                             f"{self.factor_samples}")
        if int(self.data_samples) != self.data_samples or self.data_samples < 1:
            raise ValueError(f"data_samples must be an integer >= 1, got {self.data_samples}")
        levels = tuple(lv if isinstance(lv, Level) else Level(**lv) for lv in self.levels)
        if not levels or any(not (lv.gate > 0 and lv.prior_weight > 0 and lv.iterations >= 1)
                             for lv in levels):
            raise ValueError("levels must be a non-empty list of (gate > 0, "
                             "prior_weight > 0, iterations >= 1)")
        object.__setattr__(self, "levels", levels)
        if not self.point_weight >= 0:
            raise ValueError(f"point_weight must be >= 0, got {self.point_weight}")
        if not -1 <= self.min_normal_cosine <= 1:
            raise ValueError(f"min_normal_cosine must be in [-1, 1], got "
                             f"{self.min_normal_cosine}")
        for name in ("balance", "scale_factor"):
            if not getattr(self, name) > 0:
                raise ValueError(f"{name} must be > 0, got {getattr(self, name)}")
        if not 0 <= self.temporal_shape <= 1:
            raise ValueError(f"temporal_shape must be in [0, 1], got {self.temporal_shape}")
        if int(self.refactor) != self.refactor or self.refactor < 1:
            raise ValueError(f"refactor must be an integer >= 1, got {self.refactor}")
        if not self.converged >= 0:
            raise ValueError(f"converged must be >= 0, got {self.converged}")
        if not self.silhouette_weight >= 0:
            raise ValueError(f"silhouette_weight must be >= 0, got {self.silhouette_weight}")
        if not 0 <= self.edge_prior <= 1:
            raise ValueError(f"edge_prior must be in [0, 1], got {self.edge_prior}")
        if not 0 < self.rim_cosine <= 1:
            raise ValueError(f"rim_cosine must be in (0, 1], got {self.rim_cosine}")
        if not self.contour_reuse >= 0:
            raise ValueError(f"contour_reuse must be >= 0, got {self.contour_reuse}")
        if not self.loss_factor > 1:
            raise ValueError(f"loss_factor must be > 1, got {self.loss_factor}")
        if not self.retry_factor > 1:
            raise ValueError(f"retry_factor must be > 1, got {self.retry_factor}")
        if int(self.loss_window) != self.loss_window or self.loss_window < 1:
            raise ValueError(f"loss_window must be an integer >= 1, got {self.loss_window}")
        if not self.motion_gate >= 0:
            raise ValueError(f"motion_gate must be >= 0, got {self.motion_gate}")

    def as_dict(self) -> dict:
        """JSON-serializable form (for the cages file's parameters)."""
        return asdict(self)


@dataclass
class _Silhouettes:
    """One frame's silhouette matching across its steps.

    Attributes
    ----------
    contours : Contours
    nearest : NearestCache
        The rim -> contour neighbours.
    keep : float
        The last pairs serve while no sample moved more than this since they were found,
        scene units (0: never).
    pairs : ContourPairs or None
        The last pairs found.
    found_at : (s, 3) float64 or None
        The samples when they were found, scene units.
    matchings : int
        How many times pairs were found.
    """

    contours: Contours
    nearest: NearestCache
    keep: float
    pairs: ContourPairs | None = None
    found_at: np.ndarray | None = None
    matchings: int = 0


@dataclass
class FrameResult:
    """What tracking one frame gave.

    Attributes
    ----------
    cage : (n, 3) float64, scene units
    residual : float
        Truncated RMS distance of the last matches (those of the frame's last step) to
        their planes at the first level's gate, scene units: the cloud's
        (:attr:`cagetrack.track.correspondences.Matches.residual`) and the silhouettes'
        (:attr:`cagetrack.track.contours.ContourMatches.residual`) combined as an RMS.
    lost : bool
        Whether the first attempt's residual jumped past ``loss_factor``.
    retried : bool
        Whether it passed ``retry_factor`` (the frame was tracked a second time).
    reliable : bool
        Whether the final residual is back in line with the recent frames'; an
        unreliable frame's cage is kept out of the next frames' prediction and prior.
    steps, factors, contour_matchings : int
        The frame's work, both attempts of a retried frame together: Gauss-Newton steps,
        normal matrices factored, and matchings of the rims against the contours (the
        steps between them reuse their pairs). Unlike times, these do not depend on the
        machine's load.
    levels : int
        Levels of its coarse-to-fine schedule (:meth:`Tracker.schedule`).
    miss : float or None
        The samples' largest distance from the frame's prediction to its cage, fraction
        of the template's bounding-box diagonal (``TrackOptions.motion_gate``); None for
        an unreliable frame.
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
    """Tracks a rig's cage through a sequence of point clouds.

    Parameters
    ----------
    rig : cagetrack.rig.Rig
        Uses ``weights``, ``template_vertices``, ``template_faces``, ``cage_vertices``,
        ``cage_faces``, ``laplacian`` and ``delta``.
    options : TrackOptions
    """

    def __init__(self, rig, options: TrackOptions = TrackOptions()):
        self.options = options
        self.diagonal = bbox_diagonal(rig.template_vertices)
        chosen = farthest_point_subsample(rig.template_vertices, options.samples)
        # The samples in the order of a k-d tree's leaves, so that the k-d queries they
        # make (the cloud's, the contours') come in space order and find the trees'
        # nodes in the cache; the normal matrix is built from the farthest-point
        # sampling's first ones, an even subsample (:meth:`CageSystem.factor`).
        order = cKDTree(rig.template_vertices[chosen]).indices
        samples = chosen[order]
        self.factor_rows = np.sort(np.argsort(order)[:options.factor_samples])
        self.surface = TrackedSurface(rig.weights, rig.template_vertices,
                                      rig.template_faces, samples)
        # Median distance between neighbouring samples.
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
        """The samples' rim insets, made when a frame first has silhouettes (0.17 s of a
        chunk's start-up on crane, which a track from clouds alone does not need)."""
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
        """The next frame's levels: ``levels`` after the coarser ones ``motion_gate`` asks
        for (see :class:`TrackOptions`)."""
        opts = self.options
        first = opts.levels[0]
        if not opts.motion_gate:
            return opts.levels
        foreseen = len(self.history) >= 2 and self.misses
        need = (opts.motion_gate * max(self.misses[-opts.loss_window:]) if foreseen
                else 2 * first.gate)
        coarse, gate = [], first.gate
        while gate < need and 2 * gate <= _WIDEST_GATE:
            gate *= 2
            coarse.insert(0, Level(gate, first.prior_weight, first.iterations))
        return tuple(coarse) + opts.levels

    def _kept(self, rest: np.ndarray, intrinsic) -> np.ndarray:
        """What the prior keeps this frame: ``rest`` (the rest cage's differential
        coordinates, (n, 3), or edges, (2e, 3)) blended by ``temporal_shape`` with the same
        of the last cage, rotated back to the rest pose (``intrinsic(cage)``)."""
        beta = self.options.temporal_shape
        if not self.history or beta == 0:
            return rest
        return (1.0 - beta) * rest + beta * intrinsic(self.history[-1])

    def cloud(self, points: np.ndarray, normals: np.ndarray | None = None) -> Cloud:
        """A frame's reconstruction, points (p, 3) in scene units with unit normals
        (p, 3) or None, prepared for :meth:`track` with this tracker's ``data_samples``
        and ``seed`` (it may be made ahead, while an earlier frame is tracked)."""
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
            The schedule (None: ``levels`` of the options; :meth:`track` gives
            :meth:`schedule`'s).
        extra_coarse : int, keyword-only
            Iterations added to the first level.
        """
        opts = self.options
        s = self.surface.samples.size
        rims = None
        if contours is not None:
            # A rim sample keeps its contour point across the frame's iterations while it
            # moved less than half the contour points' spacing (cagetrack.track.nearest:
            # crane, 175 frames, 0.98 of the time a frame from points and silhouettes and
            # 0.96 from silhouettes alone against a quarter, the same RMS).
            rims = _Silhouettes(
                contours, NearestCache(contours.tree, len(contours.projections) * s,
                                       tol=0.5 * contours.spacing),
                keep=opts.contour_reuse * contours.spacing)
        cage = np.asarray(start, dtype=np.float64).copy()
        # The edge prior where no cloud fixes a twist (see TrackOptions.edge_prior); what
        # each prior keeps, only if it has a share of the weight.
        edge_share = opts.edge_prior if cloud is None else 0.0
        shape = (self._kept(self.system.delta, self.system.intrinsic)
                 if edge_share < 1 else None)
        edges = (self._kept(self.system.rest_edges, self.system.intrinsic_edges)
                 if edge_share else None)
        x = None                              # the samples at ``cage``, once evaluated
        steps = factors = 0
        levels = opts.levels if levels is None else levels
        for k, level in enumerate(levels):
            gate = level.gate * self.diagonal
            factor = moved = None
            for i in range(level.iterations + (extra_coarse if k == 0 else 0)):
                if x is None:
                    x, nrm = self.surface.evaluate(cage)
                if moved is not None and np.abs(x - moved).max() < opts.converged * gate:
                    break              # no sample moved noticeably (x serves the next level)
                pull, residual = self._terms(x, nrm, cloud, rims, gate)
                if factor is None or i % opts.refactor == 0:
                    factor = self.system.factor(
                        pull, prior_weight=(1.0 - edge_share) * level.prior_weight,
                        rows=self.factor_rows, edge_weight=edge_share * level.prior_weight)
                    factors += 1
                cage = self.system.step(cage, factor, pull, shape=shape, edges=edges)
                steps += 1
                moved, x = x, None
        # The last step's residual: the finest level's steps are small (it ended
        # converged, or after steps within its gate), so it is the frame's to well within
        # the loss test's margins, at no further matching.
        return FrameResult(cage=cage, residual=residual, steps=steps, factors=factors,
                           contour_matchings=0 if rims is None else rims.matchings,
                           levels=len(levels))

    def _terms(self, x: np.ndarray, nrm: np.ndarray, cloud: Cloud | None,
               rims: _Silhouettes | None, gate: float) -> tuple[Pull, float]:
        """The data terms at the samples ``x`` (s, 3) with normals ``nrm`` at one gate,
        and their residual at the first level's gate (a frame lost by more than the finest
        gate still counts by how far it is): the RMS of the cloud's and the silhouettes'
        residuals."""
        opts = self.options
        coarse = opts.levels[0].gate * self.diagonal
        terms, residuals = [], []
        if cloud is not None:
            found = match(x, nrm, cloud, gate=gate, scale=opts.scale_factor * gate,
                          spacing=self.spacing, min_cosine=opts.min_normal_cosine,
                          balance=opts.balance, residual_gate=coarse)
            terms.append(found.pull(x, nrm, point_weight=opts.point_weight))
            residuals.append(found.residual)
        if rims is not None:
            if rims.pairs is not None and np.abs(x - rims.found_at).max() < rims.keep:
                seen = rims.pairs.terms(x, gate=gate, scale=opts.scale_factor * gate,
                                        residual_gate=coarse)
            else:
                seen = match_contours(rims.contours, x, nrm, gate=gate,
                                      scale=opts.scale_factor * gate,
                                      rim_cosine=opts.rim_cosine,
                                      min_cosine=opts.min_normal_cosine,
                                      weight=opts.silhouette_weight, insets=self.insets,
                                      nearest=rims.nearest, residual_gate=coarse)
                rims.pairs, rims.found_at = seen.pairs, x
                rims.matchings += 1
            terms.append(seen.pull)
            residuals.append(seen.residual)
        return sum(terms[1:], terms[0]), float(np.sqrt(np.mean(np.square(residuals))))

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
            first = result
            retry = self.register(self.predict(velocity=False), cloud, contours,
                                  levels=levels, extra_coarse=2 * opts.levels[0].iterations)
            if retry.residual < result.residual:
                result = retry
            result.retried, result.lost = True, first.residual > limit
            result.steps = first.steps + retry.steps
            result.factors = first.factors + retry.factors
            result.contour_matchings = first.contour_matchings + retry.contour_matchings
            result.reliable = result.residual <= limit
        if result.reliable:
            # How far the prediction was from the result: the samples' largest move.
            moved = np.sqrt(np.square(self.system.h @ (result.cage - start)).sum(axis=1))
            result.miss = float(moved.max()) / self.diagonal
            self.misses.append(result.miss)
            self.history = (self.history + [result.cage])[-2:]
            self.residuals.append(result.residual)
        return result
