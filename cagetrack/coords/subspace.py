"""The best any coordinates can do: projection of frames onto the span of H."""

from __future__ import annotations

import numpy as np


def subspace_projection(weights: np.ndarray, frames: np.ndarray) -> np.ndarray:
    """The frames' least-squares fit in span(H): the best any cage can do with these weights.

    Every vertex constrained, no regularization: the floor of the fit's error, and so the
    quality figure of a cage and its coordinates (the "cage subspace optimum").

    Parameters
    ----------
    weights : (m, n) float array
        Coordinates H of m points in a cage of n vertices (full column rank).
    frames : (t, m, 3) float array
        The points in t frames, scene units.

    Returns
    -------
    (t, m, 3) float64: ``H c_t`` with ``c_t`` the least-squares cage of frame t.
    """
    h = np.asarray(weights, dtype=np.float64)
    x = np.asarray(frames, dtype=np.float64)
    if h.ndim != 2 or x.ndim != 3 or x.shape[1:] != (h.shape[0], 3):
        raise ValueError(f"need (m, n) weights and (t, m, 3) frames, got {h.shape}, {x.shape}")
    q, _ = np.linalg.qr(h)
    stacked = x.transpose(1, 0, 2).reshape(h.shape[0], -1)                # (m, 3t)
    return (q @ (q.T @ stacked)).reshape(h.shape[0], x.shape[0], 3).transpose(1, 0, 2)

