"""Multi-view-stereo-like reconstructions: the true surface where two cameras see it.

Stereo matching needs a surface point in at least two images. A camera sees a point
when the point projects into its image, faces it at less than :data:`MAX_VIEW_ANGLE_DEG`
from the line of sight (matching fails at grazing angles), and is not hidden behind
the surface: its depth is at most that of the camera's depth buffer of the mesh at the
four pixel centres around its projection (the largest of them; the point lies within
their square) plus one pixel's footprint. Where fewer cameras see the surface the cloud
has holes.
"""

from __future__ import annotations

import numpy as np

from cagetrack.capture.cameras import Camera
from cagetrack.geom.raster import rasterize_depth
from cagetrack.synth.points import sample_surface

MAX_VIEW_ANGLE_DEG = 75.0
MIN_VIEWS = 2
_ROUNDS = 16   # rounds of sampling before giving up on a surface mostly unseen


def depth_buffers(vertices: np.ndarray, faces: np.ndarray,
                  cameras: list[Camera]) -> list[np.ndarray]:
    """Each camera's depth buffer of the mesh, (height, width) float64, inf where empty."""
    return [rasterize_depth(cam.project(vertices), cam.depth(vertices), faces,
                            width=cam.width, height=cam.height) for cam in cameras]


def seen_by(points: np.ndarray, normals: np.ndarray, cameras: list[Camera],
            buffers: list[np.ndarray]) -> np.ndarray:
    """Which cameras see which surface points (see the module docstring).

    Parameters
    ----------
    points : (n, 3) float array, scene units
        Points on the mesh the ``buffers`` were rendered from.
    normals : (n, 3) float array
        Unit outward normals there.
    cameras : list of Camera
    buffers : list of (height, width) float arrays
        :func:`depth_buffers` of the mesh, same order as ``cameras``.

    Returns
    -------
    (n, c) bool
    """
    points = np.asarray(points, dtype=np.float64)
    normals = np.asarray(normals, dtype=np.float64)
    cos_max = np.cos(np.radians(MAX_VIEW_ANGLE_DEG))
    seen = np.zeros((points.shape[0], len(cameras)), dtype=bool)
    for c, (cam, buf) in enumerate(zip(cameras, buffers)):
        ray = cam.center - points
        dist = np.linalg.norm(ray, axis=1)
        z = cam.depth(points)
        with np.errstate(invalid="ignore", divide="ignore"):
            u, v = cam.project(points).T
            ok = ((z > 0.0) & (u >= 0) & (u <= cam.width - 1) & (v >= 0)
                  & (v <= cam.height - 1)
                  & (np.einsum("ij,ij->i", normals, ray) >= cos_max * dist))
        u0 = np.floor(u[ok]).astype(np.int64)
        v0 = np.floor(v[ok]).astype(np.int64)
        u1, v1 = np.minimum(u0 + 1, cam.width - 1), np.minimum(v0 + 1, cam.height - 1)
        nearest = np.max([buf[v0, u0], buf[v0, u1], buf[v1, u0], buf[v1, u1]], axis=0)
        footprint = z[ok] / min(cam.K[0, 0], cam.K[1, 1])
        ok[ok] = z[ok] <= nearest + footprint
        seen[:, c] = ok
    return seen


def stereo_points(vertices: np.ndarray, faces: np.ndarray, cameras: list[Camera],
                  count: int, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """Points uniform in area on the part of the mesh seen by >= :data:`MIN_VIEWS` cameras.

    Sampled on the whole surface in rounds of ``count`` points, keeping those seen,
    until there are ``count`` of them (fewer when 16 rounds do not find them all).

    Parameters
    ----------
    vertices : (m, 3) float array, scene units
    faces : (f, 3) int array, outward-oriented
    cameras : list of Camera
    count : int
    rng : numpy.random.Generator

    Returns
    -------
    points : (p, 3) float64, scene units, in random order, p <= count
    normals : (p, 3) float64, unit outward normals of the faces they lie on
    """
    buffers = depth_buffers(vertices, faces, cameras)
    kept_points, kept_normals, total = [np.zeros((0, 3))], [np.zeros((0, 3))], 0
    for _ in range(_ROUNDS):
        if total >= count:
            break
        p, n = sample_surface(vertices, faces, count, rng)
        keep = seen_by(p, n, cameras, buffers).sum(axis=1) >= MIN_VIEWS
        kept_points.append(p[keep])
        kept_normals.append(n[keep])
        total += int(keep.sum())
    return np.vstack(kept_points)[:count], np.vstack(kept_normals)[:count]
