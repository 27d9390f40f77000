"""Tracking without correspondences: the tracker on procedural motions of the small rig,
the synthetic point clouds, the track stage end to end, and a few crane frames."""

import json
import shutil
import subprocess
import sys
from dataclasses import astuple, replace
from pathlib import Path

import numpy as np
import pytest
from scipy.spatial import cKDTree
from scipy.spatial.transform import Rotation

from cagetrack.cage.store import read_cage_parameters, read_cages, write_cages
from cagetrack.geom.distance import surface_distance
from cagetrack.geom.mesh import bbox_diagonal, vertex_normals
from cagetrack.io.meshio import read_mesh, write_mesh
from cagetrack.io.pointcloud import read_points, write_points
from cagetrack.rig.build import build_mean_value_rig
from cagetrack.rig.store import write_rig
from cagetrack.score.scoring import render_silhouette
from cagetrack.synth.cameras import ring_cameras
from cagetrack.synth.capture import default_capture
from cagetrack.synth.figures import bend, capsule
from cagetrack.synth.points import PointCloudOptions, point_cloud, sample_surface
from cagetrack.track.correspondences import Cloud, Matches, match
from cagetrack.capture.observations import read_observation
from cagetrack.track.surface import TrackedSurface, farthest_point_subsample
from cagetrack.track.system import CageSystem, Pull, plane_pull, point_pull
from cagetrack.track import FrameResult, Level, Tracker, TrackOptions
from cagetrack.track.restarts import STALE
from conftest import box_cage, rigid_cages, surface_rms

REPO = Path(__file__).resolve().parent.parent
CRANE = REPO.parent / "shared" / "data" / "crane" / "meshes"


def rms(rig, cage, truth):
    """RMS vertex error of a cage's mesh against the truth, fraction of the diagonal."""
    err = np.linalg.norm(rig.weights @ cage - truth, axis=1)
    return np.sqrt(np.mean(err ** 2)) / bbox_diagonal(rig.template_vertices)


# No frame counts as lost: the wide searches are off (the retries are not).
NO_SEARCH = dict(loss_factor=1e9, loss_fit=1e9)


def bent_frames(rig, frames, max_deg=40.0):
    """The template bending at its middle (not in the cage subspace)."""
    return bend(rig.template_vertices, np.radians(np.linspace(0, max_deg, frames)))


def clouds(rig, frames, options, seed=0):
    rng = np.random.default_rng(seed)
    return [point_cloud(v, rig.template_faces, options, rng)[:2] for v in frames]


def track(rig, data, options=TrackOptions()):
    tracker = Tracker(rig, options)
    tracker.start([])
    return tracker, [tracker.track(tracker.observe(points=p, normals=n)) for p, n in data]


# --- the tracker ------------------------------------------------------------------------


def test_exact_recovery_when_the_truth_is_in_the_subspace(small_rig):
    # The cloud is the moved template's vertices, noise-free: the truth is a fixed point
    # of every term (zero data residuals, the intrinsic shape of a rigid motion is the
    # rest one) and the tracker, iterated to convergence, must land on it, frame after
    # frame.
    cages = rigid_cages(small_rig, 8)
    rng = np.random.default_rng(1)
    data = []
    for c in cages:
        v = small_rig.weights @ c
        order = rng.permutation(len(v))
        data.append((v[order], vertex_normals(v, small_rig.template_faces)[order]))
    options = TrackOptions(converged=0.0)
    _, results = track(small_rig, data, options)
    first = options.levels[0]
    for c, r in zip(cages, results):
        assert rms(small_rig, r.cage, small_rig.weights @ c) < 1e-6
        assert not r.lost
        # Never converged early: every level's steps, one factor each (none of them has
        # more steps than refactor), no contours. The coarser levels before the given
        # ones take the first one's iterations.
        attempts, coarser = 1 + r.retried, r.levels - len(options.levels)
        assert coarser >= 0
        assert r.steps == attempts * (sum(lv.iterations for lv in options.levels)
                                      + coarser * first.iterations) + \
            (2 * first.iterations if r.retried else 0)
        assert (r.factors, r.contour_matchings) == (attempts * r.levels, 0)
    # The first two frames have no velocity to predict with: one coarser level each.
    assert [r.levels for r in results[:2]] == [len(options.levels) + 1] * 2


def test_the_schedule_widens_to_the_recent_misses(small_rig):
    options = TrackOptions()
    levels, (gate, prior, steps) = options.levels, astuple(options.levels[0])
    tracker = Tracker(small_rig, options)
    rest = small_rig.cage_vertices

    def schedule(cages, misses):
        tracker.start(cages, misses=misses)
        return tracker.schedule()

    coarser = [Level(g, prior, steps) for g in (4 * gate, 2 * gate)]
    # No velocity to predict with (a first frame, or a first after the rest): one level.
    assert schedule([], []) == schedule([rest], [0.0]) == (coarser[1],) + levels
    # A velocity and small misses: the levels as given.
    assert schedule([rest, rest], [0.2 * gate]) == levels
    # Misses past half the first gate: doubling gates until twice the largest is covered,
    assert schedule([rest, rest], [0.3, 0.6 * gate]) == tuple(coarser) + levels
    # ... never past half the diagonal, ...
    assert schedule([rest, rest], [10.0]) == tuple(coarser) + levels
    # ... and of the recent frames only.
    assert schedule([rest, rest], [10.0] + [0.2 * gate] * options.loss_window) == levels
    off = Tracker(small_rig, replace(options, motion_gate=0.0))
    off.start([])
    assert off.schedule() == levels


@pytest.mark.parametrize("step", [0.15, 0.05])
def test_a_motion_the_prediction_misses_by_more_than_the_first_gate_is_followed(
        small_rig, step):
    # Noise-free clouds of the template sliding along x, by ``step`` of the diagonal at
    # the first frame (0.15: past the first gate and its matches' reach, with no velocity
    # to foresee it) or accelerating (0.05 t^2: the constant-velocity prediction misses
    # by 0.1 from the second frame on). With the wide searches off, the levels alone lose
    # it (6.5 % and 115 % RMS); the coarser levels before them do not (3e-6 and 1e-5).
    d = bbox_diagonal(small_rig.template_vertices)
    t = np.arange(6.0)
    shift = step * d * (np.minimum(t, 1) if step > 0.1 else t ** 2)
    cages = small_rig.cage_vertices[None] + shift[:, None, None] * [1.0, 0.0, 0.0]
    data = []
    for c in cages:
        v = small_rig.weights @ c
        data.append((v, vertex_normals(v, small_rig.template_faces)))
    errors = {}
    for gate in (0.0, TrackOptions().motion_gate):
        _, results = track(small_rig, data, TrackOptions(motion_gate=gate, **NO_SEARCH))
        errors[gate] = max(rms(small_rig, r.cage, small_rig.weights @ c)
                           for c, r in zip(cages, results))
    assert errors[TrackOptions().motion_gate] < 1e-3 < 0.02 < errors[0.0]


def test_follows_a_bending_limb_from_noisy_clouds_without_normals(small_rig):
    # A bend is outside the cage subspace, and a tube's skin can slide along and around
    # it unseen, so the vertices' error is bounded by the prior, not the data: the test
    # is that the surface follows the data.
    frames = bent_frames(small_rig, 8)
    data = [(p, None) for p, _ in clouds(small_rig, frames, PointCloudOptions())]
    _, results = track(small_rig, data)
    start = surface_rms(small_rig, small_rig.cage_vertices, frames[-1])
    for r, v in zip(results, frames):
        assert surface_rms(small_rig, r.cage, v) < 0.005
    assert surface_rms(small_rig, results[-1].cage, frames[-1]) < 0.1 * start


def test_noisy_clouds_of_a_motion_in_the_subspace(small_rig):
    # The capsule turning about its own axis is invisible in any cloud, so its vertices
    # may drift around it: the surface must follow, the vertices stay near.
    cages = rigid_cages(small_rig, 8)
    frames = small_rig.weights @ cages
    data = clouds(small_rig, frames, PointCloudOptions())
    _, results = track(small_rig, data)
    assert max(surface_rms(small_rig, r.cage, v) for r, v in zip(results, frames)) < 0.005
    # The small rig is the same every run (a tet grid): 0.0141 on it.
    assert max(rms(small_rig, r.cage, v) for r, v in zip(results, frames)) < 0.015


def test_outliers_get_no_pull(small_rig):
    frames = small_rig.weights @ rigid_cages(small_rig, 6)
    clean = clouds(small_rig, frames, PointCloudOptions(outliers=0.0))
    noisy = clouds(small_rig, frames, PointCloudOptions(points=25000, outliers=0.2))
    err_clean = [surface_rms(small_rig, r.cage, v)
                 for r, v in zip(track(small_rig, clean)[1], frames)]
    err_noisy = [surface_rms(small_rig, r.cage, v)
                 for r, v in zip(track(small_rig, noisy)[1], frames)]
    assert max(err_noisy) < 1.5 * max(err_clean) + 0.0005


def test_a_scene_in_other_units_tracks_to_the_same_cages_scaled(small_rig):
    # Every length the tracker uses is a fraction of the template's diagonal, so a
    # capture in millimetres (here 1024 times larger: a power of two scales each float
    # exactly) tracks to the same cages, scaled, from its clouds and 4 cameras'
    # silhouettes; an absolute length anywhere in the tracker breaks it.
    scale = 1024.0
    big = replace(small_rig, cage_vertices=scale * small_rig.cage_vertices,
                  template_vertices=scale * small_rig.template_vertices,
                  delta=scale * small_rig.delta)
    frames = bent_frames(small_rig, 4)
    data = clouds(small_rig, frames, PointCloudOptions())
    cages = []
    for rig, s in ((small_rig, 1.0), (big, scale)):
        cameras = ring_cameras(4, center=rig.template_vertices.mean(axis=0),
                               radius=4 * bbox_diagonal(rig.template_vertices),
                               height_offset=0.5 * s, width=320, height=240, fov_deg=25.0)
        tracker = Tracker(rig)
        tracker.start([])
        cages.append([tracker.track(tracker.observe(
            points=s * p, normals=n, cameras=cameras,
            masks=[render_silhouette(s * v, rig.template_faces, c) for c in cameras])).cage
            for (p, n), v in zip(data, frames)])
    np.testing.assert_allclose(np.array(cages[1]) / scale, np.array(cages[0]),
                               rtol=0, atol=1e-9 * bbox_diagonal(small_rig.template_vertices))


def test_a_garbage_frame_is_detected_and_the_next_frames_recover(small_rig):
    frames = small_rig.weights @ rigid_cages(small_rig, 10)
    data = clouds(small_rig, frames, PointCloudOptions())
    rng = np.random.default_rng(5)
    lo, hi = frames[4].min(axis=0), frames[4].max(axis=0)
    data[4] = (rng.uniform(lo, hi, size=(20000, 3)) * 1.5 + 0.3 * (hi - lo), None)
    _, results = track(small_rig, data)
    assert results[4].lost and not results[4].reliable
    assert not any(r.lost for k, r in enumerate(results) if k != 4)
    for k in range(5, 10):
        assert surface_rms(small_rig, results[k].cage, frames[k]) < 0.005


def scripted(rig, options, residuals, fits=None):
    """A tracker whose registrations return the scripted residuals (in hundredths of the
    diagonal, well above the residuals' floor) and misfits (shares of the silhouette, or
    none), and the list of their (start, extra coarse iterations, levels)."""
    tracker = Tracker(rig, options)
    tracker.start([])
    script = iter(zip(residuals, fits or [None] * len(residuals)))
    calls = []

    def register(start, frame, *, levels=None, extra_coarse=0, wide=False, fresh=False):
        calls.append((start.copy(), extra_coarse, levels, fresh))
        residual, fit = next(script)
        return FrameResult(cage=start + 0.01 * len(calls),
                           residual=0.01 * tracker.diagonal * residual, fit=fit,
                           steps=len(calls), factors=1, contour_matchings=2)

    tracker.register = register
    return tracker, calls


def frames(tracker, count):
    frame = tracker.observe(points=np.zeros((1, 3)))
    return [tracker.track(frame) for _ in range(count)]


def test_a_frame_whose_residual_rises_is_tracked_again_and_the_better_kept(small_rig):
    # The decision alone: usual residuals 1, then a rise between the retry and loss
    # factors, one below the retry factor, and a jump past the loss factor that the
    # second attempt does not bring back: four wide searches follow, which do.
    tracker, calls = scripted(small_rig, TrackOptions(retry_factor=1.5, loss_factor=3.0),
                              [1, 1, 1, 1, 2.0, 1.2, 1.4, 4.0, 3.5, 3.2, 2.9, 2.5, 2.8, 1])
    unit = 0.01 * tracker.diagonal
    results = frames(tracker, 8)
    r = results[4]                            # 2.0 -> retried from the last cage: 1.2
    assert r.retried and not r.lost and r.reliable and r.residual == 1.2 * unit
    assert (r.steps, r.factors, r.contour_matchings) == (5 + 6, 2, 4)   # both attempts'
    assert (results[3].steps, results[3].factors) == (4, 1)
    last = results[3].cage
    np.testing.assert_array_equal(calls[5][0], last)
    assert calls[5][1] > 0 and calls[4][1] == 0
    assert not results[5].retried             # 1.4 < 1.5 x 1
    # 4.0 then 3.5, lost: wide searches from both starts under both priors, 3.2 to 2.8
    r = results[6]
    assert r.retried and r.lost and r.reliable and r.residual == 2.5 * unit
    wide = calls[9][2]
    assert wide[0].gate > 2 * TrackOptions().levels[0].gate
    assert all(c[2] == wide for c in calls[9:13])
    # From the prediction, then from the last cage, each under both priors.
    for k, start in enumerate((calls[7][0], results[5].cage)):
        np.testing.assert_array_equal(calls[9 + 2 * k][0], start)
        np.testing.assert_array_equal(calls[10 + 2 * k][0], start)
    assert [c[3] for c in calls] == [False] * 9 + [False, True, False, True, False]
    assert len(calls) == 14 and not results[7].retried
    np.testing.assert_array_equal(calls[13][0], 2 * r.cage - results[5].cage)


def test_after_a_run_of_unreliable_frames_the_search_starts_from_the_last_frame(small_rig):
    # Four frames in line, then every attempt lost: each frame's wide search starts from
    # the prediction and from the last reliable cage, until more than STALE frames in a
    # row were unreliable; then from the last frame's cage (the body moved on since).
    lost = 10
    tracker, calls = scripted(small_rig, TrackOptions(retry_factor=1.5, loss_factor=3.0),
                              [1] * 4 + [5.0] * 6 * lost)
    results = frames(tracker, 4 + lost)
    assert all(r.lost and not r.reliable for r in results[4:])
    for j in range(lost):
        first = 4 + 6 * j                    # first attempt, retry, then 2 starts x 2
        expected = results[3].cage if j <= STALE else results[3 + j].cage
        np.testing.assert_array_equal(calls[first + 4][0], expected)
        np.testing.assert_array_equal(calls[first + 5][0], expected)
    assert tracker.unreliable == lost


def test_a_lost_frame_is_tracked_again_even_below_the_retry_factor(small_rig):
    tracker, calls = scripted(small_rig, TrackOptions(retry_factor=1.5, loss_factor=1.2),
                              [1, 1, 1.3, 1.25, 1.22, 1.21, 1.23, 1.24])
    results = frames(tracker, 3)
    assert len(calls) == 8 and results[2].retried and results[2].lost
    assert not results[2].reliable             # 1.21 is still past 1.2


def test_a_frame_whose_silhouettes_disagree_is_searched_again(small_rig):
    # Residuals in line, but the misfit jumps by more than loss_fit over its recent
    # median: the frame is lost, the attempt that fits the silhouettes best is kept
    # (among those within a quarter of a per cent of the best, the lowest residual).
    options = TrackOptions(loss_fit=0.01)
    tracker, calls = scripted(small_rig, options, [1, 1, 1, 1, 1, 0.9, 1.2, 1.1, 0.8, 1],
                              [0.001, 0.001, 0.002, 0.03, 0.02, 0.004, 0.005, 0.0035, 0.009,
                               0.001])
    results = frames(tracker, 5)
    r = results[3]
    assert r.lost and r.retried and len(calls) == 3 + 6 + 1
    assert r.fit == 0.004 and r.reliable         # not 0.0035: within the tie, residual 1.1
    assert not any(x.lost or x.retried for k, x in enumerate(results) if k != 3)
    # A misfit half as far above the usual is tracked again, not lost.
    tracker, calls = scripted(small_rig, options, [1, 1, 1, 1],
                              [0.002, 0.002, 0.009, 0.003])
    results = frames(tracker, 3)
    assert results[2].retried and not results[2].lost and results[2].fit == 0.003


@pytest.mark.parametrize("edge_weight", [0.0, 1.0])
def test_one_step_with_fresh_factor_solves_the_normal_equations(small_rig, edge_weight):
    # With the factor built for the step's own weights and normals, one step lands on
    # the minimizer of the energy with normals and rotations frozen: its gradient there
    # vanishes (up to the float32 of the factor's product), with the edge prior or not.
    surface = TrackedSurface(small_rig.weights, small_rig.template_vertices,
                             small_rig.template_faces,
                             np.arange(small_rig.weights.shape[0]))
    system = CageSystem(surface.h, small_rig.laplacian, small_rig.cage_vertices,
                        small_rig.cage_faces, small_rig.delta)
    rng = np.random.default_rng(2)
    cage = small_rig.cage_vertices + rng.normal(scale=0.01, size=small_rig.cage_vertices.shape)
    x, nrm = surface.evaluate(cage)
    target = x + rng.normal(scale=0.02, size=x.shape)
    weight = rng.uniform(0.2, 1.0, size=len(x))
    point_w = rng.uniform(0.0, 1.0, size=len(x))
    point_t = x + rng.normal(scale=0.02, size=x.shape)
    matches = Matches(plane_weight=weight, plane_target=target, point_weight=point_w,
                      point_target=point_t, explained=1.0, residual=0.0)
    a = 0.3
    pull = matches.pull(x, nrm, point_weight=a)
    factor = system.factor(pull, prior_weight=0.5, edge_weight=edge_weight)
    assert (factor.edge_weight > 0) == (edge_weight > 0)
    rotations = system.rings.rotations(cage[None])[0]
    kept = np.einsum("nij,nj->ni", rotations, small_rig.delta)
    along = np.einsum("eij,ej->ei", rotations[system.tail], system.rest_edges)

    def gradient(c):
        r = target - surface.h @ c
        pull = (weight * np.einsum("ij,ij->i", nrm, r))[:, None] * nrm
        pull += (a * point_w)[:, None] * (point_t - surface.h @ c)
        lap, d = small_rig.laplacian, system.edge_op
        return (surface.h.T @ pull + factor.prior_weight * (lap.T @ (kept - lap @ c))
                + factor.edge_weight * (d.T @ (along - d @ c)))

    new = system.step(cage, factor, pull)
    assert np.abs(gradient(new)).max() < 1e-4 * np.abs(gradient(cage)).max()


def test_a_step_with_no_data_term_at_all_keeps_a_rest_cage(small_rig):
    # Nothing within the gate of any sample: the prior alone, at the rest cage, is at its
    # minimum, and the step must leave the cage there instead of failing to factor.
    surface = TrackedSurface(small_rig.weights, small_rig.template_vertices,
                             small_rig.template_faces,
                             np.arange(small_rig.weights.shape[0]))
    system = CageSystem(surface.h, small_rig.laplacian, small_rig.cage_vertices,
                        small_rig.cage_faces, small_rig.delta)
    s = surface.h.shape[0]
    nothing = Pull(metric=np.zeros((s, 3, 3)), force=np.zeros((s, 3)), scale=np.zeros(s))
    factor = system.factor(nothing, prior_weight=1.0, rows=np.arange(0, s, 2))
    step = system.step(small_rig.cage_vertices, factor, nothing)
    np.testing.assert_allclose(step, small_rig.cage_vertices, atol=1e-9)


def test_plane_and_point_terms_sum_per_sample():
    # Several planes on one sample, none on another: each sample's metric is the sum of
    # w n n^T, its force of w offset n, its scale of w.
    rng = np.random.default_rng(5)
    sample = np.array([0, 3, 3, 1, 3])
    normal = rng.normal(size=(5, 3))
    normal /= np.linalg.norm(normal, axis=1, keepdims=True)
    offset, weight = rng.normal(size=5), rng.uniform(0.1, 1.0, 5)
    pull = plane_pull(4, sample, normal, offset, weight)
    for i in range(4):
        mine = sample == i
        metric = np.einsum("r,ri,rj->ij", weight[mine], normal[mine], normal[mine])
        np.testing.assert_allclose(pull.metric[i], metric, atol=1e-15)
        np.testing.assert_allclose(pull.force[i], (weight * offset)[mine] @ normal[mine],
                                   atol=1e-15)
        assert pull.scale[i] == pytest.approx(weight[mine].sum())
    assert not pull.metric[2].any() and not pull.force[2].any() and pull.scale[2] == 0
    # One term per sample, in order (sample None): the same sums, bit for bit.
    alone = plane_pull(5, None, normal, offset, weight)
    each = plane_pull(5, np.arange(5), normal, offset, weight)
    for name in ("metric", "force", "scale"):
        np.testing.assert_array_equal(getattr(alone, name), getattr(each, name))
    x, target, w = rng.normal(size=(4, 3)), rng.normal(size=(4, 3)), rng.uniform(size=4)
    both = pull + point_pull(x, target, w)
    np.testing.assert_allclose(both.metric - pull.metric, w[:, None, None] * np.eye(3))
    np.testing.assert_allclose(both.force - pull.force, w[:, None] * (target - x))
    np.testing.assert_array_equal(both.scale, pull.scale)


def test_a_factor_from_some_samples_weighs_their_terms_up(small_rig):
    # The normal matrix from a subset of r of the s samples: its data part is s / r times
    # the sum over those rows of H_i^T M_i H_i (coordinate-major blocks), the rest the
    # prior's (and the ridge, a millionth of the mean diagonal).
    s = small_rig.weights.shape[0]
    surface = TrackedSurface(small_rig.weights, small_rig.template_vertices,
                             small_rig.template_faces, np.arange(s))
    system = CageSystem(surface.h, small_rig.laplacian, small_rig.cage_vertices,
                        small_rig.cage_faces, small_rig.delta)
    rng = np.random.default_rng(8)
    normal = rng.normal(size=(s, 3))
    normal /= np.linalg.norm(normal, axis=1, keepdims=True)
    pull = (plane_pull(s, None, normal, rng.normal(size=s), rng.uniform(0.1, 1.0, s))
            + point_pull(np.zeros((s, 3)), np.zeros((s, 3)), rng.uniform(0.0, 0.5, s)))
    rows = np.sort(rng.choice(s, s // 3, replace=False))
    factor = system.factor(pull, prior_weight=0.5, rows=rows)
    u = np.triu(factor.cholesky)
    n = surface.h.shape[1]
    h = surface.h[rows]
    data = (s / len(rows)) * np.einsum("ikm,ia,ib->kamb", pull.metric[rows], h, h).reshape(
        3 * n, 3 * n)
    prior = np.kron(np.eye(3), factor.prior_weight * system.lap_normal)
    rebuilt = u.T @ u - prior
    ridge = np.diag(rebuilt - data).mean()
    assert 0 < ridge < 1e-5 * np.diag(data).mean()
    np.testing.assert_allclose(rebuilt - ridge * np.eye(3 * n), data,
                               atol=1e-5 * np.abs(data).max())
    # Another subset gives another matrix: the rows are those asked for.
    other = system.factor(pull, prior_weight=0.5, rows=np.setdiff1d(np.arange(s), rows))
    assert np.abs(np.triu(other.cholesky) - u).max() > 1e-3 * np.abs(u).max()


def test_the_tracker_samples_in_space_order_and_factors_from_the_first_farthest(small_rig):
    # The samples are the farthest-point sampling's, reordered along a k-d tree's leaves
    # (neighbours in space next to each other); the factor's rows are its first ones.
    options = TrackOptions(samples=60, factor_samples=20)
    tracker = Tracker(small_rig, options)
    chosen = farthest_point_subsample(small_rig.template_vertices, 60)
    samples = tracker.surface.samples
    assert sorted(samples) == sorted(chosen)
    assert sorted(samples[tracker.factor_rows]) == sorted(chosen[:20])
    at = small_rig.template_vertices[samples]
    step = np.linalg.norm(np.diff(at, axis=0), axis=1)
    jump = np.linalg.norm(np.diff(small_rig.template_vertices[chosen], axis=0), axis=1)
    assert step.sum() < 0.7 * jump.sum()        # 0.59 on this rig; 1 in the sampling order


def test_the_edges_of_a_turned_rest_cage_are_its_rest_edges(small_rig):
    # The edge prior's intrinsic edges, each rotated back by its one-ring's rotation.
    surface = TrackedSurface(small_rig.weights, small_rig.template_vertices,
                             small_rig.template_faces, np.arange(10))
    system = CageSystem(surface.h, small_rig.laplacian, small_rig.cage_vertices,
                        small_rig.cage_faces, small_rig.delta)
    turn = Rotation.from_rotvec([0.3, -0.5, 0.2]).as_matrix()
    np.testing.assert_allclose(system.intrinsic_edges(small_rig.cage_vertices @ turn.T + 1.0),
                               system.rest_edges, atol=1e-9)
    bent = small_rig.cage_vertices + 0.05 * np.sin(small_rig.cage_vertices[:, ::-1])
    assert np.abs(system.intrinsic_edges(bent) - system.rest_edges).max() > 1e-3


def test_farthest_point_order_spreads_every_prefix():
    v, _ = capsule()
    order = farthest_point_subsample(v, 10 * len(v))
    assert sorted(order) == list(range(len(v)))                 # all, each once
    tree = cKDTree(v[order[:50]])
    assert tree.query(v)[0].max() < 0.5 * cKDTree(v[:50]).query(v)[0].max()


def test_surface_normals_match_the_mesh_normals(small_rig):
    surface = TrackedSurface(small_rig.weights, small_rig.template_vertices,
                             small_rig.template_faces,
                             farthest_point_subsample(small_rig.template_vertices, 100))
    cage = rigid_cages(small_rig, 5)[-1]
    x, nrm = surface.evaluate(cage)
    mesh = small_rig.weights @ cage
    # float32 products: positions to 1e-7 of the scene's size.
    np.testing.assert_allclose(x, mesh[surface.samples], atol=1e-6 * np.abs(mesh).max())
    exact = vertex_normals(mesh, small_rig.template_faces)[surface.samples]
    assert np.einsum("ij,ij->i", nrm, exact).min() > 0.9


def test_matches_gate_by_distance_and_normal():
    pts = np.array([[0.0, 0, 0], [1.0, 0, 0]])
    nrm = np.array([[0.0, 0, 1], [0.0, 0, 1]])
    data = np.array([[0.0, 0, 0.01], [1.0, 0, 0.5]])       # the second too far
    data_n = np.array([[0.0, 0, 1], [0.0, 0, 1]])
    m = match(pts, nrm, Cloud.build(data, data_n, samples=2), gate=0.1, scale=0.05,
              spacing=0.0, min_cosine=0.5)
    assert m.plane_weight[0] > 0 and m.plane_weight[1] == 0 and m.point_weight[1] == 0
    np.testing.assert_allclose(m.point_target[0], data[0])
    np.testing.assert_allclose(m.plane_target[0], data[0])      # on the normal here
    # Normals facing away drop the data -> surface pairs only (see the module's docstring):
    # the first sample keeps its own pair, with its point term.
    assert m.plane_weight[0] > m.point_weight[0] > 0
    flipped = match(pts, nrm, Cloud.build(data, -data_n, samples=2), gate=0.1, scale=0.05,
                    spacing=0.0, min_cosine=0.5)
    np.testing.assert_array_equal(flipped.plane_weight, flipped.point_weight)
    assert flipped.point_weight[0] == m.point_weight[0]
    assert m.explained == 0.5


def test_a_cloud_subsamples_its_points_with_their_normals():
    rng = np.random.default_rng(4)
    points = rng.uniform(-1, 1, (500, 3))
    normals = points / np.linalg.norm(points, axis=1, keepdims=True)
    cloud = Cloud.build(points, normals, samples=100, seed=2)
    assert cloud.points.shape == (100, 3) and cloud.tree.n == 500
    assert cloud.points.dtype == np.float32         # the trees' precision (see Cloud)
    rows = cKDTree(points).query(cloud.points)[1]
    assert len(set(rows)) == 100
    np.testing.assert_array_equal(points[rows].astype(np.float32), cloud.points)
    np.testing.assert_array_equal(normals[rows], cloud.normals)
    np.testing.assert_array_equal(Cloud.build(points, normals, samples=100, seed=2).points,
                                  cloud.points)
    # In the order of a k-d tree's leaves: consecutive points are close.
    step = np.linalg.norm(np.diff(cloud.points, axis=0), axis=1)
    shuffled = np.linalg.norm(np.diff(points[rng.permutation(rows)], axis=0), axis=1)
    assert np.median(step) < 0.7 * np.median(shuffled)
    whole = Cloud.build(points, None, samples=1000)
    assert len(whole.points) == 500 and whole.normals is None


def test_the_residual_has_its_own_gate_and_the_pull_does_not_see_it():
    # A cloud with matches at every distance: the pull at a narrow gate is the same with
    # a wider residual gate, and the residual is that of a match at the wider gate.
    rng = np.random.default_rng(3)
    pts = rng.uniform(-1, 1, (200, 3))
    nrm = rng.standard_normal((200, 3))
    nrm /= np.linalg.norm(nrm, axis=1, keepdims=True)
    data = pts + rng.uniform(0.0, 0.4, (200, 1)) * nrm + 0.05 * rng.standard_normal((200, 3))
    args = dict(scale=0.05, spacing=0.05, min_cosine=0.5)
    cloud = Cloud.build(data, nrm, samples=len(data))
    narrow = match(pts, nrm, cloud, gate=0.1, **args)
    split = match(pts, nrm, cloud, gate=0.1, residual_gate=0.3, **args)
    wide = match(pts, nrm, cloud, gate=0.3, **args)
    pulls = [m.pull(pts, nrm, point_weight=0.1) for m in (split, narrow)]
    for name in ("metric", "force", "scale"):
        np.testing.assert_array_equal(*(getattr(p, name) for p in pulls))
    assert (pulls[0].scale > 0).sum() < 0.5 * len(pts)        # the narrow gate cuts most
    assert split.residual == wide.residual > 1.5 * narrow.residual


def test_options_are_checked():
    with pytest.raises(ValueError):
        TrackOptions(point_weight=-1.0)
    with pytest.raises(ValueError):
        TrackOptions(levels=())
    with pytest.raises(ValueError):
        TrackOptions(temporal_shape=1.5)
    with pytest.raises(ValueError):
        TrackOptions(retry_factor=1.0)
    with pytest.raises(ValueError, match="contour_reuse"):
        TrackOptions(contour_reuse=-0.5)
    assert json.loads(json.dumps(TrackOptions().as_dict()))["samples"] == 1500


# --- synthetic point clouds -------------------------------------------------------------


def test_samples_lie_on_the_surface_uniformly():
    v, f = capsule()
    pts, nrm = sample_surface(v, f, 20000, np.random.default_rng(0))
    assert surface_distance(pts, v, f)[0].max() < 1e-9
    np.testing.assert_allclose(np.linalg.norm(nrm, axis=1), 1.0)
    # Uniform in area: the share of points with x > 0 is the share of the area there.
    tri = v[f]
    area = np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1)
    right = area[tri[:, :, 0].mean(axis=1) > 0].sum() / area.sum()
    assert abs((pts[:, 0] > 0).mean() - right) < 0.02


def test_point_cloud_noise_outliers_and_seed():
    v, f = capsule()
    opts = PointCloudOptions(points=10000, noise=0.002, outliers=0.05)
    pts, nrm, out = point_cloud(v, f, opts, np.random.default_rng(3))
    assert pts.shape == nrm.shape == (10000, 3) and out.sum() == 500
    sigma = 0.002 * bbox_diagonal(v)
    dist = surface_distance(pts[~out], v, f)[0]
    assert dist.max() < 5 * sigma and 0.5 * sigma < np.sqrt(np.mean(dist ** 2)) < 1.5 * sigma
    assert not out[:100].all() and out.any()                    # shuffled
    again = point_cloud(v, f, opts, np.random.default_rng(3))
    np.testing.assert_array_equal(pts, again[0])
    other = point_cloud(v, f, opts, np.random.default_rng(4))
    assert not np.array_equal(pts, other[0])


def test_point_cloud_files_round_trip(tmp_path):
    rng = np.random.default_rng(0)
    pts, nrm = rng.normal(size=(50, 3)), rng.normal(size=(50, 3))
    write_points(tmp_path / "a.ply", pts, nrm)
    back, back_n = read_points(tmp_path / "a.ply")
    np.testing.assert_allclose(back, pts, atol=1e-6)
    np.testing.assert_allclose(back_n, nrm, atol=1e-6)
    write_points(tmp_path / "b.ply", pts)
    assert read_observation(tmp_path / "b.ply")[1] is None
    v, f = capsule()
    write_mesh(tmp_path / "c.obj", v, f)
    obs, obs_n = read_observation(tmp_path / "c.obj")
    np.testing.assert_allclose(obs, v)
    axis = np.stack([np.clip(v[:, 0], -0.5, 0.5), 0 * v[:, 1], 0 * v[:, 2]], axis=1)
    assert np.einsum("ij,ij->i", obs_n, v - axis).min() > 0            # outward


# --- the stage on a procedural capture --------------------------------------------------


def procedural_track_capture(root, **kwargs):
    """A procedural capture to track (``default_capture(..., **kwargs)``), a mean value rig
    of its template in a subdivided box cage, and the stage's capture.json."""
    path = default_capture(root / "cap", frames=6, max_angle_deg=40.0, **kwargs)
    template, faces = read_mesh(path.parent / "template.obj")
    lo, hi = template.min(axis=0), template.max(axis=0)
    cage_v, cage_f = box_cage(lo - 0.05, hi + 0.05)
    rig = build_mean_value_rig(*_subdivided(cage_v, cage_f), template, faces)
    write_rig(root / "rig.h5", rig)
    (root / "capture.json").write_text(json.dumps({"root": str(path.parent)}))
    return root, path.parent, rig


@pytest.fixture(scope="module")
def track_capture(tmp_path_factory):
    """A procedural capture to track from points (and its two tiny silhouettes)."""
    return procedural_track_capture(tmp_path_factory.mktemp("trackcap"), cameras=2,
                                    width=40, height=30, track_from="points",
                                    points=PointCloudOptions(points=3000))


def _subdivided(v, f):
    import pymeshlab
    ms = pymeshlab.MeshSet()
    ms.add_mesh(pymeshlab.Mesh(v, f))
    ms.meshing_surface_subdivision_midpoint(iterations=1)
    return ms.current_mesh().vertex_matrix(), ms.current_mesh().face_matrix()


def run_track(root, out, frames, previous=None, capture_json=None):
    cmd = [sys.executable, str(REPO / "stages" / "track.py"), "--capture-json",
           str(capture_json or root / "capture.json"), "--rig", str(root / "rig.h5"),
           "--frames", frames, "--out", str(out)]
    if previous is not None:
        cmd += ["--previous", str(previous)]
    proc = subprocess.run(cmd, capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    return read_cages(out)


def test_capture_to_track_has_template_clouds_and_ground_truth(track_capture):
    import yaml
    _, cap, _ = track_capture
    manifest = yaml.safe_load((cap / "capture.yaml").read_text())
    assert "meshes" not in manifest and manifest["template"] == "template.obj"
    assert manifest["reconstructions"] == "recon/points_{frame:04d}.ply"
    assert manifest["ground_truth"] == "meshes/mesh_{frame:04d}.obj"
    pts, nrm = read_points(cap / "recon" / "points_0003.ply")
    assert pts.shape == (3000, 3) and nrm is not None
    truth, faces = read_mesh(cap / "meshes" / "mesh_0003.obj")
    # 1 % outliers; the rest within the noise (0.1 % of the diagonal, float32 files).
    dist = surface_distance(pts, truth, faces)[0]
    assert (dist > 5e-3 * bbox_diagonal(truth)).mean() <= 0.011


def test_stage_tracks_chunks_and_never_reads_ground_truth(track_capture, tmp_path):
    root, cap, rig = track_capture
    frames, whole = run_track(root, tmp_path / "whole.h5", "0-5")
    np.testing.assert_array_equal(frames, np.arange(6))
    assert read_cage_parameters(tmp_path / "whole.h5")["options"]["temporal_shape"] == 0.9
    for k in range(6):
        truth = read_mesh(cap / "meshes" / f"mesh_{k:04d}.obj")[0]
        assert surface_rms(rig, whole[k], truth) < 0.005
    # Chained chunks give the same cages as one run.
    run_track(root, tmp_path / "a.h5", "0-2")
    _, second = run_track(root, tmp_path / "b.h5", "3-5", previous=tmp_path / "a.h5")
    np.testing.assert_allclose(second, whole[3:], atol=1e-9)
    # A chunk whose last frame was unreliable (here moved far away): the next chunk
    # starts from its reliable ones.
    done, (fr, first) = read_cage_parameters(tmp_path / "a.h5"), read_cages(tmp_path / "a.h5")
    first[-1] += 10.0
    done["reliable"][-1], done["miss"][-1] = False, None
    write_cages(tmp_path / "bad.h5", list(fr), first, done)
    _, after = run_track(root, tmp_path / "c.h5", "3-5", previous=tmp_path / "bad.h5")
    for k, cage in zip(range(3, 6), after):
        truth = read_mesh(cap / "meshes" / f"mesh_{k:04d}.obj")[0]
        assert surface_rms(rig, cage, truth) < 0.005
    # Ground truth changed (moved far, and one frame removed), in a copy of the capture:
    # the same cages.
    copy = tmp_path / "copy"
    shutil.copytree(cap, copy)
    for k in range(6):
        mesh = copy / "meshes" / f"mesh_{k:04d}.obj"
        v, f = read_mesh(mesh)
        write_mesh(mesh, v + 10.0, f)
    (copy / "meshes" / "mesh_0002.obj").unlink()
    (tmp_path / "copy.json").write_text(json.dumps({"root": str(copy)}))
    _, again = run_track(root, tmp_path / "again.h5", "0-5",
                         capture_json=tmp_path / "copy.json")
    np.testing.assert_array_equal(again, whole)


def test_stage_refuses_a_chunk_without_its_previous_cages(track_capture, tmp_path):
    root, _, _ = track_capture
    proc = subprocess.run([sys.executable, str(REPO / "stages" / "track.py"),
                           "--capture-json", str(root / "capture.json"), "--rig",
                           str(root / "rig.h5"), "--frames", "3-5", "--out",
                           str(tmp_path / "x.h5")], capture_output=True, text=True)
    assert proc.returncode == 2 and "--previous" in proc.stderr


# --- crane ------------------------------------------------------------------------------


@pytest.mark.slow
@pytest.mark.skipif(not CRANE.is_dir(), reason="crane data not available")
def test_crane_first_frames_from_points():
    from cagetrack.cage.build import build_cage

    template, faces = read_mesh(CRANE / "mesh_0000.obj")
    frames = np.stack([read_mesh(CRANE / f"mesh_{f:04d}.obj")[0] for f in range(16)])
    cage_v, cage_f = build_cage(template, faces, target_vertices=141)
    rig = build_mean_value_rig(cage_v, cage_f, template, faces)
    data = clouds(rig, frames, PointCloudOptions())
    _, results = track(rig, data)
    errors = [rms(rig, r.cage, v) for r, v in zip(results, frames)]
    assert np.sqrt(np.mean(np.square(errors))) < 0.01 and max(errors) < 0.02



@pytest.fixture(scope="module")
def silhouette_capture(tmp_path_factory):
    """A procedural capture to track from silhouettes alone."""
    return procedural_track_capture(tmp_path_factory.mktemp("silcap"), cameras=4,
                                    width=160, height=120, track_from="silhouettes")


def test_stage_tracks_from_silhouettes_alone(silhouette_capture, tmp_path):
    import yaml
    root, cap, rig = silhouette_capture
    assert "reconstructions" not in yaml.safe_load((cap / "capture.yaml").read_text())
    frames, cages = run_track(root, tmp_path / "sil.h5", "0-5")
    np.testing.assert_array_equal(frames, np.arange(6))
    params = read_cage_parameters(tmp_path / "sil.h5")
    # temporal_shape auto: the rest shape held firmer without reconstructions.
    assert params["options"]["temporal_shape"] == 0.8 and params["options"]["samples"] == 3000
    assert params["reconstruction"] is None
    truth = [read_mesh(cap / "meshes" / f"mesh_{k:04d}.obj")[0] for k in range(6)]
    errors = [surface_rms(rig, c, v) for c, v in zip(cages, truth)]
    start = surface_rms(rig, rig.cage_vertices, truth[-1])
    assert max(errors) < 0.02 and errors[-1] < 0.5 * start, (errors, start)
    proc = subprocess.run([sys.executable, str(REPO / "stages" / "track.py"), "--capture-json",
                           str(root / "capture.json"), "--rig", str(root / "rig.h5"),
                           "--frames", "0-5", "--settings", '{"silhouette_weight": 0}', "--out",
                           str(tmp_path / "x.h5")], capture_output=True, text=True)
    assert proc.returncode == 2
    assert proc.stderr.strip().splitlines()[-1] == (
        f"error: {cap / 'capture.yaml'}: has no reconstructions to track from, and "
        "silhouettes are off (track.silhouette_weight 0) or missing")
