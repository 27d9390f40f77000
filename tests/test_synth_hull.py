"""Visual hulls carved from rendered silhouettes: a sphere and two legs in a ring of
cameras, checked against the exact hull of their continuous silhouettes."""

import cv2
import numpy as np
import pytest

from conftest import box_cage
from test_raster import icosphere

from cagetrack.capture.cameras import Camera
from cagetrack.geom.raster import rasterize_silhouette
from cagetrack.synth.cameras import ring_cameras
from cagetrack.synth.capture import ring_rig
from cagetrack.synth.hull import carve, hull_points, in_silhouettes

BISECTIONS = 6                      # hull_points' default
CENTRE = np.array([0.3, 1.2, -0.4])
RADIUS = 0.5
VOXELS = 80                         # along the bounding-box diagonal


def render(parts, cameras):
    """Silhouettes of the union of meshes ``parts`` [(vertices, faces)] in ``cameras``."""
    v = np.vstack([p[0] for p in parts])
    offsets = np.cumsum([0] + [len(p[0]) for p in parts[:-1]])
    f = np.vstack([p[1] + o for p, o in zip(parts, offsets)])
    return [rasterize_silhouette(c.project(v), f, width=c.width, height=c.height)
            for c in cameras]


def signed_distance(uv, polygon):
    """Image distance (pixels) of points ``uv`` (n, 2) to a convex polygon (m, 2) in
    counter-clockwise order, positive inside."""
    a, b = polygon, np.roll(polygon, -1, axis=0)
    edge = b - a
    rel = uv[:, None, :] - a[None]                                     # (n, m, 2)
    t = np.clip(np.einsum("nmk,mk->nm", rel, edge) / (edge ** 2).sum(axis=1), 0, 1)
    dist = np.linalg.norm(rel - t[..., None] * edge, axis=2).min(axis=1)
    cross = edge[None, :, 0] * rel[..., 1] - edge[None, :, 1] * rel[..., 0]
    # Image y points down, so a polygon counter-clockwise on screen has cross <= 0 inside.
    inside = (cross <= 0).all(axis=1) | (cross >= 0).all(axis=1)
    return np.where(inside, dist, -dist)


def silhouette_distance(points, parts, camera):
    """Signed image distance of points to the silhouette of convex ``parts`` (pixels)."""
    uv = camera.project(points)
    best = np.full(len(points), -np.inf)
    for vertices, _ in parts:
        hull = cv2.convexHull(camera.project(vertices).astype(np.float32)).reshape(-1, 2)
        best = np.maximum(best, signed_distance(uv, hull.astype(np.float64)))
    return best


def pixel_tolerance(points, camera, voxel):
    """How far (pixels) a hull point may be from the boundary of a silhouette it lies on.

    The mask's boundary, read at the nearest pixel centre, is within half a pixel's
    diagonal of the continuous silhouette; bisection leaves the point within
    voxel / 2**(BISECTIONS + 1) of a boundary, which projects to at most twice that
    times f / z (the projection's Jacobian is f / z times at most 1 + tan of the half
    field of view).
    """
    f = min(camera.K[0, 0], camera.K[1, 1])
    return np.sqrt(0.5) + 2 * voxel / 2 ** (BISECTIONS + 1) * f / camera.depth(points)


def assert_on_visual_hull(points, parts, cameras, voxel):
    """Inside every camera's silhouette and on the boundary of at least one's."""
    sd = np.stack([silhouette_distance(points, parts, c) for c in cameras], axis=1)
    tol = np.stack([pixel_tolerance(points, c, voxel) for c in cameras], axis=1)
    assert (sd >= -tol).all(), f"outside a silhouette by {(-sd - tol).max():.3g} px"
    assert ((sd <= tol).any(axis=1)).all(), "points inside the hull, on no boundary"


@pytest.fixture(scope="module")
def sphere():
    v, f = icosphere(4)
    return v * RADIUS + CENTRE, f


@pytest.fixture(scope="module")
def sphere_hull(sphere):
    cams = ring_rig(sphere[0][None], cameras=4, width=640, height=640)
    masks = render([sphere], cams)
    v = sphere[0]
    points, outward = hull_points(masks, cams, (v.min(axis=0), v.max(axis=0)),
                                  voxels=VOXELS, count=10 ** 7,
                                  rng=np.random.default_rng(0))
    voxel = np.linalg.norm(v.max(axis=0) - v.min(axis=0)) / VOXELS
    return cams, masks, points, outward, voxel


def test_sphere_hull_points_lie_on_the_visual_hull(sphere, sphere_hull):
    cams, _, points, _, voxel = sphere_hull
    assert len(points) > 5000                     # all transitions of an 80-voxel grid
    assert_on_visual_hull(points, [sphere], cams, voxel)


def test_sphere_hull_is_outside_the_sphere_and_on_it_at_the_rims(sphere, sphere_hull):
    cams, _, points, _, voxel = sphere_hull
    v, f = sphere
    tri = v[f]
    normal = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    inner = np.abs(np.einsum("ij,ij->i", normal / np.linalg.norm(normal, axis=1)[:, None],
                             tri[:, 0] - CENTRE)).min()    # the mesh's inscribed sphere
    # A point inside the sphere of radius inner by d is inside every silhouette by at
    # least d f / D pixels (D: the camera's distance to the centre), so on the boundary of
    # none once that exceeds the pixel tolerance.
    dist = np.array([np.linalg.norm(c.center - CENTRE) for c in cams])
    focal = cams[0].K[0, 0]
    near = np.min([c.depth(CENTRE[None])[0] for c in cams]) - RADIUS
    tol = (np.sqrt(0.5) + 2 * voxel / 2 ** (BISECTIONS + 1) * focal / near) * dist.max() / focal
    assert tol < 0.15 * voxel                     # "within a small fraction of a voxel"
    radius = np.linalg.norm(points - CENTRE, axis=1)
    assert radius.min() >= inner - tol
    # Camera i sees the sphere's rim where the direction from the centre makes the angle
    # arccos(r / D) with the direction to the camera; within 2 degrees of it the cone
    # tangent along the rim is within r (1 / cos 2deg - 1) of the sphere.
    u = (points - CENTRE) / radius[:, None]
    axis = np.array([(c.center - CENTRE) / d for c, d in zip(cams, dist)])
    angle = np.arccos(np.clip(u @ axis.T, -1, 1))
    off_rim = np.abs(angle - np.arccos(RADIUS / dist)).min(axis=1)
    rim = off_rim < np.radians(2.0)
    assert rim.sum() > 500
    bound = RADIUS / np.cos(np.radians(2.0)) + tol
    assert radius[rim].max() <= bound
    # Between four cameras at right angles the hull bulges to r / cos(35 deg) = 1.22 r.
    assert radius.max() > 1.15 * RADIUS


def test_outward_directions_point_out_of_the_hull(sphere_hull):
    cams, masks, points, outward, voxel = sphere_hull
    assert np.allclose(np.abs(outward).sum(axis=1), 1.0)           # unit grid axes
    assert in_silhouettes(points - voxel / 4 * outward, masks, cams).mean() > 0.99
    assert in_silhouettes(points + voxel / 4 * outward, masks, cams).mean() < 0.01


def test_the_hull_fills_part_of_the_gap_between_two_legs():
    # Two upright boxes ("legs") 0.32 apart along x, seen by three cameras at 120 degrees:
    # the one on the x axis sees them overlap, the other two see through the middle of
    # the gap but not beside the legs.
    w, s = 0.2, 0.36
    legs = [box_cage((x - w, 0.0, -w), (x + w, 1.6, w)) for x in (-s, s)]
    cams = ring_rig(np.vstack([v for v, _ in legs])[None], cameras=3, width=640, height=640)
    masks = render(legs, cams)
    lo, hi = np.array([-s - w, 0.0, -w]), np.array([s + w, 1.6, w])
    voxels = 120
    voxel = np.linalg.norm(hi - lo) / voxels
    origin = lo - 3 * voxel
    shape = tuple(np.ceil((hi - lo) / voxel).astype(int) + 7)
    occupied = carve(masks, cams, origin=origin, voxel=voxel, shape=shape)
    centres = origin + voxel * np.argwhere(np.ones(shape, bool))
    # Exact: a point is in the visual hull of the continuous silhouettes when its ray
    # from every camera meets a leg; shrunk or grown by 3 pixels at the farthest depth.
    margin = 3 * max(c.depth(centres).max() / c.K[0, 0] for c in cams)
    must = np.ones(len(centres), bool)
    may = np.ones(len(centres), bool)
    for cam in cams:
        must &= np.any([ray_hits_box(cam.center, centres, bl + margin, bh - margin)
                        for bl, bh in ((v.min(0), v.max(0)) for v, _ in legs)], axis=0)
        may &= np.any([ray_hits_box(cam.center, centres, bl - margin, bh + margin)
                       for bl, bh in ((v.min(0), v.max(0)) for v, _ in legs)], axis=0)
    occupied = occupied.reshape(-1)
    assert occupied[must].all() and not occupied[~may].any()
    gap = ((np.abs(centres[:, 0]) < s - w - margin) & (np.abs(centres[:, 2]) < w)
           & (centres[:, 1] > margin) & (centres[:, 1] < 1.6 - margin))
    assert 0.2 < must[gap].mean() and (~may[gap]).mean() > 0.2   # fills part of the gap
    middle = np.argmin(np.linalg.norm(centres - [0.0, 0.8, 0.0], axis=1))
    assert not may[middle]                            # and not its middle
    points, _ = hull_points(masks, cams, (lo, hi), voxels=voxels, count=10 ** 7,
                            rng=np.random.default_rng(1))
    assert_on_visual_hull(points, legs, cams, voxel)
    in_gap = (np.abs(points[:, 0]) < s - w - margin) & (np.abs(points[:, 2]) < w)
    assert in_gap.sum() > 100                         # its surface runs through the gap


def ray_hits_box(origin, points, lo, hi):
    """Whether the ray from ``origin`` through each point meets the box [lo, hi]."""
    d = points - origin
    with np.errstate(divide="ignore", invalid="ignore"):
        t1, t2 = (lo - origin) / d, (hi - origin) / d
    near = np.nanmax(np.minimum(t1, t2), axis=1)
    far = np.nanmin(np.maximum(t1, t2), axis=1)
    return (near <= far) & (far > 0)


def test_carve_decides_blocks_exactly_as_voxel_by_voxel(sphere):
    # Cameras so close that the sphere leaves their images, inside a grid that reaches
    # behind them: blocks partly outside an image, partly behind a camera.
    cams = ring_cameras(5, center=CENTRE, radius=1.5, height_offset=0.1, width=90,
                        height=70, fov_deg=30.0)
    masks = render([sphere], cams)
    assert all(m[0].any() and m[-1].any() for m in masks)
    origin, voxel, shape = CENTRE - 1.8, 0.036, (101, 97, 103)
    assert np.linalg.norm(cams[0].center - CENTRE) < 1.8
    got = carve(masks, cams, origin=origin, voxel=voxel, shape=shape)
    every = origin + voxel * np.argwhere(np.ones(shape, bool))
    want = in_silhouettes(every, masks, cams).reshape(shape)
    assert want.sum() > 5000 and (~want).sum() > 5000
    np.testing.assert_array_equal(got, want)


def test_in_silhouettes_reads_the_nearest_pixel_and_nothing_outside():
    cam = Camera(name="c", K=[[100.0, 0, 10.0], [0, 100.0, 10.0], [0, 0, 1]], R=np.eye(3),
                 t=[0.0, 0.0, 0.0], width=20, height=20)
    mask = np.zeros((20, 20), bool)
    mask[10, 12] = True
    mask[0, 0] = True
    # Points at depth 1 projecting to x = 12 +- 0.4 and 12.6, y = 10; one past the image's
    # right edge; one behind the camera whose mirrored projection lands on pixel (0, 0).
    uv = np.array([[11.6, 10.0], [12.4, 10.0], [12.6, 10.0], [20.2, 10.0]])
    points = np.c_[(uv - 10.0) / 100.0, np.ones(4)]
    points = np.vstack([points, [[0.1, 0.1, -1.0]]])
    assert cam.project(points[-1:]).round().tolist() == [[0.0, 0.0]]
    np.testing.assert_array_equal(in_silhouettes(points, [mask], [cam]),
                                  [True, True, False, False, False])


def test_an_empty_hull_is_an_error(sphere):
    cams = ring_rig(sphere[0][None], cameras=2, width=40, height=30)
    masks = [np.zeros((30, 40), bool)] * 2
    v = sphere[0]
    with pytest.raises(ValueError, match="visual hull is empty"):
        hull_points(masks, cams, (v.min(0), v.max(0)), voxels=20, count=10,
                    rng=np.random.default_rng(0))
