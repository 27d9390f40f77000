"""Per-frame 3-D error measures of a regenerated mesh against the input frame (paper §7).
"""

from __future__ import annotations

import numpy as np

from cagetrack.geom.mesh import degenerate_edges, edge_lengths, mesh_volume, unique_edges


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
    dict of (F,) arrays:
        ``rms_error``: sqrt(mean_i |v_i - v*_i|^2), scene units;
        ``max_error``: max_i |v_i - v*_i|, scene units;
        ``edge_length_variation``: mean of |l - l*| / l* over the edges whose truth
        length l* is not zero (:func:`cagetrack.geom.mesh.degenerate_edges`), 0 if none is;
        ``degenerate_edges``: int64, the edges left out of it;
        ``volume_variation``: (V - V*) / V*, signed (degenerate faces add no volume).
    """
    r = np.asarray(regenerated, dtype=np.float64)
    t = np.asarray(truth, dtype=np.float64)
    if r.shape != t.shape or r.ndim != 3 or r.shape[2] != 3:
        raise ValueError(f"regenerated {r.shape} and truth {t.shape} must both be (F, m, 3)")
    dist = np.linalg.norm(r - t, axis=2)
    e = unique_edges(faces)
    length_r, length_t = edge_lengths(r, e), edge_lengths(t, e)
    skip = degenerate_edges(t, e, lengths=length_t)
    kept = np.maximum((~skip).sum(axis=1), 1)
    relative = np.abs(length_r - length_t) / np.where(skip, 1.0, length_t)
    vol_t = mesh_volume(t, faces)
    return {
        "rms_error": np.sqrt(np.mean(dist ** 2, axis=1)),
        "max_error": dist.max(axis=1),
        "edge_length_variation": np.where(skip, 0.0, relative).sum(axis=1) / kept,
        "degenerate_edges": skip.sum(axis=1),
        "volume_variation": (mesh_volume(r, faces) - vol_t) / vol_t,
    }

