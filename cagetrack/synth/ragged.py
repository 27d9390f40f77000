"""Silhouettes as a background subtraction cuts them: ragged outlines, blobs and bites.

A thirtieth of the outline's pixels get a disc of 1 to 0.3 % of the image's larger side
added or bitten out (even odds), and three discs of 1.2 % of it are added or bitten at
random outline pixels. The share of a silhouette made wrong grows with its outline's
length against its area: a few per cent of a person's at 800 x 600. Nothing changes
farther from the outline than the largest disc.
"""

from __future__ import annotations

import cv2
import numpy as np

_EDGE_SHARE = 1 / 30
_EDGE_RADIUS = 0.003
_BLOBS = 3
_BLOB_RADIUS = 0.012


def ragged_silhouette(mask: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """A silhouette with a ragged outline, blobs and bites.

    Parameters
    ----------
    mask : (height, width) bool array
        The true silhouette.
    rng : numpy Generator
        Where the discs go and whether each adds or bites.

    Returns
    -------
    (height, width) bool array
        The perturbed silhouette; an empty mask stays empty.
    """
    mask = np.asarray(mask, dtype=bool)
    size = max(mask.shape)
    outline = cv2.morphologyEx(mask.astype(np.uint8), cv2.MORPH_GRADIENT,
                               np.ones((3, 3), np.uint8))
    ys, xs = np.nonzero(outline)
    out = mask.astype(np.uint8)
    if len(ys) == 0:
        return mask.copy()
    picked = np.flatnonzero(rng.random(len(ys)) < _EDGE_SHARE)
    radii = rng.integers(1, max(1, int(_EDGE_RADIUS * size)) + 1, size=len(picked))
    adds = rng.random(len(picked)) < 0.5
    blobs = rng.integers(len(ys), size=_BLOBS)
    discs = list(zip(picked, radii, adds))
    discs += [(k, max(1, int(_BLOB_RADIUS * size)), i % 2 == 0) for i, k in enumerate(blobs)]
    for k, radius, add in discs:
        cv2.circle(out, (int(xs[k]), int(ys[k])), int(radius), int(add), -1)
    return out.astype(bool)
