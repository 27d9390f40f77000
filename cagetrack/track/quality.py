"""How well a frame was tracked, against the recent frames: its data residual and its
silhouettes' misfit (:mod:`cagetrack.track.monitor`), both measured without ground
truth."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

# Misfits below this share of the silhouette all fit: the grid's own noise.
FIT_FLOOR = 0.002
# Two attempts whose misfits differ by less than this share are told apart by their
# residuals.
_FIT_TIE = 0.0025
# A misfit is out of line beyond this many robust standard deviations of the recent
# reliable frames' misfits (noisy silhouettes vary from frame to frame), and beyond
# ``loss_fit``; the spread needs at least SPREAD_FRAMES frames.
SPREAD = 4.0
SPREAD_FRAMES = 5


@dataclass(frozen=True)
class Judge:
    """The recent reliable frames' residuals and misfits, and what counts as out of line.

    A residual is measured against its recent median (at least ``residual_floor``), a
    misfit against its recent median (at least :data:`FIT_FLOOR`), by a margin that
    grows with the recent misfits' spread. Before any reliable frame, nothing is out
    of line.

    Attributes
    ----------
    residuals : list of float
        Recent reliable frames' residuals, scene units.
    fits : list of float
        Their misfits (frames with silhouettes only).
    early_fits : list of float
        The misfits of the run's first reliable frames, which start from the template:
        a misfit is measured against the lower of their median and the recent one, so
        that a track that degrades slowly does not make its misfit the usual.
    residual_floor : float
        Residuals below this all fit, scene units.
    retry_factor, loss_factor : float
        A residual above these multiples of the recent median is suspicious, lost.
    loss_fit : float
        A misfit this far above the recent median (share of the silhouette), or
        :data:`SPREAD` robust standard deviations of the recent misfits if more, is
        lost; half as far, suspicious.
    """

    residuals: list
    fits: list
    early_fits: list
    residual_floor: float
    retry_factor: float
    loss_factor: float
    loss_fit: float

    def _usual(self) -> tuple[float, float, float]:
        """The usual residual and misfit, and the misfit's margin (inf: no baseline)."""
        res = max(float(np.median(self.residuals)), self.residual_floor) \
            if self.residuals else np.inf
        fits = [float(np.median(f)) for f in (self.fits, self.early_fits) if f]
        if not fits:
            return res, FIT_FLOOR, np.inf
        margin = self.loss_fit
        if len(self.fits) >= SPREAD_FRAMES:
            recent = np.asarray(self.fits, dtype=np.float64)
            spread = 1.4826 * float(np.median(np.abs(recent - np.median(recent))))
            margin = max(margin, SPREAD * spread)
        return res, max(min(fits), FIT_FLOOR), margin

    def suspicious(self, attempt) -> bool:
        """Whether an attempt (with ``residual`` and ``fit``, as
        :class:`~cagetrack.track.tracker.FrameResult`) should be followed by another."""
        res, fit, margin = self._usual()
        factor = min(self.retry_factor, self.loss_factor)
        return attempt.residual > factor * res or (
            attempt.fit is not None and attempt.fit > fit + 0.5 * margin)

    def lost(self, attempt) -> bool:
        """Whether an attempt is out of line with the recent frames."""
        res, fit, margin = self._usual()
        return attempt.residual > self.loss_factor * res or (
            attempt.fit is not None and attempt.fit > fit + margin)


def best(attempts: list) -> int:
    """Index of the best of several attempts at one frame (objects with ``residual`` and
    ``fit``): the lowest misfit, unless another's is within a quarter of a per cent of
    the silhouette and its residual lower; the lowest residual without silhouettes."""
    fits = [a.fit for a in attempts]
    if any(f is None for f in fits):
        return int(np.argmin([a.residual for a in attempts]))
    close = [k for k, f in enumerate(fits) if f <= min(fits) + _FIT_TIE]
    return min(close, key=lambda k: attempts[k].residual)
