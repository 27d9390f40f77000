"""Cage-based deformation (the paper's eq. 2): template vertices ``V = H @ c``."""

from __future__ import annotations

import numpy as np

# A block of frames' meshes takes about this many bytes as float64 positions.
BLOCK_BYTES = 1 << 26
# OpenBLAS takes the columns of a product in groups, and those left over after the last
# whole group by another path, whose last bits can differ: with blocks of a multiple of
# this many frames (24 columns; a block of 25 frames is not one), every frame's columns
# take the same path in blocks as all at once, and deform's frames are the same.
_MIN_BLOCK = 8


def frames_product(matrix: np.ndarray, x: np.ndarray) -> np.ndarray:
    """``matrix @ x[f]`` for every frame f as one matrix product.

    The frames are laid side by side, ``matrix @ [x_1 ... x_F]`` with F·d columns, which
    runs several times faster per frame than F products with d (= 3) columns. A leading
    dimension of 1 in ``x`` gives one result frame.

    Parameters
    ----------
    matrix : (r, q) array
    x : (F, q, d) array

    Returns
    -------
    (F, r, d) array (a transposed view of the product).
    """
    f, q, d = x.shape
    if matrix.ndim != 2 or matrix.shape[1] != q:
        raise ValueError(f"matrix must be (r, {q}), got {matrix.shape}")
    out = matrix @ x.transpose(1, 0, 2).reshape(q, f * d)
    return out.reshape(matrix.shape[0], f, d).transpose(1, 0, 2)


def deform(weights: np.ndarray, cages: np.ndarray) -> np.ndarray:
    """Template positions of one cage or a stack of cages.

    The result has the dtype of ``weights``: float32 H halves the memory traffic of this
    memory-bound product, and its rounding (1e-7 relative) is far below a capture's
    accuracy and the float32 of the PLY files written from it.

    Parameters
    ----------
    weights : (m, n) float32 or float64 array
        H, rows = template vertices.
    cages : (n, 3) or (F, n, 3) float array, scene units

    Returns
    -------
    (m, 3) or (F, m, 3) array of ``weights.dtype``, scene units.
    """
    h = np.asarray(weights)
    if h.ndim != 2 or h.dtype not in (np.float32, np.float64):
        raise ValueError(f"weights must be a (m, n) float32 or float64 array, got "
                         f"{h.shape} {h.dtype}")
    c = np.asarray(cages, dtype=h.dtype)
    if c.ndim not in (2, 3) or c.shape[-2:] != (h.shape[1], 3):
        raise ValueError(f"cages must be ({h.shape[1]}, 3) or (F, {h.shape[1]}, 3), "
                         f"got {c.shape}")
    return h @ c if c.ndim == 2 else frames_product(h, c)


def frame_blocks(frames: int, vertices: int, *, budget: int | None = None) -> list[slice]:
    """Consecutive blocks of ``frames`` frames of ``vertices`` vertices each, so that a
    block's (b, m, 3) float64 meshes take about ``budget`` bytes (default
    :data:`BLOCK_BYTES`; a multiple of 8 frames a block, fewer in the last): what a
    sequence's deformed meshes are held as, one block at a time.

    Returns
    -------
    list of slice
        Covering ``range(frames)`` in order; empty when ``frames`` is 0.
    """
    budget = BLOCK_BYTES if budget is None else int(budget)
    size = max(1, budget // (24 * max(1, int(vertices))) // _MIN_BLOCK) * _MIN_BLOCK
    return [slice(s, min(s + size, frames)) for s in range(0, int(frames), size)]
