"""Synthetic reconstructions: point clouds of a frame's surface with no correspondence to
the template, and the errors reconstructions make.

:func:`point_cloud` is the ideal kind: uniform in area on the true surface, shuffled,
with Gaussian noise along every axis and a fraction of outliers spread uniformly in the
(slightly enlarged) bounding box. :func:`corrupt` gives the other kinds
(:mod:`cagetrack.synth.hull`, :mod:`cagetrack.synth.stereo`) their noise and outliers
in clusters, as multi-view stereo leaves them.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from cagetrack.geom.mesh import bbox_diagonal


@dataclass(frozen=True)
class PointCloudOptions:
    """How a frame's point cloud is made.

    Attributes
    ----------
    points : int
        Number of points, outliers included, >= 1.
    noise : float
        Standard deviation of the Gaussian noise on every coordinate, as a fraction of
        the frame's bounding-box diagonal, >= 0.
    outliers : float
        Fraction of the points that are outliers, in [0, 1).
    voxels : int
        Visual hulls only: grid cells along the bounding-box diagonal, >= 1.
    """

    points: int = 20000
    noise: float = 0.001
    outliers: float = 0.01
    voxels: int = 300

    def __post_init__(self):
        if int(self.points) != self.points or self.points < 1:
            raise ValueError(f"points must be an integer >= 1, got {self.points}")
        if not self.noise >= 0:
            raise ValueError(f"noise must be >= 0, got {self.noise}")
        if not 0 <= self.outliers < 1:
            raise ValueError(f"outliers must be in [0, 1), got {self.outliers}")
        if int(self.voxels) != self.voxels or self.voxels < 1:
            raise ValueError(f"voxels must be an integer >= 1, got {self.voxels}")


def sample_surface(vertices: np.ndarray, faces: np.ndarray, count: int,
                   rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """Points uniformly distributed in area on a triangle mesh, with the faces' normals.

    Parameters
    ----------
    vertices : (m, 3) float array, scene units
    faces : (f, 3) int array, outward-oriented
    count : int
    rng : numpy.random.Generator

    Returns
    -------
    points : (count, 3) float64, scene units
    normals : (count, 3) float64, unit outward normals of the faces sampled
    """
    v = np.asarray(vertices, dtype=np.float64)
    tri = v[np.asarray(faces, dtype=np.int64)]
    cross = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    area = np.linalg.norm(cross, axis=1)
    if not area.sum() > 0:
        raise ValueError("the mesh has no area to sample")
    face = rng.choice(len(area), size=count, p=area / area.sum())
    # Uniform barycentrics: fold the unit square's upper triangle onto the lower one.
    a, b = rng.random(count), rng.random(count)
    fold = a + b > 1
    a[fold], b[fold] = 1 - a[fold], 1 - b[fold]
    t = tri[face]
    points = t[:, 0] + a[:, None] * (t[:, 1] - t[:, 0]) + b[:, None] * (t[:, 2] - t[:, 0])
    normals = cross[face] / np.maximum(area[face], np.finfo(float).tiny)[:, None]
    return points, normals


def point_cloud(vertices: np.ndarray, faces: np.ndarray, options: PointCloudOptions,
                rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """One frame's synthetic reconstruction.

    Parameters
    ----------
    vertices : (m, 3) float array, scene units
    faces : (f, 3) int array
    options : PointCloudOptions
    rng : numpy.random.Generator

    Returns
    -------
    points : (p, 3) float64, scene units, shuffled
    normals : (p, 3) float64, unit: the surface's normal for surface points, a random
        direction for outliers
    outlier : (p,) bool, which points are outliers
    """
    n_out = int(round(options.outliers * options.points))
    n_in = options.points - n_out
    pts, nrm = sample_surface(vertices, faces, n_in, rng)
    v = np.asarray(vertices, dtype=np.float64)
    pts = pts + rng.normal(scale=options.noise * bbox_diagonal(v), size=pts.shape)
    lo, hi = v.min(axis=0), v.max(axis=0)
    pad = 0.05 * (hi - lo)   # outliers also just outside the subject, as MVS leaves them
    out_pts = rng.uniform(lo - pad, hi + pad, size=(n_out, 3))
    out_nrm = rng.normal(size=(n_out, 3))
    out_nrm /= np.maximum(np.linalg.norm(out_nrm, axis=1, keepdims=True), 1e-12)
    order = rng.permutation(options.points)
    outlier = np.r_[np.zeros(n_in, bool), np.ones(n_out, bool)][order]
    return (np.vstack([pts, out_pts])[order], np.vstack([nrm, out_nrm])[order], outlier)


# Clustered outliers: how many blobs, how far their centres float off the surface and
# how wide they are, as fractions of the bounding-box diagonal.
OUTLIER_CLUSTERS = 5
CLUSTER_OFFSET = (0.01, 0.04)
CLUSTER_SPREAD = 0.004


def outlier_count(options: PointCloudOptions) -> int:
    """How many of ``options.points`` are outliers."""
    return int(round(options.outliers * options.points))


def corrupt(points: np.ndarray, outward: np.ndarray, options: PointCloudOptions,
            diagonal: float, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """A reconstruction's errors: Gaussian noise on every point, outliers in clusters.

    The noise is drawn whatever its scale, so clouds made with the same generator and
    different ``options.noise`` differ by the noise alone. Each of
    :data:`OUTLIER_CLUSTERS` blobs (fewer when there are fewer outliers) is an isotropic
    Gaussian of :data:`CLUSTER_SPREAD` diagonals per coordinate, centred a distance in
    :data:`CLUSTER_OFFSET` diagonals off a random input point along its ``outward``
    direction; each outlier joins a random blob.

    Parameters
    ----------
    points : (p, 3) float array, scene units
        Points on the reconstructed surface, not yet noisy.
    outward : (p, 3) float array
        Unit directions off the surface at ``points``.
    options : PointCloudOptions
        ``noise`` and ``outliers`` (with ``points``, :func:`outlier_count`) are used.
    diagonal : float, scene units
        The frame's bounding-box diagonal, the unit of noise and outliers.
    rng : numpy.random.Generator

    Returns
    -------
    points : (p + o, 3) float64, scene units, shuffled
    outlier : (p + o,) bool, which points are outliers
    """
    base = np.asarray(points, dtype=np.float64)
    n_out = outlier_count(options) if len(base) else 0
    pts = base + rng.normal(size=base.shape) * (options.noise * diagonal)
    clusters = min(OUTLIER_CLUSTERS, n_out)
    anchor = rng.choice(len(base), size=clusters, replace=False)
    centre = (base[anchor] + np.asarray(outward, dtype=np.float64)[anchor]
              * rng.uniform(*CLUSTER_OFFSET, size=(clusters, 1)) * diagonal)
    member = rng.integers(clusters, size=n_out) if clusters else np.zeros(0, np.int64)
    out_pts = centre[member] + rng.normal(scale=CLUSTER_SPREAD * diagonal, size=(n_out, 3))
    order = rng.permutation(len(pts) + n_out)
    outlier = np.r_[np.zeros(len(pts), bool), np.ones(n_out, bool)][order]
    return np.vstack([pts, out_pts])[order], outlier
