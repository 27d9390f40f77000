"""Optional temporal coherence: smooth the fitted cages along time.

The per-frame fits ``ĉ_t`` of eq. 3 are replaced by the minimizer of

    sum_t ||A (c_t - ĉ_t)||^2 + weight * sum_t ||A (c_{t+1} - c_t)||^2,

where ``A = [sqrt(w) L; H_S]`` is the stacked matrix of eq. 3, i.e. the frames' own
energies plus a penalty on how much the constrained points and the cage's differential
coordinates change from frame to frame. Measuring the change with the same ``A`` makes
the problem separate: ``c = (I + weight T)^-1 ĉ`` per cage coordinate, with ``T`` the
path Laplacian of the frames, one tridiagonal solve. For the linear fit this is exactly
the joint least-squares fit of all frames with the temporal term. ``weight`` is
dimensionless, about the square of the smoothing length in frames.

The smoother's impulse response decays like ``r^|d|`` (:func:`halo`), so a chunk of
frames is smoothed exactly enough by fitting ``halo`` extra frames on each side: chunked
jobs and a single-frame rerun agree with smoothing the whole sequence at once to
``tolerance`` of the motion, and frame jobs stay independent.
"""

from __future__ import annotations

import numpy as np
from scipy.linalg import solve_banded


def _check_weight(weight: float) -> float:
    weight = float(weight)
    if not weight >= 0:
        raise ValueError(f"weight must be >= 0, got {weight}")
    return weight


def halo(*, weight: float, tolerance: float = 1e-6) -> int:
    """Extra frames on each side of a chunk so chunked smoothing matches the whole sequence.

    Parameters
    ----------
    weight : float, keyword-only
        Temporal weight, >= 0 (0: no smoothing, no halo).
    tolerance : float, keyword-only
        Wanted relative agreement, in (0, 1).

    Returns
    -------
    int: the smallest ``h`` with ``r^h <= tolerance``, ``r`` the decay per frame.
    """
    weight = _check_weight(weight)
    if not 0 < tolerance < 1:
        raise ValueError(f"tolerance must be in (0, 1), got {tolerance}")
    if weight == 0:
        return 0
    # r: the root in (0, 1) of weight r^2 - (1 + 2 weight) r + weight = 0.
    r = (1 + 2 * weight - np.sqrt(1 + 4 * weight)) / (2 * weight)
    return int(np.ceil(np.log(tolerance) / np.log(r)))


def window(positions: np.ndarray, count: int, *, weight: float) -> np.ndarray:
    """Positions to fit for the wanted ones: each with ``halo(weight)`` neighbours a side.

    Parameters
    ----------
    positions : (F,) int array
        Wanted positions in the sequence (0-based indices into its frame list).
    count : int
        Length of the sequence.
    weight : float, keyword-only
        Temporal weight.

    Returns
    -------
    (G,) int64, sorted, unique, within ``0..count-1``, containing ``positions``.
    """
    p = np.asarray(positions, dtype=np.int64)
    if p.ndim != 1 or p.size == 0 or p.min() < 0 or p.max() >= count:
        raise ValueError(f"positions must be a non-empty (F,) array in 0..{count - 1}, got {p}")
    h = halo(weight=weight)
    spread = (p[:, None] + np.arange(-h, h + 1)).ravel()
    return np.unique(spread[(spread >= 0) & (spread < count)])


def smooth_in_time(cages: np.ndarray, positions: np.ndarray, *, weight: float) -> np.ndarray:
    """Temporally smoothed cages: ``(I + weight T)^-1 ĉ`` on every run of consecutive frames.

    Parameters
    ----------
    cages : (F, n, 3) float array, scene units
        Per-frame fits, in sequence order.
    positions : (F,) int array
        Their positions in the sequence, increasing; a gap separates independent runs.
    weight : float, keyword-only
        Temporal weight, >= 0; 0 returns the cages unchanged.

    Returns
    -------
    (F, n, 3) float64, scene units.
    """
    c = np.asarray(cages, dtype=np.float64)
    p = np.asarray(positions, dtype=np.int64)
    weight = _check_weight(weight)
    if c.ndim != 3 or c.shape[2] != 3:
        raise ValueError(f"cages must be (F, n, 3), got {c.shape}")
    if p.shape != (c.shape[0],) or (np.diff(p) <= 0).any():
        raise ValueError(f"positions must be ({c.shape[0]},) and increasing, got {p}")
    if weight == 0:
        return c.copy()
    out = np.empty_like(c)
    starts = np.flatnonzero(np.diff(p, prepend=p[0] - 2) != 1)
    for a, b in zip(starts, np.append(starts[1:], p.size)):
        f = b - a
        degree = np.full(f, 2.0)
        degree[0] -= 1                                 # free ends: one neighbour each
        degree[-1] -= 1                                # (a lone frame: none)
        banded = np.zeros((3, f))
        banded[0, 1:] = banded[2, :-1] = -weight
        banded[1] = 1 + weight * degree
        out[a:b] = solve_banded((1, 1), banded, c[a:b].reshape(f, -1)).reshape(f, -1, 3)
    return out
