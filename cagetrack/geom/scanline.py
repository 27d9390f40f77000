"""Scan conversion of projected triangles: per triangle and pixel row, the run of pixel
centres inside it, and the checks of the arrays every rasterizer takes.

Pixel ``(x, y)`` has its centre at ``(x, y)`` (OpenCV convention); a run is a flat pixel
index of its first pixel and a length, indexed in a window ``(x0, y0, x1, y1)`` of the
image (the half-open box ``[x0, x1) x [y0, y1)``).
"""

from __future__ import annotations

from collections.abc import Iterator

import numpy as np

# Triangles are processed in batches of at most this many bounding-box pixels, which
# bounds temporary memory (~8 arrays of this length) for meshes close to the camera.
_BATCH_PIXELS = 1 << 21


def signed_turn(uv: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """(f,) twice each projected triangle's signed area: the orientation it is seen in."""
    x, y = np.ascontiguousarray(uv[:, 0]), np.ascontiguousarray(uv[:, 1])
    (xa, xb, xc), (ya, yb, yc) = ([z[faces[:, k]] for k in range(3)] for z in (x, y))
    # (xb - xa) (yc - ya) - (yb - ya) (xc - xa), in the gathered arrays: a fresh array
    # of each step would cost more than the arithmetic (its pages are new to the process).
    xb -= xa
    yc -= ya
    yb -= ya
    xc -= xa
    xb *= yc
    yb *= xc
    xb -= yb
    return xb


def fill_runs(window, runs) -> np.ndarray:
    """The (y1 - y0, x1 - x0) bool mask of ``window`` with the pixel runs (start, length)
    of ``runs`` set."""
    x0, y0, x1, y1 = window
    mask = np.zeros((y1 - y0) * (x1 - x0), dtype=bool)
    for start, length in runs:
        mask[run_pixels(start, length)] = True
    return mask.reshape(y1 - y0, x1 - x0)


def checked_projection(uv, faces, width, height) -> tuple[np.ndarray, np.ndarray]:
    """``uv`` as (n, 2) float64 pixels and ``faces`` as (f, 3) int64 indices into it, for an
    image ``width`` x ``height`` pixels; raises ValueError on wrong shapes, out-of-range
    indices or a non-positive or non-integer size."""
    uv = np.asarray(uv, dtype=np.float64)
    faces = np.asarray(faces)
    if uv.ndim != 2 or uv.shape[1] != 2:
        raise ValueError(f"uv must be (n, 2), got {uv.shape}")
    if faces.ndim != 2 or faces.shape[1] != 3 or (faces.size and faces.dtype.kind not in "iu"):
        raise ValueError(f"faces must be (f, 3) integers, got {faces.shape} {faces.dtype}")
    faces = faces.astype(np.int64, copy=False)
    if faces.size and (faces.min() < 0 or faces.max() >= uv.shape[0]):
        raise ValueError(f"faces index vertices outside 0..{uv.shape[0] - 1}")
    if int(width) != width or int(height) != height or width <= 0 or height <= 0:
        raise ValueError(f"width and height must be positive integers, "
                         f"got {width!r}, {height!r}")
    return uv, faces


def check_finite_used(uv, faces) -> None:
    """Raise ValueError if a vertex that ``faces`` use has a non-finite ``uv``."""
    if not np.isfinite(uv).all() and not np.isfinite(uv[faces]).all():
        raise ValueError("uv has non-finite coordinates at vertices used by faces")


def checked_window(window, width: int, height: int) -> tuple[int, int, int, int]:
    """``window`` (x0, y0, x1, y1) checked to be a non-empty box inside the image, or the
    whole image when None."""
    if window is None:
        return 0, 0, int(width), int(height)
    x0, y0, x1, y1 = (int(v) for v in window)
    if tuple(window) != (x0, y0, x1, y1) or not (0 <= x0 < x1 <= width
                                                 and 0 <= y0 < y1 <= height):
        raise ValueError(f"window must be integers 0 <= x0 < x1 <= {width}, "
                         f"0 <= y0 < y1 <= {height}, got {window!r}")
    return x0, y0, x1, y1


def triangle_spans(uv: np.ndarray, faces: np.ndarray, window: tuple[int, int, int, int]
           ) -> Iterator[tuple[np.ndarray, np.ndarray, np.ndarray]]:
    """Yield, batch by batch, the horizontal pixel runs covered by each triangle inside
    ``window`` (x0, y0, x1, y1), a box of the image.

    Yields
    ------
    tri : (s,) int64
        Index into ``faces`` of each run's triangle; non-decreasing over all batches.
    start : (s,) int64
        Flat pixel index ``(y - y0) * (x1 - x0) + x - x0`` of the run's first pixel.
    length : (s,) int64
        Number of pixels in the run, >= 0.
    """
    x0, y0, x1, y1 = window
    corners = uv[faces]                                              # (f, 3, 2)
    a, b, c = corners[:, 0], corners[:, 1], corners[:, 2]
    lo, hi = np.minimum(np.minimum(a, b), c), np.maximum(np.maximum(a, b), c)
    # Pixel-centre ranges each triangle's bounding box covers; skip those with none in
    # the window.
    c0 = np.maximum(np.ceil(lo), [x0, y0])
    c1 = np.minimum(np.floor(hi), [x1 - 1, y1 - 1])
    keep = np.flatnonzero((c0 <= c1).all(axis=1))
    area = np.prod(c1[keep] - c0[keep] + 1, axis=1)
    cum = np.cumsum(area)
    bounds = np.searchsorted(cum, np.arange(_BATCH_PIXELS, cum[-1] if cum.size else 0,
                                            _BATCH_PIXELS))
    for tri in np.split(keep, bounds):
        local, start, length = _batch_spans(corners[tri], c0[tri, 1], c1[tri, 1], window)
        yield tri[local], start, length


def _batch_spans(corners, row0, row1, window):
    """Runs of pixel centres inside triangles ``corners`` (t, 3, 2) on rows row0..row1,
    clipped to columns ``window[0]..window[2] - 1``, indexed in the window."""
    # Sort corners by y (a 3-element sorting network; np.argsort on short rows is ~10x
    # slower): the long edge v0-v2 bounds one side of every row, v0-v1 (rows above v1)
    # or v1-v2 the other side.
    xs, ys = list(corners[:, :, 0].T), list(corners[:, :, 1].T)
    for i, j in ((0, 1), (1, 2), (0, 1)):
        swap = ys[i] > ys[j]
        xs[i], xs[j] = np.where(swap, xs[j], xs[i]), np.where(swap, xs[i], xs[j])
        ys[i], ys[j] = np.where(swap, ys[j], ys[i]), np.where(swap, ys[i], ys[j])
    (x0, x1, x2), (y0, y1, y2) = xs, ys
    # Each edge is evaluated from its lower endpoint with the same operands in both
    # triangles sharing it, so shared edges give bit-identical x: no cracks, no gaps.
    s02, s01, s12 = (np.divide(xb - xa, yb - ya, out=np.zeros_like(xa), where=yb > ya)
                     for xa, ya, xb, yb in ((x0, y0, x2, y2), (x0, y0, x1, y1),
                                            (x1, y1, x2, y2)))
    count = (row1 - row0 + 1).astype(np.int64)
    t = np.repeat(np.arange(len(corners)), count)
    rows = np.arange(count.sum()) - np.repeat(np.cumsum(count) - count - row0.astype(np.int64),
                                              count)
    ry = rows.astype(np.float64)
    x0t, dy0 = x0[t], ry - y0[t]
    x_long = x0t + dy0 * s02[t]
    y1t = y1[t]
    x_short = np.where(ry < y1t, x0t + dy0 * s01[t], x1[t] + (ry - y1t) * s12[t])
    # Clipping before the integer cast keeps far off-screen x from overflowing int64.
    wx0, wy0, wx1, _ = window
    left = np.clip(np.ceil(np.minimum(x_long, x_short)), wx0, wx1)
    right = np.clip(np.floor(np.maximum(x_long, x_short)), wx0 - 1, wx1 - 1)
    length = np.maximum(right - left + 1, 0).astype(np.int64)
    return t, (rows - wy0) * (wx1 - wx0) + left.astype(np.int64) - wx0, length


def run_pixels(start: np.ndarray, length: np.ndarray) -> np.ndarray:
    """Flat pixel indices of all runs, run after run: (sum(length),) int64."""
    offset = np.cumsum(length) - length
    return np.arange(length.sum()) + np.repeat(start - offset, length)
