"""Silhouette overlap error and diagnostic overlays (RGB uint8 images)."""

from __future__ import annotations

import cv2
import numpy as np

from cagetrack.geom.mesh import unique_edges

_AGREE = (200, 255, 200)    # observed and rendered: pale green
_MISSING = (255, 40, 40)    # observed only: red
_EXTRA = (40, 90, 255)      # rendered only: blue
_DARK = 32                  # background grey when no image is given
_DIM = 0.4                  # brightness of a background image under the overlay
_MAX_PX = 1e6               # wireframe edges reaching further off-screen are not drawn


def overlap_error(observed: np.ndarray, rendered: np.ndarray) -> float:
    """Silhouette overlap error: area of disagreement over the observed area.

    ``|observed XOR rendered| / |observed|``; 0 is perfect, 1 is as much disagreement
    as the observed silhouette is large (e.g. an empty rendering), and it can exceed 1.

    Parameters
    ----------
    observed, rendered : (h, w) bool
        Observed (extracted) and rendered silhouettes of one view.

    Returns
    -------
    float, dimensionless

    Raises
    ------
    ValueError
        If the shapes differ or ``observed`` is empty.
    """
    observed, rendered = _masks(observed, rendered)
    area = np.count_nonzero(observed)
    if area == 0:
        raise ValueError("observed silhouette is empty")
    return np.count_nonzero(observed ^ rendered) / area


def overlap_overlay(observed: np.ndarray, rendered: np.ndarray, *,
                    image: np.ndarray | None = None) -> np.ndarray:
    """Colour-coded comparison of two silhouettes.

    Both: pale green; observed only (missing from the model): red; rendered only (extra):
    blue; elsewhere: dark grey, or ``image`` dimmed to 40 %.

    Parameters
    ----------
    observed, rendered : (h, w) bool
    image : (h, w, 3), (h, w, 1) or (h, w); float [0, 1] or uint8, optional

    Returns
    -------
    (h, w, 3) uint8, RGB
    """
    observed, rendered = _masks(observed, rendered)
    if image is None:
        out = np.full(observed.shape + (3,), _DARK, dtype=np.uint8)
    else:
        out = (_rgb8(image, observed.shape) * _DIM).astype(np.uint8)
    out[observed & rendered] = _AGREE
    out[observed & ~rendered] = _MISSING
    out[~observed & rendered] = _EXTRA
    return out


def wireframe_overlay(image: np.ndarray, uv: np.ndarray, faces: np.ndarray, *,
                      color=(0, 255, 0), thickness: int = 1,
                      opacity: float = 1.0) -> np.ndarray:
    """Draw a projected mesh's edges (each once, anti-aliased) over an image.

    Parameters
    ----------
    image : (h, w, 3), (h, w, 1) or (h, w); float [0, 1] or uint8
    uv : (n, 2) float64, pixels
        Projected vertices; edges with a non-finite end, or one more than 1e6 px away,
        are not drawn.
    faces : (f, 3) int
    color : (3,) int
        RGB line colour, 0..255.
    thickness : int
        Line width in pixels, >= 1.
    opacity : float
        Weight of the lines over the image, in (0, 1]; below 1 a dense wireframe (a
        10k-vertex mesh is one edge every 2-3 px at 1600x1200) lets the image show
        through.

    Returns
    -------
    (h, w, 3) uint8, RGB
    """
    image = np.asarray(image)
    out = _rgb8(image, image.shape[:2])
    uv = np.asarray(uv, dtype=np.float64)
    faces = np.asarray(faces)
    if uv.ndim != 2 or uv.shape[1] != 2:
        raise ValueError(f"uv must be (n, 2), got {uv.shape}")
    if faces.ndim != 2 or faces.shape[1] != 3:
        raise ValueError(f"faces must be (f, 3), got {faces.shape}")
    if faces.size and (faces.min() < 0 or faces.max() >= uv.shape[0]):
        raise ValueError(f"faces index vertices outside 0..{uv.shape[0] - 1}")
    if int(thickness) != thickness or thickness < 1:
        raise ValueError(f"thickness must be an integer >= 1, got {thickness!r}")
    if not 0.0 < opacity <= 1.0:
        raise ValueError(f"opacity must be in (0, 1], got {opacity!r}")
    ends = uv[unique_edges(faces)]                                                  # (e, 2, 2)
    ends = ends[(np.abs(ends) < _MAX_PX).all(axis=(1, 2))]           # also drops NaN
    # 4 fractional bits keep sub-pixel positions in OpenCV's integer coordinates.
    lines = np.round(ends * 16).astype(np.int32)
    drawn = out.copy() if opacity < 1.0 else out
    cv2.polylines(drawn, list(lines), isClosed=False, color=tuple(int(c) for c in color),
                  thickness=int(thickness), lineType=cv2.LINE_AA, shift=4)
    if opacity < 1.0:
        # Untouched pixels blend with themselves and stay exactly as they were.
        cv2.addWeighted(drawn, opacity, out, 1.0 - opacity, 0.0, dst=out)
    return out


def _masks(observed, rendered) -> tuple[np.ndarray, np.ndarray]:
    observed = np.asarray(observed, dtype=bool)
    rendered = np.asarray(rendered, dtype=bool)
    if observed.shape != rendered.shape or observed.ndim != 2:
        raise ValueError(f"silhouettes must be (h, w) of one shape, got {observed.shape} "
                         f"and {rendered.shape}")
    return observed, rendered


def _rgb8(image, shape) -> np.ndarray:
    """A (h, w, 3) uint8 copy of a grey or colour, float [0, 1] or uint8 image."""
    image = np.asarray(image)
    shape = tuple(shape)
    if image.shape not in (shape, shape + (1,), shape + (3,)):
        raise ValueError(f"image must be {shape}, {shape + (1,)} or {shape + (3,)}, "
                         f"got {image.shape}")
    if image.ndim == 2:
        image = image[:, :, None]
    if image.dtype != np.uint8:
        image = np.round(np.clip(np.asarray(image, dtype=np.float64), 0, 1) * 255)
    return np.array(np.broadcast_to(image, shape + (3,)), dtype=np.uint8)  # a copy
