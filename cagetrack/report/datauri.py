"""Data URIs: files inlined in a page, so that the page needs no other file."""

from __future__ import annotations

import base64

import cv2
import numpy as np


def data_uri(data: bytes, mime: str) -> str:
    """``data:<mime>;base64,...`` of ``data``."""
    return f"data:{mime};base64," + base64.b64encode(data).decode("ascii")


def jpeg_data_uri(image: np.ndarray, size: tuple[int, int] | None = None,
                  quality: int = 90) -> str:
    """An image as a JPEG data URI, resized to ``size`` first.

    Parameters
    ----------
    image : (h, w, 3) RGB or (h, w) / (h, w, 1) grey; uint8, or float in [0, 1]
    size : (width, height), pixels, or None
        Resized (area interpolation) when given and different from the image's.
    quality : int
        JPEG quality, 1-100.
    """
    img = np.asarray(image)
    if img.dtype != np.uint8:
        img = np.clip(np.rint(img * 255.0), 0, 255).astype(np.uint8)
    if img.ndim == 3 and img.shape[2] == 3:
        img = cv2.cvtColor(img, cv2.COLOR_RGB2BGR)
    if size is not None and tuple(size) != (img.shape[1], img.shape[0]):
        img = cv2.resize(img, tuple(size), interpolation=cv2.INTER_AREA)
    ok, data = cv2.imencode(".jpg", img, [cv2.IMWRITE_JPEG_QUALITY, int(quality)])
    if not ok:
        raise ValueError(f"cannot encode a {img.shape} image as JPEG")
    return data_uri(data.tobytes(), "image/jpeg")
