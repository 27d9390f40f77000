"""The player's weights: H kept as a few 16-bit weights per vertex, and what that costs.

Compression keeps ``k`` weights of each vertex, the rig exports' skin (non-negative, a
partition of unity, fitted to the animation's frames), as 16-bit fixed point
(:func:`compress_weights`); :func:`regeneration_error` measures what that costs against
the full H (:func:`vertex_positions`).
"""

from __future__ import annotations

import numpy as np

from cagetrack.rig.skin import skin_weights, skinned_positions
from cagetrack.rig.skin import regeneration_error as skin_error

_INT16_MAX = 32767


def compress_weights(weights: np.ndarray, k: int, cages: np.ndarray | None = None
                     ) -> tuple[np.ndarray, np.ndarray, int]:
    """The skin of :func:`cagetrack.rig.skin.skin_weights` as 16-bit fixed point.

    At most ``k`` non-negative weights per vertex, summing to one, fitted to reproduce
    ``H @ cages[f]`` over ``cages`` (the frames the page shows), as the rig exports are;
    then ``weight = q / scale`` with integers ``q`` rounded by largest remainder so that
    every row of ``q`` sums to ``scale``.

    Parameters
    ----------
    weights : (m, n) float
        H, rows summing to one.
    k : int
        Weights kept per vertex; ``k >= n`` keeps them all (only rounding remains).
    cages : (F, n, 3) float, scene units, optional
        Cage positions to fit the kept weights to (None: the largest weights, clipped
        at zero and renormalized).

    Returns
    -------
    indices : (m, k') uint8 or uint16
        Cage vertex of each kept weight, sorted, ``k' = min(k, n)``; uint8 when
        ``n <= 256``.
    q : (m, k') int16
        Fixed-point weights.
    scale : int
        ``q / scale`` are the weights; each row of ``q`` sums to ``scale``.
    """
    idx, kept = skin_weights(weights, k, cages)
    n = np.shape(weights)[1]
    scale = _INT16_MAX
    x = kept * scale
    q = np.floor(x)
    short = scale - q.sum(axis=1).astype(np.int64)          # in [0, k): whole units to add
    rank = np.argsort(np.argsort(q - x, axis=1), axis=1)    # 0 = largest remainder
    q += rank < short[:, None]
    dtype = np.uint8 if n <= 256 else np.uint16
    return idx.astype(dtype), q.astype(np.int16), scale


def compressed_positions(indices: np.ndarray, q: np.ndarray, scale: int,
                         cages: np.ndarray) -> np.ndarray:
    """Vertices regenerated from compressed weights, as the page computes them.

    Parameters
    ----------
    indices, q, scale
        As returned by :func:`compress_weights`, (m, k) each.
    cages : (F, n, 3) float, scene units

    Returns
    -------
    (F, m, 3) float64, scene units
    """
    return skinned_positions(indices, q.astype(np.float64) / scale, cages)


def regeneration_error(full: np.ndarray, indices: np.ndarray, q: np.ndarray, scale: int,
                       cages: np.ndarray) -> dict:
    """What compression costs: distance between compressed and full regeneration.

    Parameters
    ----------
    full : (F, m, 3) float, scene units
        The full regeneration, :func:`vertex_positions` of the full H and ``cages``.
    indices, q, scale
        The compression of H (:func:`compress_weights`).
    cages : (F, n, 3) float, scene units

    Returns
    -------
    dict of float, scene units
        ``rms`` and ``max`` of the per-vertex distance over all frames and vertices.
    """
    return skin_error(full, compressed_positions(indices, q, scale, cages))


def vertex_positions(weights: np.ndarray, cages: np.ndarray) -> np.ndarray:
    """``H @ cages[k]`` for every frame: (F, m, 3) float64, scene units."""
    # A matrix product (BLAS), which np.einsum would not use here.
    return np.matmul(np.asarray(weights, dtype=np.float64), np.asarray(cages, dtype=np.float64))
