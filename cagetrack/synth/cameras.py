"""Synthetic camera rigs: cameras evenly spaced on a ring around the subject."""

from __future__ import annotations

import numpy as np

from cagetrack.capture.cameras import Camera


def ring_cameras(n: int, *, center, radius: float, height_offset: float, up=(0.0, 1.0, 0.0),
                 width: int, height: int, fov_deg: float = 40.0,
                 prefix: str = "cam") -> list[Camera]:
    """Cameras evenly spaced on a horizontal ring, all looking at ``center``, images upright.

    Camera ``i`` sits at ``center + height_offset * up + radius * (cos a e1 + sin a e2)``
    with ``a = 2 pi i / n``, where ``e1`` is the world axis least aligned with ``up``
    made perpendicular to it and ``e2 = up x e1``. Image y points along the projection of
    ``-up``, so the world up axis points to smaller image y.

    Parameters
    ----------
    n : int
        Number of cameras, >= 1.
    center : (3,) float64, scene units
        Point every camera looks at; it projects to the image centre
        ``((width - 1) / 2, (height - 1) / 2)``.
    radius : float, scene units
        Ring radius, > 0.
    height_offset : float, scene units
        Ring height above ``center`` along ``up``.
    up : (3,) float64
        World up direction (need not be unit length).
    width, height : int
        Image size in pixels.
    fov_deg : float
        Vertical field of view (across ``height``) in degrees, in (0, 180); square pixels.
    prefix : str
        Names are ``prefix`` + index, zero-padded to equal length.

    Returns
    -------
    list of n Camera without distortion.
    """
    center = np.asarray(center, dtype=np.float64)
    up = np.asarray(up, dtype=np.float64)
    if center.shape != (3,) or up.shape != (3,):
        raise ValueError(f"center and up must be (3,), got {center.shape} and {up.shape}")
    if n < 1 or radius <= 0.0 or not 0.0 < fov_deg < 180.0 or not np.linalg.norm(up) > 0.0:
        raise ValueError(f"need n >= 1, radius > 0, 0 < fov_deg < 180 and non-zero up; got "
                         f"n={n}, radius={radius}, fov_deg={fov_deg}, up={up.tolist()}")
    up = up / np.linalg.norm(up)
    e1 = np.eye(3)[np.argmin(np.abs(up))]
    e1 = e1 - (e1 @ up) * up
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(up, e1)
    angles = 2.0 * np.pi * np.arange(n) / n
    centers = (center + height_offset * up
               + radius * (np.cos(angles)[:, None] * e1 + np.sin(angles)[:, None] * e2))
    forward = center - centers
    forward /= np.linalg.norm(forward, axis=1, keepdims=True)
    right = np.cross(forward, up)  # x = y cross z with y = -up
    right /= np.linalg.norm(right, axis=1, keepdims=True)
    down = np.cross(forward, right)
    rotations = np.stack([right, down, forward], axis=1)  # rows: camera axes in world
    focal = 0.5 * height / np.tan(np.radians(fov_deg) / 2.0)
    K = np.array([[focal, 0.0, (width - 1) / 2.0],
                  [0.0, focal, (height - 1) / 2.0],
                  [0.0, 0.0, 1.0]])
    digits = len(str(n - 1))
    return [Camera(name=f"{prefix}{i:0{digits}d}", K=K, R=R, t=-R @ c, width=width,
                   height=height)
            for i, (R, c) in enumerate(zip(rotations, centers))]

