"""The capture's observed silhouettes, one camera and frame at a time: its masks, or its
images cut against the backgrounds.

Apart from scoring (:mod:`cagetrack.score.scoring`) so that the tracker, which reads them
too, does not import scoring's rasterization, metrics and overlays.
"""

from __future__ import annotations

import cv2
import numpy as np

from cagetrack.capture.folder import Capture
from cagetrack.capture.silhouettes import extract_silhouette
from cagetrack.errors import InputError
from cagetrack.io.images import read_image, read_mask

# read_mask keeps pixels with value / 255 > 0.5, i.e. 8-bit values of 128 and more.
_MASK_LEVEL_8BIT = 127


def read_observed(capture: Capture, camera, frame: int) -> np.ndarray:
    """The capture's silhouette of ``frame`` in ``camera``.

    The capture's mask when it has silhouettes; otherwise extracted from the image
    against the camera's static background (the paper's assumption).

    Parameters
    ----------
    capture : Capture
    camera : cagetrack.capture.cameras.Camera
    frame : int

    Returns
    -------
    (height, width) bool
        Empty where the subject is out of the camera's view.

    Raises
    ------
    InputError
        If a file is missing, unreadable or of another size than the camera's, or if the
        capture has neither silhouettes nor images with backgrounds.
    """
    size = (camera.width, camera.height)
    if capture.has("silhouettes"):
        path = capture.image_path("silhouettes", camera.name, frame)
        observed = _read_mask_fast(path, size)
    elif capture.has("images") and capture.has("backgrounds"):
        path = capture.image_path("images", camera.name, frame)
        image = read_image(path, expect_size=size)
        background = read_image(capture.image_path("backgrounds", camera.name),
                                expect_size=size)
        observed = extract_silhouette(image[..., :3], background[..., :3])
    else:
        raise InputError(capture.root / "capture.yaml",
                         "has neither silhouettes nor images with backgrounds")
    return observed


def _read_mask_fast(path, size: tuple[int, int]) -> np.ndarray:
    """:func:`cagetrack.io.images.read_mask`, 3x faster on single-channel 8-bit PNGs.

    Masks are usually such PNGs, and decoding them is the largest cost of scoring after
    rasterization: OpenCV decodes a 1600x1200 mask in ~3.5 ms of CPU against ~12 ms
    through OpenImageIO (which converts to float; tests/benchmarks/bench_score.py). Every
    other case (another format, depth, channel count or size, or an unreadable file) goes
    through ``read_mask``, which also gives its errors, so the result is always identical
    to ``read_mask``'s.
    """
    if path.suffix.lower() == ".png":
        pixels = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
        if (pixels is not None and pixels.dtype == np.uint8
                and pixels.shape == (size[1], size[0])):
            return pixels > _MASK_LEVEL_8BIT
    return read_mask(path, expect_size=size)
