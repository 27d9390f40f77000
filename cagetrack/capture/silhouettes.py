"""Silhouette extraction by background subtraction against a clean background plate."""

from __future__ import annotations

import cv2
import numpy as np


def extract_silhouette(image: np.ndarray, background: np.ndarray, *, threshold: float = 0.1,
                       open_px: int = 2, close_px: int = 3) -> np.ndarray:
    """The subject's silhouette: pixels that differ from the background plate.

    Steps: per-pixel Euclidean colour distance > ``threshold``; morphological opening
    (removes specks and thin noise) then closing (bridges small gaps), both with discs;
    keep the largest 8-connected component; fill its interior holes.

    Parameters
    ----------
    image : (h, w, c) or (h, w) float32, [0, 1]
        Frame showing the subject.
    background : same shape as ``image``, float32, [0, 1]
        The same view without the subject.
    threshold : float
        Colour distance (on the [0, 1] scale) above which a pixel is foreground.
    open_px, close_px : int
        Radii in pixels of the opening and closing discs; 0 skips the step.

    Returns
    -------
    (h, w) bool
        All False when nothing differs from the background.
    """
    image = np.asarray(image, dtype=np.float32)
    background = np.asarray(background, dtype=np.float32)
    if image.shape != background.shape or image.ndim not in (2, 3):
        raise ValueError(f"image and background must both be (h, w) or (h, w, c), got "
                         f"{image.shape} and {background.shape}")
    diff = (image - background).reshape(image.shape[0], image.shape[1], -1)
    mask = (np.einsum("ijk,ijk->ij", diff, diff) > threshold ** 2).astype(np.uint8)
    for op, radius in ((cv2.MORPH_OPEN, open_px), (cv2.MORPH_CLOSE, close_px)):
        if radius > 0:
            disc = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * radius + 1,) * 2)
            mask = cv2.morphologyEx(mask, op, disc)
    count, labels, stats, _ = cv2.connectedComponentsWithStats(mask, connectivity=8)
    if count < 2:
        return np.zeros(mask.shape, dtype=bool)
    largest = 1 + int(np.argmax(stats[1:, cv2.CC_STAT_AREA]))
    subject = (labels == largest).astype(np.uint8)
    # Flood the outside from a 1-pixel frame of background; what stays 0 is a hole.
    outside = np.pad(subject, 1)
    cv2.floodFill(outside, None, (0, 0), 1)
    return (subject > 0) | (outside[1:-1, 1:-1] == 0)
