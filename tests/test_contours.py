"""Silhouette terms: observed contours, their planes, and tracking from silhouettes alone."""

import numpy as np
import pytest
from scipy.spatial import cKDTree

from cagetrack.geom.mesh import bbox_diagonal, vertex_normals
from cagetrack.score.scoring import render_silhouette
from cagetrack.synth.cameras import ring_cameras
from cagetrack.synth.points import PointCloudOptions, point_cloud
from cagetrack.track.contour_terms import RimInsets, match_contours
from cagetrack.track.contours import Contours, contour_views, outline
from cagetrack.track.surface import farthest_point_subsample
from cagetrack.track import Frame, Tracker, TrackOptions
from conftest import rigid_cages, surface_rms


def disc(width=120, height=100, centre=(60.0, 45.0), radius=30.0):
    rows, cols = np.mgrid[0:height, 0:width]
    return (cols - centre[0]) ** 2 + (rows - centre[1]) ** 2 <= radius ** 2


def camera(width=120, height=100):
    return ring_cameras(1, center=(0.0, 0.0, 0.0), radius=3.0, height_offset=0.0,
                        width=width, height=height)[0]


def test_a_disc_contour_lies_on_its_edge_with_outward_normals():
    points, normals = outline(disc(), camera(), spacing=2.0)
    offset = points - (60.0, 45.0)
    # Pixel centres inside the circle, moved half a pixel out: within a pixel of it.
    assert np.abs(np.linalg.norm(offset, axis=1) - 30.0).max() < 1.0
    radial = offset / np.linalg.norm(offset, axis=1, keepdims=True)
    assert np.einsum("ij,ij->i", normals, radial).min() > 0.9
    # Every second pixel of a chain of about 2 pi 30 pixels.
    assert 0.8 * np.pi * 30 < len(points) < 1.2 * np.pi * 30


def test_a_hole_is_outlined_with_normals_into_it_and_the_image_border_is_not():
    mask = np.zeros((100, 120), dtype=bool)
    mask[20:80, :60] = True                                 # cut by the left border
    mask[40:60, 20:40] = False                              # a hole
    points, normals = outline(mask, camera(), spacing=1.0)
    assert (points[:, 0] > 0.5).all()                       # nothing on the border
    hole = (points[:, 0] > 15) & (points[:, 0] < 45) & (points[:, 1] > 35) & (points[:, 1] < 65)
    towards = (30.0, 50.0) - points[hole]
    assert hole.sum() > 40
    assert (np.einsum("ij,ij->i", normals[hole], towards) > 0).all()
    assert outline(np.zeros((100, 120), dtype=bool), camera(), spacing=1.0)[0].shape == (0, 2)


def test_planes_pass_through_the_centre_and_the_tangent_line():
    cam = camera()
    view = Contours.build([outline(disc(), cam, spacing=3.0)], [cam])
    normal, offset = view.plane_normals, view.plane_offsets
    np.testing.assert_allclose(normal @ cam.center + offset, 0.0, atol=1e-9)
    # A 3-D point on the ray through a contour point is on its plane; one on the ray
    # through a pixel further out along the image normal is outside (positive).
    k = 5
    ray = np.linalg.solve(cam.K @ cam.R, np.append(view.points[k], 1.0))
    on = cam.center + 2.5 * ray / np.linalg.norm(ray)
    assert abs(normal[k] @ on + offset[k]) < 1e-9
    out_px = view.points[k] + 2.0 * view.normals[k]
    ray = np.linalg.solve(cam.K @ cam.R, np.append(out_px, 1.0))
    assert normal[k] @ (cam.center + 2.5 * ray / np.linalg.norm(ray)) + offset[k] > 0


def test_every_camera_sees_the_samples_as_it_projects_them():
    # seen() against each camera's own projection, a finite difference along the
    # normal, and the cosine from the viewing ray itself.
    cams = ring_cameras(3, center=(0.0, 0.0, 0.0), radius=3.0, height_offset=0.5,
                        width=120, height=100)
    outlines = [outline(disc(), c, spacing=3.0) for c in cams]
    view = Contours.build(outlines, cams)
    rng = np.random.default_rng(0)
    x = rng.uniform(-0.3, 0.3, (50, 3))
    n = rng.standard_normal((50, 3))
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    uv, direction, cos = view.seen(x, n)
    for k, c in enumerate(cams):
        np.testing.assert_allclose(uv[k], c.project(x), atol=1e-9)
        eps = 1e-6
        np.testing.assert_allclose(direction[k], (c.project(x + eps * n) - c.project(x)) / eps,
                                   rtol=1e-4, atol=1e-3)
        ray = x - c.center
        np.testing.assert_allclose(cos[k], np.einsum("ij,ij->i", n, ray)
                                   / np.linalg.norm(ray, axis=1), atol=1e-12)
def ring(rig, count=6, size=(320, 240)):
    centre = rig.template_vertices.mean(axis=0)
    return ring_cameras(count, center=centre, radius=4 * bbox_diagonal(rig.template_vertices),
                        height_offset=0.5, width=size[0], height=size[1], fov_deg=25.0)


def views_of(rig, vertices, cameras, spacing):
    masks = [render_silhouette(vertices, rig.template_faces, c) for c in cameras]
    return contour_views(masks, cameras, reference=rig.template_vertices,
                         sample_spacing=spacing)


def test_the_silhouettes_of_the_truth_hold_it(small_rig):
    # At the true surface, every rim sample is within a pixel or two of its outline and
    # the residual is a small fraction of the gate.
    cameras = ring(small_rig)
    tracker = Tracker(small_rig)
    views = views_of(small_rig, small_rig.template_vertices, cameras, tracker.spacing)
    x, nrm = tracker.surface.evaluate(small_rig.cage_vertices)
    gate = 0.05 * tracker.diagonal
    found = match_contours(views, x, nrm, gate=gate, scale=0.5 * gate, rim_cosine=0.3,
                           min_cosine=0.5, weight=1.0)
    shifted = match_contours(views, x + 0.02 * tracker.diagonal, nrm, gate=gate,
                             scale=0.5 * gate, rim_cosine=0.3, min_cosine=0.5, weight=1.0)
    assert found.residual < 0.2 * gate
    assert shifted.residual > 2 * found.residual
    assert (found.pull.scale > 0).sum() > 0.1 * len(x)


def test_the_silhouettes_residual_has_its_own_gate(small_rig):
    # Rims off by a few gates: the pull at the narrow gate ignores the residual's gate,
    # and the residual is that of a match at the wider gate.
    cameras = ring(small_rig)
    tracker = Tracker(small_rig)
    views = views_of(small_rig, small_rig.template_vertices, cameras, tracker.spacing)
    x, nrm = tracker.surface.evaluate(small_rig.cage_vertices)
    x = x * 1.05 + 0.01 * tracker.diagonal
    gate = 0.01 * tracker.diagonal
    args = dict(scale=0.5 * gate, rim_cosine=0.5, min_cosine=0.5, weight=1.0)
    narrow = match_contours(views, x, nrm, gate=gate, **args)
    split = match_contours(views, x, nrm, gate=gate, residual_gate=8 * gate, **args)
    wide = match_contours(views, x, nrm, gate=8 * gate, **args)
    for name in ("metric", "force", "scale"):
        np.testing.assert_array_equal(getattr(split.pull, name), getattr(narrow.pull, name))
    assert split.residual == wide.residual > 1.5 * narrow.residual


def test_kept_pairs_give_the_terms_a_new_matching_gives_with_the_same_pairs(small_rig):
    # Rims off their outlines: the pairs found there, measured again after a move too
    # small to change any pair, give the terms of a matching made there; after a larger
    # move they give other terms than where they were found.
    cameras = ring(small_rig)
    tracker = Tracker(small_rig)
    views = views_of(small_rig, small_rig.template_vertices, cameras, tracker.spacing)
    x, nrm = tracker.surface.evaluate(small_rig.cage_vertices)
    x = x + 0.01 * tracker.diagonal
    gate = 0.05 * tracker.diagonal
    args = dict(gate=gate, scale=0.5 * gate, residual_gate=2 * gate)
    found = match_contours(views, x, nrm, rim_cosine=0.5, min_cosine=0.5, weight=1.0, **args)
    assert (found.pull.scale > 0).sum() > 0.1 * len(x)
    nudged = x + 1e-7 * tracker.diagonal
    again = match_contours(views, nudged, nrm, rim_cosine=0.5, min_cosine=0.5, weight=1.0,
                           **args)
    kept = found.pairs.terms(nudged, **args)
    for name in ("metric", "force", "scale"):
        np.testing.assert_allclose(getattr(kept.pull, name), getattr(again.pull, name),
                                   rtol=1e-9, atol=1e-12)
    assert kept.residual == pytest.approx(again.residual, rel=1e-9)
    moved = found.pairs.terms(x - 0.01 * tracker.diagonal, **args)
    assert moved.residual < 0.8 * found.residual
    assert np.abs(moved.pull.force - found.pull.force).max() > 1e-3 * np.abs(
        found.pull.force).max()


def rigid_track(rig, options, *, with_cloud):
    """The frames' results tracked through 4 rigid frames of ``rig`` from the silhouettes
    in a ring of cameras, with 3000-point clouds or not, and the frames' true vertices."""
    cameras = ring(rig)
    truth = rig.weights @ rigid_cages(rig, 4)
    rng = np.random.default_rng(0)
    clouds = [point_cloud(v, rig.template_faces, PointCloudOptions(points=3000), rng)[:2]
              for v in truth]
    tracker = Tracker(rig, options)
    tracker.start([])
    views = [views_of(rig, v, cameras, tracker.spacing) for v in truth]
    results = [tracker.track(Frame(cloud=tracker.observe(points=c[0], normals=c[1]).cloud
                                     if with_cloud else None, contours=seen))
               for c, seen in zip(clouds, views)]
    return results, truth


def test_contour_pairs_kept_across_steps_change_the_cages_a_little(small_rig):
    # With a cloud and from silhouettes alone, the kept pairs change the cages (they are
    # kept) and both tracks hold.
    for with_cloud in (True, False):
        found, truth = rigid_track(small_rig, TrackOptions(contour_reuse=0.0),
                                   with_cloud=with_cloud)
        kept, _ = rigid_track(small_rig, TrackOptions(contour_reuse=2.0),
                              with_cloud=with_cloud)
        assert max(np.abs(a.cage - b.cage).max() for a, b in zip(found, kept)) > 1e-9
        for tracked in (found, kept):
            assert max(surface_rms(small_rig, r.cage, v) for r, v in zip(tracked, truth)) < 0.01
        # Found at every step, or kept for some: the frames' work says which.
        assert all(r.contour_matchings == r.steps > 0 for r in found)
        assert sum(r.contour_matchings for r in kept) < sum(r.steps for r in kept)


def fine_sphere(radius):
    import pymeshlab
    ms = pymeshlab.MeshSet()
    ms.create_sphere(radius=radius, subdiv=5)
    return ms.current_mesh().vertex_matrix(), ms.current_mesh().face_matrix()


def test_rim_insets_follow_the_curvature_and_the_spacing():
    v, f = fine_sphere(0.3)
    samples = farthest_point_subsample(v, 200)
    insets = RimInsets.of_template(v, f, samples, spacing=0.05)
    np.testing.assert_allclose(insets.radius, 0.3, rtol=0.01)
    edge = np.median(np.linalg.norm(v[f[:, 0]] - v[f[:, 1]], axis=1))
    np.testing.assert_allclose(insets.edge_cos, np.cos(edge / 0.6), rtol=1e-3)
    a = np.radians([0.0, 10.0, 20.0])
    got = insets.inset(np.array([0, 1, 2]), np.sin(a))
    np.testing.assert_allclose(got, np.minimum(
        np.maximum(0.3 * (np.cos(edge / 0.6) - np.cos(a)), 0.0), 0.05 * np.sin(a)), rtol=0.02)
    flat = RimInsets(radius=np.array([np.inf]), edge_cos=np.ones(1), spacing=0.05)
    assert flat.inset(np.array([0]), np.array([0.5]))[0] == pytest.approx(0.025)


@pytest.mark.parametrize("held", [False, True])
def test_the_silhouettes_of_a_sphere_do_not_swell_it(held):
    # A finely meshed sphere tracked by sparse samples: at the truth, the nearest sample
    # to each contour point lies inside its rim, so the terms push the sphere out unless
    # the samples are held at their insets; then the net radial force is about zero.
    v, f = fine_sphere(0.3)
    samples = farthest_point_subsample(v, 300)
    x, nrm = v[samples], vertex_normals(v, f)[samples]
    cameras = ring_cameras(6, center=(0.0, 0.0, 0.0), radius=2.0, height_offset=0.3,
                           width=320, height=240, fov_deg=30.0)
    masks = [render_silhouette(v, f, c) for c in cameras]
    spacing = float(np.median(cKDTree(x).query(x, k=2)[0][:, 1]))
    views = contour_views(masks, cameras, reference=v, sample_spacing=spacing)
    insets = RimInsets.of_template(v, f, samples, spacing=spacing) if held else None
    found = match_contours(views, x, nrm, gate=0.05, scale=0.025, rim_cosine=0.5,
                           min_cosine=0.5, weight=1.0, insets=insets)
    radial = np.einsum("ij,ij->", found.pull.force, nrm) / found.pull.scale.sum()
    pixel = 2.0 / cameras[0].K[0, 0]           # a pixel at the sphere's distance
    if held:
        assert abs(radial) < 0.1 * pixel
    else:
        assert radial > 0.3 * pixel, radial    # outward, by a good part of a pixel


@pytest.mark.parametrize("garbage", [None, 4])
def test_tracks_from_silhouettes_alone_and_recovers_from_a_garbage_frame(small_rig, garbage):
    cameras = ring(small_rig)
    truth = small_rig.weights @ rigid_cages(small_rig, 9)
    tracker = Tracker(small_rig)
    tracker.start([])
    results = []
    for k, v in enumerate(truth):
        if k == garbage:       # another subject's silhouettes: far off and twice as large
            v = 2.0 * (v - v.mean(axis=0)) + v.mean(axis=0) + 0.3 * tracker.diagonal
        results.append(tracker.track(Frame(contours=views_of(small_rig, v, cameras,
                                                             tracker.spacing))))
    start = surface_rms(small_rig, small_rig.cage_vertices, truth[-1])
    errors = [surface_rms(small_rig, r.cage, v) for r, v in zip(results, truth)]
    clean = [e for k, e in enumerate(errors) if k != garbage]
    assert max(clean) < 0.01 and errors[-1] < 0.1 * start
    if garbage is not None:
        assert results[garbage].lost and not results[garbage].reliable
        assert not any(r.lost for k, r in enumerate(results) if k != garbage)


def test_the_edge_prior_serves_frames_without_a_cloud_only(small_rig):
    # From silhouettes alone the prior's weight moves to the cage's edges
    # (TrackOptions.edge_prior): the cages differ, both tracks hold. With a cloud the
    # Laplacian keeps it all: the same cages, bit for bit.
    def cages(share, with_cloud):
        results, truth = rigid_track(small_rig, TrackOptions(edge_prior=share),
                                     with_cloud=with_cloud)
        return [r.cage for r in results], truth

    (alone, truth), (edges, _) = cages(0.0, False), cages(1.0, False)
    assert max(np.abs(a - b).max() for a, b in zip(alone, edges)) > 1e-6
    for tracked in (alone, edges):
        assert max(surface_rms(small_rig, c, v) for c, v in zip(tracked, truth)) < 0.01
    for a, b in zip(cages(0.0, True)[0], cages(1.0, True)[0]):
        np.testing.assert_array_equal(a, b)


def test_a_frame_needs_something_to_track_from(small_rig):
    tracker = Tracker(small_rig)
    tracker.start([])
    with pytest.raises(ValueError, match="a cloud or contours"):
        tracker.track(Frame())



def test_cameras_matched_together_are_matched_apart(small_rig):
    # One query over every camera's tile gives each camera its own pairs: matched
    # together, two cameras' terms are the mean of each camera's alone (each camera's
    # share is the total over the number of cameras).
    cameras = ring(small_rig, count=2)
    tracker = Tracker(small_rig)
    cage = small_rig.cage_vertices + 0.01 * tracker.diagonal * np.array([1.0, -0.5, 0.3])
    x, nrm = tracker.surface.evaluate(cage)
    gate = 0.05 * tracker.diagonal
    args = dict(gate=gate, scale=0.5 * gate, rim_cosine=0.5, min_cosine=0.5, weight=1.0)
    both = match_contours(views_of(small_rig, small_rig.template_vertices, cameras,
                                   tracker.spacing), x, nrm, **args).pull
    alone = [match_contours(views_of(small_rig, small_rig.template_vertices, [c],
                                     tracker.spacing), x, nrm, **args).pull for c in cameras]
    assert (alone[0].scale > 0).any() and (alone[1].scale > 0).any()
    np.testing.assert_allclose(both.metric, 0.5 * (alone[0].metric + alone[1].metric),
                               atol=1e-12)
    np.testing.assert_allclose(both.force, 0.5 * (alone[0].force + alone[1].force), atol=1e-12)


def test_a_camera_with_an_empty_silhouette_is_left_out(small_rig):
    # The subject out of one camera's view: that frame is tracked from the other cameras,
    # with the same terms as if the camera were not there.
    cameras = ring(small_rig, count=3)
    tracker = Tracker(small_rig)
    masks = [render_silhouette(small_rig.template_vertices, small_rig.template_faces, c)
             for c in cameras]
    masks[1][:] = False
    kept = [cameras[0], cameras[2]]
    seen = contour_views(masks, cameras, reference=small_rig.template_vertices,
                         sample_spacing=tracker.spacing)
    without = views_of(small_rig, small_rig.template_vertices, kept, tracker.spacing)
    np.testing.assert_array_equal(seen.points, without.points)
    np.testing.assert_array_equal(seen.projections, without.projections)
    x, nrm = tracker.surface.evaluate(small_rig.cage_vertices + 0.01 * tracker.diagonal)
    gate = 0.05 * tracker.diagonal
    args = dict(gate=gate, scale=0.5 * gate, rim_cosine=0.5, min_cosine=0.5, weight=1.0)
    np.testing.assert_allclose(match_contours(seen, x, nrm, **args).pull.force,
                               match_contours(without, x, nrm, **args).pull.force, atol=1e-12)
    assert contour_views([np.zeros_like(m) for m in masks], cameras,
                         reference=small_rig.template_vertices,
                         sample_spacing=tracker.spacing) is None
