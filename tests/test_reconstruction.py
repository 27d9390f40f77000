"""Reconstructions checked against the silhouettes: estimated normals, carving, the kind."""

from dataclasses import replace

import numpy as np
import pytest

from cagetrack.geom import KDTree, bbox_diagonal
from cagetrack.score.scoring import render_silhouette
from cagetrack.synth import (DEFAULTS, KINDS, bend, capsule, reconstruct, ring_cameras,
                             sample_surface)
from cagetrack.track import classify, estimate_normals
from cagetrack.track.reconstruction import cone_distance, inside_silhouettes, prepare_points


def sphere_points(count, rng, radius=1.0):
    p = rng.normal(size=(count, 3))
    return radius * p / np.linalg.norm(p, axis=1, keepdims=True)


def angle_error(estimated, truth):
    """Angles (degrees) between unoriented normals."""
    cos = np.abs(np.einsum("ij,ij->i", estimated, truth))
    return np.degrees(np.arccos(np.clip(cos, 0.0, 1.0)))


def test_normals_of_a_sphere_are_radial():
    rng = np.random.default_rng(0)
    p = sphere_points(4000, rng)
    n = estimate_normals(p)
    np.testing.assert_allclose(np.linalg.norm(n, axis=1), 1.0, atol=1e-12)
    # A plane fitted to a cap tilts by less than the angle the cap spans (its 16th
    # neighbour's distance over the radius), however unevenly the cap is sampled.
    span = np.degrees(np.median(KDTree(p).query(p, k=16)[0][:, -1]))
    assert np.percentile(angle_error(n, p), 99) < span


def test_robust_normals_ignore_points_off_the_plane():
    # A plane with a tenth of its points lifted off it by up to half their spacing:
    # plain principal components tilt, the reweighted fit hardly.
    rng = np.random.default_rng(1)
    p = np.column_stack([rng.uniform(0, 1, 6000), rng.uniform(0, 1, 6000), np.zeros(6000)])
    lifted = rng.random(6000) < 0.1
    p[lifted, 2] = rng.uniform(-0.007, 0.007, lifted.sum())
    up = np.tile([0.0, 0.0, 1.0], (6000, 1))
    plain = angle_error(estimate_normals(p, passes=1), up)[~lifted]
    robust = angle_error(estimate_normals(p), up)[~lifted]
    assert np.median(robust) < 0.5 * np.median(plain)


def test_normals_need_three_points():
    with pytest.raises(ValueError, match="at least 3"):
        estimate_normals(np.zeros((2, 3)))
    with pytest.raises(ValueError, match=r"\(p, 3\)"):
        estimate_normals(np.zeros((5, 2)))


@pytest.fixture(scope="module")
def limb():
    v, f = capsule(length=0.8, radius=0.1, around=32, along=24, cap_rings=8)
    cameras = ring_cameras(6, center=v.mean(axis=0), radius=4 * bbox_diagonal(v),
                           height_offset=0.3, width=400, height=300, fov_deg=25.0)
    masks = [render_silhouette(v, f, c, closed=True) for c in cameras]
    return v, f, cameras, masks


def test_points_outside_a_silhouette_are_carved_away(limb):
    v, f, cameras, masks = limb
    rng = np.random.default_rng(2)
    surface, _ = sample_surface(v, f, 3000, rng)
    # Points on the surface stay (within the carving's tolerance of the outlines); points
    # a tenth of the diagonal off it, outside, go.
    assert inside_silhouettes(surface, masks, cameras).all()
    outward = surface + 0.1 * bbox_diagonal(v) * np.array([0.0, 1.0, 0.0])
    top = surface[:, 1] > 0.05                     # lifted clear off the limb
    assert not inside_silhouettes(outward[top], masks, cameras).any()
    # A camera that does not see the subject carves nothing.
    empty = [np.zeros_like(m) for m in masks]
    assert inside_silhouettes(outward, empty, cameras).all()


def test_cone_distance_is_zero_on_the_rims_and_large_inside(limb):
    v, f, cameras, masks = limb
    diag = bbox_diagonal(v)
    # The limb's axis is far from every cone; its surface is near some cone everywhere
    # (a convex part, seen all around), within a pixel at its depth.
    axis = np.column_stack([np.linspace(-0.3, 0.3, 50), np.zeros(50), np.zeros(50)])
    assert cone_distance(axis, masks, cameras).min() > 0.08
    rng = np.random.default_rng(3)
    surface, _ = sample_surface(v, f, 2000, rng)
    pixel = np.median(cameras[0].depth(v)) / cameras[0].K[0, 0]
    assert np.quantile(cone_distance(surface, masks, cameras), 0.9) < 0.01 * diag
    assert np.median(cone_distance(surface, masks, cameras)) < 2 * pixel


def test_prepare_points_estimates_a_surface_s_normals_and_drops_a_hull_s(limb):
    v, f, cameras, masks = limb
    rng = np.random.default_rng(4)
    p, n = sample_surface(v, f, 2000, rng)
    out = np.vstack([p, p[:10] + [0.0, 0.5, 0.0]])          # 10 points above the limb
    points, normals, oriented = prepare_points(out, None, kind="surface", masks=masks,
                                               cameras=cameras)
    assert len(points) == 2000 and not oriented
    # On the cylinder (radius 0.1), against the smooth surface's normals (the faces' are
    # 11 degrees apart around it), within the angle the 16 neighbours span.
    tube = np.abs(points[:, 0]) < 0.35
    radial = points[tube] * [0.0, 1.0, 1.0]
    radial /= np.linalg.norm(radial, axis=1, keepdims=True)
    span = np.degrees(np.median(KDTree(points).query(points, k=16)[0][:, -1]) / 0.1)
    assert np.percentile(angle_error(normals[tube], radial), 90) < span
    points, normals, oriented = prepare_points(out, None, kind="visual_hull")
    assert len(points) == 2010 and normals.shape == (2010, 3) and not oriented
    points, normals, oriented = prepare_points(p, n, kind="surface")
    assert oriented and np.array_equal(normals, n)
    with pytest.raises(ValueError, match="kind"):
        prepare_points(p, n, kind="hull")


@pytest.mark.parametrize("cameras_count", [4, 8])
def test_a_hull_is_told_from_a_surface(cameras_count):
    # The synthetic generators' three kinds of the same frame of a bent limb, in 4 or 8
    # cameras: the hull's points lie on the silhouettes' cones, the stereo cloud's and the
    # ideal cloud's turn away from them wherever no camera sees a rim.
    v, f = capsule(length=0.8, radius=0.1, around=32, along=24, cap_rings=8)
    v = bend(v, np.radians([50.0]))[0]
    cameras = ring_cameras(cameras_count, center=v.mean(axis=0),
                           radius=4 * bbox_diagonal(v), height_offset=0.3, width=400,
                           height=300, fov_deg=25.0)
    masks = [render_silhouette(v, f, c, closed=True) for c in cameras]
    diag = bbox_diagonal(v)
    decided = {}
    for kind in KINDS:
        rng = np.random.default_rng(5)
        options = replace(DEFAULTS[kind], points=4000)
        points, _ = reconstruct(kind, v, f, cameras, masks, options, rng)
        decided[kind] = classify([(points, masks)], cameras, diagonal=diag)
    assert decided["visual-hull"].kind == "visual_hull"
    assert decided["visual-hull"].share_off_cones <= 0.005
    for kind in ("points", "stereo"):
        assert decided[kind].kind == "surface" and decided[kind].share_off_cones > 0.05
    assert decided["stereo"].points <= 4000
