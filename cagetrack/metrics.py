"""Per-frame 3-D error measures of a regenerated mesh against the input frame (paper §7)."""

from __future__ import annotations

import numpy as np

from cagetrack.geometry import mesh_volume, unique_edges


def shape_errors(regenerated: np.ndarray, truth: np.ndarray, faces: np.ndarray) -> dict:
    """RMS and max vertex error, edge-length and volume variation, frame by frame.

    Parameters
    ----------
    regenerated : (F, m, 3) float array, scene units
        Meshes regenerated from the fitted cages (H · cage).
    truth : (F, m, 3) float array, scene units
        The input frames, same connectivity.
    faces : (f, 3) int array
        Shared triangles.

    Returns
    -------
    dict of (F,) float64 arrays:
        ``rms_error``: sqrt(mean_i |v_i - v*_i|^2), scene units;
        ``max_error``: max_i |v_i - v*_i|, scene units;
        ``edge_length_variation``: mean over edges of |l - l*| / l*;
        ``volume_variation``: (V - V*) / V*, signed.
    """
    r = np.asarray(regenerated, dtype=np.float64)
    t = np.asarray(truth, dtype=np.float64)
    if r.shape != t.shape or r.ndim != 3 or r.shape[2] != 3:
        raise ValueError(f"regenerated {r.shape} and truth {t.shape} must both be (F, m, 3)")
    dist = np.linalg.norm(r - t, axis=2)
    e = unique_edges(faces)
    length_r = np.linalg.norm(r[:, e[:, 0]] - r[:, e[:, 1]], axis=2)
    length_t = np.linalg.norm(t[:, e[:, 0]] - t[:, e[:, 1]], axis=2)
    vol_t = mesh_volume(t, faces)
    return {
        "rms_error": np.sqrt(np.mean(dist ** 2, axis=1)),
        "max_error": dist.max(axis=1),
        "edge_length_variation": np.mean(np.abs(length_r - length_t) / length_t, axis=1),
        "volume_variation": (mesh_volume(r, faces) - vol_t) / vol_t,
    }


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
