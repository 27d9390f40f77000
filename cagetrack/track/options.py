"""The tracker's settings: the coarse-to-fine levels and :class:`TrackOptions`."""

from __future__ import annotations

from dataclasses import asdict, dataclass, field, fields

from cagetrack import settings

# The workflow's track settings: the defaults and bounds of the TrackOptions of their names.
_SETTINGS = settings.block_defaults("track")


@dataclass(frozen=True)
class Level:
    """One stage of the coarse-to-fine schedule.

    Attributes
    ----------
    gate : float
        Correspondence gate, fraction of the template's bounding-box diagonal, > 0.
    prior_weight : float
        Scale-free weight of the rotation-aware Laplacian prior, > 0.
    iterations : int
        Gauss-Newton steps at this stage (at most, see ``TrackOptions.converged``), >= 1.
    """

    gate: float
    prior_weight: float
    iterations: int


def _default_levels() -> tuple[Level, ...]:
    return (Level(0.08, 3.0, 3), Level(0.04, 1.0, 3), Level(0.02, 0.3, 2),
            Level(0.01, 0.1, 2))


def auto_settings(*, clouds: bool) -> dict:
    """The values of the track settings that can be ``auto`` (``samples``,
    ``temporal_shape``), by what the frames are tracked from.

    With reconstructions, which fix the surface wherever it was seen: 1500 samples and
    0.9 of the previous frame's shape. From silhouettes alone, which fix only the rims:
    twice the samples (only those on a rim see data, so a contour gets as many as with a
    cloud) and 0.8, the rest shape bounding the drift elsewhere.
    """
    return {"samples": 1500, "temporal_shape": 0.9} if clouds else \
        {"samples": 3000, "temporal_shape": 0.8}


@dataclass(frozen=True)
class TrackOptions:
    """How the tracker runs; every length is a fraction of the template's diagonal.

    A field named like a setting of the workflow's ``track`` block has its default and
    bounds (out of bounds: :class:`~cagetrack.errors.InputError`, a ``ValueError``);
    ``samples`` and ``temporal_shape`` are numbers, :func:`auto_settings` gives the
    settings' ``auto``.

    Attributes
    ----------
    samples : int
        Template vertices tracked (farthest-point subsample), >= 4.
    data_samples : int
        Points of each frame's cloud matched data -> surface (a fixed random subsample),
        >= 1.
    factor_samples : int
        Samples the normal matrix is built from (the first in farthest-point order,
        weighted up; it only preconditions the steps), >= 4.
    levels : tuple of Level
        The coarse-to-fine schedule for motion the prediction foresees to within its
        first gate.
    motion_gate : float
        Coarser levels (gates doubling from the first's, up to half the diagonal) go
        before ``levels`` until the first gate is this many times the recent frames'
        largest prediction miss; one goes before them while the prediction has no
        velocity yet. >= 0; 0: ``levels`` alone.
    point_weight : float
        Weight of the point-to-point terms against the point-to-plane ones, >= 0.
    min_normal_cosine : float
        Cosine of the largest angle between matched normals, in [-1, 1].
    hull_weight : float
        Weight of a visual hull's one-sided terms and residual against the silhouettes'
        in frames that have both, >= 0 (0: the hull adds nothing to the silhouettes it
        was carved from; its concave creases pull samples inside it further in). Without
        silhouettes a hull's terms weigh as a surface's.
    balance : float
        Weight of the data -> surface matches against the surface -> data ones, > 0.
    scale_factor : float
        Geman-McClure scale as a fraction of the level's gate, > 0.
    velocity : bool
        Start each frame from a constant-velocity prediction.
    temporal_shape : float
        Share of the previous frame's intrinsic shape (against the rest cage's) that
        the priors keep, in [0, 1].
    refactor : int
        Refactor the normal matrix every this many steps of a level (inexact Newton
        steps in between), >= 1.
    converged : float
        A level ends when a step moved no sample by more than this fraction of its
        gate, >= 0 (0: always its full iterations).
    silhouette_weight : float
        Weight of the silhouette terms in units of one sample's plane term, >= 0.
    edge_prior : float
        In frames without a cloud, the share of each level's prior weight given to
        every cage edge kept in its one-ring's frame rather than to the Laplacian,
        in [0, 1]: the Laplacian lets a limb twist about its axis, which silhouettes
        do not see.
    rim_cosine : float
        A sample is on a camera's rim where its normal's cosine with the viewing ray
        is below this, in (0, 1].
    contour_reuse : float
        The silhouettes' pairs are kept from step to step until some sample moved this
        many contour spacings since they were found, >= 0 (0: found every step).
    retry_factor : float
        A frame whose data residual exceeds this multiple of the recent frames' median
        is tracked again from the last cage without velocity, and the better attempt
        kept, > 1.
    loss_factor : float
        A frame whose residual exceeds this multiple of that median is lost, and
        searched for more widely; it is kept out of the next frames' prediction if the
        best attempt is lost too, > 1.
    loss_fit : float
        A frame whose silhouette misfit (:func:`cagetrack.track.monitor.misfit`) is this
        share of the silhouette above the recent frames' median (or
        :data:`~cagetrack.track.quality.SPREAD` robust standard deviations of their
        misfits, if more) is lost, and searched for more widely; half as much, tracked
        again, > 0.
    wide_silhouettes : float
        In a wide search, the silhouette terms weigh this many times more, >= 1: unlike
        the reconstruction's nearest points, the outline of a limb that was left behind
        is in the right place.
    loss_window : int
        Recent frames for those medians, >= 1.
    seed : int
        Seed of the data subsample.

    References
    ----------
    The settings' measured effect on the benchmark captures: ``docs/benchmarks.md``,
    section "Tracking".
    """

    samples: int = auto_settings(clouds=True)["samples"]
    data_samples: int = 2500
    factor_samples: int = 500
    levels: tuple[Level, ...] = field(default_factory=_default_levels)
    point_weight: float = 0.1
    min_normal_cosine: float = 0.5
    balance: float = 1.0
    hull_weight: float = 0.0
    scale_factor: float = 0.5
    velocity: bool = _SETTINGS["velocity"]
    temporal_shape: float = auto_settings(clouds=True)["temporal_shape"]
    refactor: int = 3
    converged: float = 0.05
    silhouette_weight: float = _SETTINGS["silhouette_weight"]
    edge_prior: float = _SETTINGS["edge_prior"]
    rim_cosine: float = 0.7
    contour_reuse: float = 0.5
    retry_factor: float = 1.25
    loss_factor: float = _SETTINGS["loss_factor"]
    loss_fit: float = 0.01
    wide_silhouettes: float = 3.0
    loss_window: int = 10
    seed: int = 0
    motion_gate: float = _SETTINGS["motion_gate"]

    def __post_init__(self):
        levels = tuple(lv if isinstance(lv, Level) else Level(**lv) for lv in self.levels)
        if not levels or any(not (lv.gate > 0 and lv.prior_weight > 0 and lv.iterations >= 1)
                             for lv in levels):
            raise ValueError("levels must be a non-empty list of (gate > 0, "
                             "prior_weight > 0, iterations >= 1)")
        object.__setattr__(self, "levels", levels)
        settings.check("track", {f.name: getattr(self, f.name) for f in fields(self)
                                 if f.name in _SETTINGS})
        for name in auto_settings(clouds=True):
            if isinstance(getattr(self, name), str):
                raise ValueError(f"{name} must be a number, got {getattr(self, name)!r} "
                                 "(auto_settings gives the setting's auto)")
        for name, low in (("factor_samples", 4), ("data_samples", 1), ("refactor", 1),
                          ("loss_window", 1)):
            value = getattr(self, name)
            if int(value) != value or value < low:
                raise ValueError(f"{name} must be an integer >= {low}, got {value}")
        for name, ok, bound in (
                ("point_weight", lambda v: v >= 0, ">= 0"),
                ("min_normal_cosine", lambda v: -1 <= v <= 1, "in [-1, 1]"),
                ("balance", lambda v: v > 0, "> 0"),
                ("hull_weight", lambda v: v >= 0, ">= 0"),
                ("scale_factor", lambda v: v > 0, "> 0"),
                ("converged", lambda v: v >= 0, ">= 0"),
                ("rim_cosine", lambda v: 0 < v <= 1, "in (0, 1]"),
                ("contour_reuse", lambda v: v >= 0, ">= 0"),
                ("retry_factor", lambda v: v > 1, "> 1"),
                ("loss_fit", lambda v: v > 0, "> 0"),
                ("wide_silhouettes", lambda v: v >= 1, ">= 1")):
            if not ok(getattr(self, name)):
                raise ValueError(f"{name} must be {bound}, got {getattr(self, name)}")

    def as_dict(self) -> dict:
        """JSON-serializable form (for the cages file's parameters)."""
        return asdict(self)
