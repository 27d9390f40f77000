"""Robust weights for the constraints: a few wrong targets must not drag the cage.

Iteratively reweighted least squares with Huber's loss on each constraint's residual
length ``|v_i - H_i c|``: constraints within the threshold keep weight 1, those beyond
get ``threshold / |r|``, so their pull on the cage is bounded. The threshold is in units
of a robust per-frame scale (the median residual length), so it adapts to how well the
cage can follow the frame. Huber, not a redescending loss (Tukey's biweight): the
largest residuals of clean frames are real (parts the cage cannot follow), and rejecting
them outright costs far more than Huber's bounded pull.
"""

from __future__ import annotations

import numpy as np

LOSSES = ("l2", "huber")

# Median of the length of a 3-D standard normal vector (chi distribution, 3 degrees of
# freedom): turns the median residual length into a per-coordinate standard deviation.
_CHI3_MEDIAN = 1.5381722


def residual_scale(lengths: np.ndarray) -> np.ndarray:
    """Robust per-frame scale of residual lengths: median / 1.538 (a Gaussian's sigma).

    Parameters
    ----------
    lengths : (F, s) float array, scene units
        Residual length of every constraint in every frame.

    Returns
    -------
    (F, 1) float64, scene units.
    """
    r = np.asarray(lengths, dtype=np.float64)
    if r.ndim != 2:
        raise ValueError(f"lengths must be (F, s), got {r.shape}")
    return np.median(r, axis=1, keepdims=True) / _CHI3_MEDIAN


def huber_weights(lengths: np.ndarray, *, threshold: float) -> np.ndarray:
    """IRLS weights of Huber's loss: ``min(1, k / |r|)`` with ``k = threshold * scale``.

    Parameters
    ----------
    lengths : (F, s) float array, scene units
        Residual length of every constraint in every frame.
    threshold : float, keyword-only
        ``k`` in units of :func:`residual_scale`, > 0; 1.345 is the textbook value for
        Gaussian noise, larger values leave more of the good constraints at weight 1.

    Returns
    -------
    (F, s) float64 in (0, 1].
    """
    if not threshold > 0:
        raise ValueError(f"threshold must be > 0, got {threshold}")
    r = np.asarray(lengths, dtype=np.float64)
    k = threshold * residual_scale(r)
    return np.minimum(1.0, np.divide(k, r, out=np.ones_like(r), where=r > k))
