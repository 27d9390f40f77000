"""Silhouette scoring of regenerated meshes against a capture's cameras (paper Fig. 4, 6)."""

from __future__ import annotations

import numpy as np

from cagetrack.capture import Capture
from cagetrack.images import read_image, read_mask
from cagetrack.overlap import overlap_error
from cagetrack.raster import rasterize_silhouette
from cagetrack.silhouettes import extract_silhouette


def observed_silhouette(capture: Capture, camera, frame: int) -> np.ndarray:
    """The capture's silhouette of ``frame`` in ``camera``, (h, w) bool.

    The given mask when the capture has silhouettes; otherwise extracted from the image
    against the camera's static background (the paper's assumption).
    """
    size = (camera.width, camera.height)
    if capture.has("silhouettes"):
        return read_mask(capture.image_path("silhouettes", camera.name, frame), expect_size=size)
    if capture.has("images") and capture.has("backgrounds"):
        image = read_image(capture.image_path("images", camera.name, frame), expect_size=size)
        background = read_image(capture.image_path("backgrounds", camera.name), expect_size=size)
        return extract_silhouette(image[..., :3], background[..., :3])
    raise ValueError("the capture has neither silhouettes nor images with backgrounds")


def silhouette_scores(vertices: np.ndarray, faces: np.ndarray, camera,
                      observed: np.ndarray) -> tuple[dict, np.ndarray]:
    """Compare a mesh's rasterized silhouette with an observed one in one camera.

    Parameters
    ----------
    vertices : (m, 3) float array, scene units
    faces : (f, 3) int array
    camera : cagetrack.cameras.Camera
    observed : (h, w) bool array

    Returns
    -------
    scores : dict
        ``silhouette_overlap_error`` (|observed XOR rendered| / |observed|),
        ``observed_pixels``, ``rendered_pixels``.
    rendered : (h, w) bool array
    """
    rendered = rasterize_silhouette(camera.project(vertices), faces,
                                    width=camera.width, height=camera.height)
    return ({"silhouette_overlap_error": overlap_error(observed, rendered),
             "observed_pixels": int(observed.sum()), "rendered_pixels": int(rendered.sum())},
            rendered)
