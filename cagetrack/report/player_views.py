"""The player's views through the capture cameras: each camera's clip matrix, the
rectangle the subject covers in its pictures, and the pictures the page embeds (one full
picture of the first frame and, per frame, the subject's rectangle of it)."""

from __future__ import annotations

from collections.abc import Callable, Sequence

import cv2
import numpy as np

from cagetrack.report.datauri import jpeg_data_uri

# Width of the player's full pictures, pixels (narrower images are shown at their size).
IMAGE_WIDTH = 400


def shown_size(width: int, height: int, image_width: int = IMAGE_WIDTH) -> tuple[int, int]:
    """(width, height) in pixels at which the player shows a camera's pictures: scaled
    to ``image_width`` wide, never enlarged, at least one pixel each way."""
    s = min(1.0, image_width / width)
    size = np.maximum(1, np.rint(np.array([width, height]) * s)).astype(int)
    return int(size[0]), int(size[1])


def downscaled(image: np.ndarray, size: tuple[int, int]) -> np.ndarray:
    """A picture as 8-bit pixels at ``size`` (width, height), by area interpolation.

    Parameters
    ----------
    image : (h, w, c) or (h, w); uint8, or float in [0, 1]
    size : (width, height), pixels

    Returns
    -------
    (height, width, c) or (height, width) uint8, as ``image``; ``image`` itself when it
    is 8-bit at that size already.
    """
    img = np.asarray(image)
    if img.dtype != np.uint8:
        img = np.clip(np.rint(img * 255.0), 0, 255).astype(np.uint8)
    if tuple(size) == (img.shape[1], img.shape[0]):
        return img
    out = cv2.resize(img, tuple(int(v) for v in size), interpolation=cv2.INTER_AREA)
    return out.reshape(out.shape[:2] + img.shape[2:])


def camera_clip_matrix(camera, near: float, far: float) -> np.ndarray:
    """OpenGL clip matrix of a pinhole camera: world point -> clip coordinates.

    Pixel ``(u, v)`` (OpenCV: centre of the top-left pixel at (0, 0), y down) maps to
    normalized device coordinates ``x = 2 (u + 0.5) / W - 1``, ``y = 1 - 2 (v + 0.5) / H``;
    camera depths ``near`` and ``far`` map to -1 and 1. Lens distortion is not applied.

    Parameters
    ----------
    camera : cagetrack camera
        With ``K`` (3, 3), ``R`` (3, 3), ``t`` (3,), ``width``, ``height``.
    near, far : float, scene units
        Depth range, ``0 < near < far``.

    Returns
    -------
    (4, 4) float64
        Row-major; the page transposes it for WebGL.
    """
    K, W, H = camera.K, camera.width, camera.height
    proj = np.array([
        [2 * K[0, 0] / W, 2 * K[0, 1] / W, 2 * (K[0, 2] + 0.5) / W - 1, 0],
        [0, -2 * K[1, 1] / H, 1 - 2 * (K[1, 2] + 0.5) / H, 0],
        [0, 0, (far + near) / (far - near), -2 * far * near / (far - near)],
        [0, 0, 1, 0]])
    view = np.eye(4)
    view[:3, :3], view[:3, 3] = camera.R, camera.t
    return proj @ view


def subject_rect(camera, points: np.ndarray, *, margin: float = 0.1) -> tuple[int, ...]:
    """Pixel rectangle that holds every projection of ``points``, widened by ``margin``.

    Parameters
    ----------
    camera : cagetrack camera
    points : (p, 3) float, scene units
        Every position the subject takes (all frames' vertices).
    margin : float
        Added on each side, as a fraction of the rectangle's size.

    Returns
    -------
    (x0, y0, x1, y1) int, pixels
        Clamped to the image; ``x1``, ``y1`` exclusive.
    """
    seen = Seen(camera)
    seen.add(points)
    return seen.rect(margin)


class Seen:
    """What a camera sees of a moving subject, its points given a block at a time: the
    depth range of those in front of it and the box of their projections."""

    def __init__(self, camera):
        self.camera = camera
        self.depth = [np.inf, -np.inf]
        self.lo, self.hi = np.full(2, np.inf), np.full(2, -np.inf)

    def add(self, points: np.ndarray) -> None:
        """Add (p, 3) points, scene units."""
        depth = self.camera.depth(points)
        ahead = depth > 0
        if ahead.all():                 # the usual case: no copies of the points
            seen = depth
        elif ahead.any():
            seen, points = depth[ahead], points[ahead]
        else:
            return
        self.depth = [min(self.depth[0], float(seen.min())),
                      max(self.depth[1], float(seen.max()))]
        uv = self.camera.project(points)
        # Each column on its own: contiguous reductions, several times faster than
        # along the first axis of the (p, 2) array (the same values: a minimum is exact).
        u, v = np.ascontiguousarray(uv.T)
        self.lo = np.minimum(self.lo, [u.min(), v.min()])
        self.hi = np.maximum(self.hi, [u.max(), v.max()])

    def near_far(self) -> tuple[float, float]:
        """The clip planes' depths: half the nearest, twice the farthest (0.01 and 100
        when nothing is in front)."""
        if self.depth[0] > self.depth[1]:
            return 0.01, 100.0
        return 0.5 * self.depth[0], 2.0 * self.depth[1]

    def rect(self, margin: float) -> tuple[int, int, int, int]:
        """:func:`subject_rect` of the points added."""
        if not (self.lo <= self.hi).all():
            return 0, 0, 0, 0
        size = np.array([self.camera.width, self.camera.height])
        pad = (self.hi - self.lo) * margin + 1.0
        lo = np.clip(np.floor(self.lo - pad), 0, size).astype(int)
        hi = np.clip(np.ceil(self.hi + pad), 0, size).astype(int)
        return int(lo[0]), int(lo[1]), int(hi[0]), int(hi[1])


def camera_view(seen: Seen, frames: Sequence[int],
                 image: Callable[[str, int], np.ndarray] | None, image_width: int,
                 quality: int) -> tuple[dict, Callable[[int], str] | None]:
    """A camera's view for the page and the function that makes a frame's crop.

    The view has ``name``, ``width``, ``height``, ``clip`` (4 x 4 row-major list),
    ``center`` (optical centre, scene units), and with pictures ``full`` (data URI of the
    first frame's picture, ``image_width`` wide), ``crop_at`` (x, y: where the crops go in
    it, its pixels) and, when the subject is nowhere in the picture, ``crops`` = [].
    The crop function gives a frame's data URI of the subject's rectangle, cut from its
    picture as shown; None without pictures or without a rectangle. ``image(camera,
    frame)`` gives a picture at the camera's size or already at the size shown
    (:func:`shown_size` of ``image_width``).
    """
    cam = seen.camera
    near, far = seen.near_far()
    view = {"name": cam.name, "width": cam.width, "height": cam.height,
            "clip": camera_clip_matrix(cam, near, far).tolist(),
            "center": cam.center.tolist()}
    if image is None:
        return view, None
    s = min(1.0, image_width / cam.width)
    full = np.array(shown_size(cam.width, cam.height, image_width))
    x0, y0, x1, y1 = seen.rect(0.1)
    # Where the crop goes in the downscaled picture, and its size there: the page pastes
    # each frame's crop into the first frame's picture.
    at = np.minimum(np.rint(np.array([x0, y0]) * s).astype(int), full - 1)
    size = np.clip(np.rint(np.array([x1 - x0, y1 - y0]) * s).astype(int), 1, full - at)
    view["crop_at"] = at.tolist()
    first = _shown(image(cam.name, frames[0]), cam, full)
    view["full"] = jpeg_data_uri(first, None, quality)

    if x1 <= x0 or y1 <= y0:
        view["crops"] = []
        return view, None
    (ax, ay), (w, h) = at, size

    def crop(frame: int) -> str:
        # Cut from the picture as shown, where the page pastes it: each image is
        # decoded and downscaled once (the first frame's kept for its crop).
        picture = first if frame == frames[0] else _shown(image(cam.name, frame), cam, full)
        return jpeg_data_uri(picture[ay:ay + h, ax:ax + w], None, quality)

    return view, crop



def _shown(picture: np.ndarray, camera, size) -> np.ndarray:
    """A camera's picture at the size shown, ``size`` (width, height): 8-bit, downscaled
    unless it is at that size already."""
    h, w = np.shape(picture)[:2]
    if (w, h) != tuple(size) and (w, h) != (camera.width, camera.height):
        raise ValueError(f"camera {camera.name}: a {w}x{h} picture, expected "
                         f"{camera.width}x{camera.height} or the size shown, "
                         f"{size[0]}x{size[1]}")
    return downscaled(picture, tuple(int(v) for v in size))
