"""Multi-view-stereo-like clouds: the depth buffer they are tested against, visibility
on spheres seen by two cameras, their noise and their clustered outliers."""

import numpy as np
import pytest
from scipy.cluster.hierarchy import fcluster, linkage

from test_raster import centres_inside, icosphere

from cagetrack.capture.cameras import Camera
from cagetrack.geom.mesh import bbox_diagonal
from cagetrack.geom.raster import rasterize_depth, rasterize_silhouette
from cagetrack.synth.capture import ring_rig
from cagetrack.synth.points import (CLUSTER_OFFSET, CLUSTER_SPREAD, OUTLIER_CLUSTERS,
                                    PointCloudOptions, corrupt, outlier_count)
from cagetrack.synth.reconstruction import reconstruct
from cagetrack.synth.stereo import MAX_VIEW_ANGLE_DEG, stereo_points

W, H = 64, 48
K = np.array([[60.0, 0.0, 31.5], [0.0, 60.0, 23.5], [0.0, 0.0, 1.0]])
RADIUS = 0.5
CENTRE = np.array([0.2, 1.0, -0.3])


def camera(width=W, height=H):
    """At the world origin looking along +z: camera and world coordinates agree."""
    return Camera(name="c", K=K, R=np.eye(3), t=np.zeros(3), width=width, height=height)


def plane_depth(tri, width=W, height=H):
    """(h, w) depth of each pixel centre's ray on the plane of a camera-space triangle."""
    normal = np.cross(tri[1] - tri[0], tri[2] - tri[0])
    y, x = np.mgrid[0:height, 0:width].astype(np.float64)
    ray = np.stack([(x - K[0, 2]) / K[0, 0], (y - K[1, 2]) / K[1, 1], np.ones_like(x)], -1)
    return (normal @ tri[0]) / (ray @ normal)        # z of the hit: the ray has z = 1


def test_depth_buffer_is_the_nearest_plane_at_every_pixel_centre():
    rng = np.random.default_rng(3)
    cam = camera()
    # Random triangles at depths 2 to 6, tilted, overlapping and crossing one another.
    xy = rng.uniform(-2.0, 2.0, size=(12, 3, 2))
    z = rng.uniform(2.0, 6.0, size=(12, 3, 1))
    tris = np.concatenate([xy * z / 3.0, z], axis=2)
    v, f = tris.reshape(-1, 3), np.arange(36).reshape(-1, 3)
    uv = cam.project(v)
    got = rasterize_depth(uv, cam.depth(v), f, width=W, height=H)
    inside = centres_inside(uv.reshape(-1, 3, 2))
    want = np.where(inside, [plane_depth(t) for t in tris], np.inf).min(axis=0)
    assert np.isfinite(want).sum() > 500 and (inside.sum(axis=0) > 1).sum() > 100
    np.testing.assert_array_equal(np.isfinite(got),
                                  rasterize_silhouette(uv, f, width=W, height=H))
    np.testing.assert_allclose(got[np.isfinite(want)], want[np.isfinite(want)], rtol=1e-9)
    assert np.isinf(got[~np.isfinite(want)]).all()


def test_depth_buffer_skips_triangles_through_the_camera_plane():
    cam = camera()
    v = np.array([[-1.0, -1.0, 2.0], [1.0, -1.0, 2.0], [0.0, 1.0, -1.0],     # crosses z = 0
                  [-1.0, -1.0, 3.0], [1.0, -1.0, 3.0], [0.0, 1.0, 3.0]])
    f = np.array([[0, 1, 2], [3, 4, 5]])
    got = rasterize_depth(cam.project(v), cam.depth(v), f, width=W, height=H)
    assert np.isfinite(got).any()
    np.testing.assert_allclose(got[np.isfinite(got)], 3.0)
    with pytest.raises(ValueError, match="depth must be"):
        rasterize_depth(cam.project(v), np.ones(5), f, width=W, height=H)


def sphere(centre=CENTRE, radius=RADIUS):
    v, f = icosphere(4)
    return v * radius + centre, f


def two_cameras(vertices):
    """Two cameras 90 degrees apart on a ring (the first two of four): +x and -z."""
    return ring_rig(vertices[None], cameras=4, width=640, height=480)[:2]


def view_angle(points, centre, cameras):
    """(n, c) angle in degrees between the sphere's normal and the direction to each
    camera."""
    n = (points - centre) / np.linalg.norm(points - centre, axis=1, keepdims=True)
    out = []
    for cam in cameras:
        ray = cam.center - points
        cos = np.einsum("ij,ij->i", n, ray) / np.linalg.norm(ray, axis=1)
        out.append(np.degrees(np.arccos(np.clip(cos, -1, 1))))
    return np.stack(out, axis=1)


def test_stereo_points_are_on_the_sphere_where_both_cameras_see_it():
    v, f = sphere()
    cams = two_cameras(v)
    points, normals = stereo_points(v, f, cams, 20000, np.random.default_rng(0))
    assert points.shape == normals.shape == (20000, 3)
    radius = np.linalg.norm(points - CENTRE, axis=1)
    inner = RADIUS * np.cos(np.radians(3.0))       # the icosphere's faces span < 6 degrees
    assert radius.min() >= inner and radius.max() <= RADIUS + 1e-12
    angle = view_angle(points, CENTRE, cams)
    # Analytically visible, (p - c) . (camera - p) > 0, from both (the only) cameras;
    # within the 75 degree limit up to the faces' tilt against the sphere's normal.
    assert (angle < 90.0).all()
    assert angle.max() < MAX_VIEW_ANGLE_DEG + 3.0
    # The part both cameras see well has no hole: with n points spread over at most the
    # sphere's area A, a disc of radius 4 sqrt(A / n) is empty with probability e^-16pi.
    probe = icosphere(5)[0] * RADIUS + CENTRE
    probe = probe[(view_angle(probe, CENTRE, cams) < MAX_VIEW_ANGLE_DEG - 5.0).all(axis=1)]
    assert len(probe) > 200
    gap = np.min(np.linalg.norm(probe[:, None] - points[None, ::4], axis=2), axis=1)
    assert gap.max() < 4 * np.sqrt(4 * np.pi * RADIUS ** 2 / 5000)


def test_stereo_points_hidden_from_one_camera_are_left_out():
    # A small sphere behind a big one as the camera on +x sees it, partly peeking out
    # where the camera on -z sees it too.
    big, f = sphere()
    small, _ = sphere(centre=CENTRE + [-0.7, 0.0, -0.45], radius=0.2)
    v = np.vstack([big, small])
    faces = np.vstack([f, f + len(big)])
    cams = two_cameras(v)
    assert cams[0].center[0] > CENTRE[0] + 2       # on +x
    points, _ = stereo_points(v, faces, cams, 30000, np.random.default_rng(1))
    on_small = np.linalg.norm(points - small.mean(axis=0), axis=1) < 0.21
    p = points[on_small]
    # Distance from the big sphere's centre to the segment from camera 0 to each point.
    eye = cams[0].center
    seg = p - eye
    t = np.clip(((CENTRE - eye) @ seg.T) / np.einsum("ij,ij->i", seg, seg), 0, 1)
    clearance = np.linalg.norm(eye + t[:, None] * seg - CENTRE, axis=1) - RADIUS
    # Two pixels' footprint at the big sphere's depth: the depth test reads the buffer at
    # the four pixel centres around a projection.
    footprint = 2 * cams[0].depth(CENTRE[None])[0] / cams[0].K[0, 0]
    assert len(p) > 100
    assert clearance.min() > -footprint
    # What the depth test left out: a good part of the small sphere faces both cameras
    # within the angle limit, but camera 0 sees it through the big sphere.
    facing = (view_angle(small, small.mean(axis=0), cams) < MAX_VIEW_ANGLE_DEG).all(axis=1)
    behind = (np.linalg.norm(np.cross(small - eye, CENTRE - eye), axis=1)
              / np.linalg.norm(small - eye, axis=1) < RADIUS - footprint)
    assert (facing & behind).sum() > 100


def stereo(options, seed=7):
    v, f = sphere()
    cams = two_cameras(v)
    masks = [rasterize_silhouette(c.project(v), f, width=c.width, height=c.height)
             for c in cams]
    points, normals = reconstruct("stereo", v, f, cams, masks, options,
                                  np.random.default_rng(seed))
    assert normals is None
    return points, bbox_diagonal(v)


def test_stereo_noise_has_the_stated_standard_deviation():
    sigma = 0.004
    clean, diag = stereo(PointCloudOptions(points=20000, noise=0.0, outliers=0.02))
    noisy, _ = stereo(PointCloudOptions(points=20000, noise=sigma, outliers=0.02))
    diff = noisy - clean
    moved = np.abs(diff).max(axis=1) > 0
    assert (~moved).sum() == outlier_count(PointCloudOptions(points=20000, outliers=0.02))
    d = diff[moved] / (sigma * diag)                  # should be N(0, 1) per coordinate
    n = len(d)
    # Sample standard deviation of n normal draws: relative standard error 1/sqrt(2n);
    # the mean: 1/sqrt(n). Bounds at 5 standard errors.
    np.testing.assert_array_less(np.abs(d.std(axis=0) - 1), 5 / np.sqrt(2 * n))
    np.testing.assert_array_less(np.abs(d.mean(axis=0)), 5 / np.sqrt(n))
    assert abs(np.corrcoef(d.T)[0, 1]) < 5 / np.sqrt(n)        # independent coordinates


def test_outliers_float_off_the_surface_in_a_few_clusters():
    v, f = sphere()
    diag = bbox_diagonal(v)
    rng = np.random.default_rng(5)
    surface, normals = stereo_points(v, f, two_cameras(v), 9000, rng)
    options = PointCloudOptions(points=10000, noise=0.0, outliers=0.1)
    points, outlier = corrupt(surface, normals, options, diag, rng)
    assert outlier.sum() == 1000 and len(points) == 10000
    out = points[outlier]
    labels = fcluster(linkage(out, method="single"), t=4 * CLUSTER_SPREAD * diag,
                      criterion="distance")
    assert 1 <= labels.max() <= OUTLIER_CLUSTERS
    for k in range(1, labels.max() + 1):
        blob = out[labels == k]
        centre = blob.mean(axis=0)
        # Blob centres float CLUSTER_OFFSET diagonals off the surface; a blob's mean is
        # within 3 spreads / sqrt(its size) of its centre (two merged blobs: between two).
        off = (np.linalg.norm(centre - CENTRE) - RADIUS) / diag
        slack = 3 * CLUSTER_SPREAD * np.sqrt(3 / len(blob)) + 0.002   # + faceting
        assert CLUSTER_OFFSET[0] - slack < off < CLUSTER_OFFSET[1] + slack
        assert np.linalg.norm(blob - centre, axis=1).max() < 10 * CLUSTER_SPREAD * diag
    np.testing.assert_array_equal(points[~outlier].shape, (9000, 3))
