"""The tracker's own measure of fit (silhouette misfit) and how frames are judged by it."""

import numpy as np
import pytest

from cagetrack.geom.mesh import bbox_diagonal, unique_edges
from cagetrack.score.scoring import render_silhouette
from cagetrack.synth.cameras import ring_cameras
from cagetrack.synth.figures import capsule
from cagetrack.track.monitor import SilhouetteGrid, misfit
from cagetrack.track.quality import FIT_FLOOR, SPREAD, SPREAD_FRAMES, Judge, best


@pytest.fixture(scope="module")
def limb():
    v, f = capsule(length=0.8, radius=0.1, around=32, along=24, cap_rings=8)
    edges = unique_edges(f)
    edge = float(np.median(np.linalg.norm(v[edges[:, 0]] - v[edges[:, 1]], axis=1)))
    cameras = ring_cameras(4, center=v.mean(axis=0), radius=4 * bbox_diagonal(v),
                           height_offset=0.3, width=320, height=240, fov_deg=25.0)
    return v, f, edge, cameras


def grid_of(vertices, faces, cameras, edge):
    masks = [render_silhouette(vertices, faces, c, closed=True) for c in cameras]
    return SilhouetteGrid.build(masks, cameras, edge=edge, reference=vertices), masks


def test_the_mesh_that_made_the_silhouettes_fits_them(limb):
    v, f, edge, cameras = limb
    grid, _ = grid_of(v, f, cameras, edge)
    assert len(grid.cameras) == 4
    # The grid's rounding is opened away: the truth scores (about) nothing.
    assert misfit(grid, v).max() <= FIT_FLOOR


def test_a_shifted_mesh_misfits_by_the_area_it_misses_and_adds(limb):
    # Shifted sideways by one and a half times its width in every view, the mesh's
    # silhouette misses and adds bands wider than the opening: the misfit is near the
    # exact XOR's share at full resolution (the grid opens away the bands' thin ends and
    # rounds them by a cell).
    v, f, edge, cameras = limb
    grid, masks = grid_of(v, f, cameras, edge)
    up = np.array([0.0, 1.0, 0.0])
    shifts = []
    for k, camera in enumerate(cameras):
        side = np.cross(camera.R[2], up)
        moved = v + 0.3 * side / np.linalg.norm(side)
        rendered = render_silhouette(moved, f, camera, closed=True)
        exact = np.count_nonzero(rendered ^ masks[k]) / np.count_nonzero(masks[k])
        shifts.append((misfit(grid, moved)[k], exact))
    for got, exact in shifts:
        assert exact > 0.3 and got == pytest.approx(exact, rel=0.1)


def test_misfit_grows_with_the_error(limb):
    v, f, edge, cameras = limb
    grid, _ = grid_of(v, f, cameras, edge)
    centre = v.mean(axis=0)
    scales = [1.0, 1.1, 1.25, 1.5]
    fits = [misfit(grid, centre + s * (v - centre)).mean() for s in scales]
    assert fits[0] <= FIT_FLOOR and all(a < b for a, b in zip(fits, fits[1:]))


def test_a_camera_without_the_subject_is_left_out(limb):
    v, f, edge, cameras = limb
    masks = [render_silhouette(v, f, c, closed=True) for c in cameras]
    masks[1] = np.zeros_like(masks[1])
    grid = SilhouetteGrid.build(masks, cameras, edge=edge, reference=v)
    assert [c.name for c in grid.cameras] == [cameras[k].name for k in (0, 2, 3)]
    assert misfit(grid, v).shape == (3,)


def judge(**kw):
    args = dict(residuals=[1.0] * 5, fits=[0.001] * 5, early_fits=[], residual_floor=0.1,
                retry_factor=1.25, loss_factor=3.0, loss_fit=0.01)
    return Judge(**{**args, **kw})


class At:
    def __init__(self, residual, fit=None):
        self.residual, self.fit = residual, fit


def test_judge_by_residual_and_by_misfit():
    j = judge()
    assert not j.suspicious(At(1.2, 0.001)) and j.suspicious(At(1.3, 0.001))
    assert not j.lost(At(2.9, 0.001)) and j.lost(At(3.1, 0.001))
    # Misfits against their median, never below the floor: +0.5 % of the silhouette is
    # suspicious, +1 % lost.
    usual = FIT_FLOOR
    assert not j.suspicious(At(1.0, usual + 0.0049)) and j.suspicious(At(1.0, usual + 0.0051))
    assert not j.lost(At(1.0, usual + 0.0099)) and j.lost(At(1.0, usual + 0.0101))
    assert not j.lost(At(1.0, None))
    # A track whose misfit crept up is judged against its first frames' too.
    crept = judge(fits=[0.02] * 5, early_fits=[0.003] * 5)
    assert crept.lost(At(1.0, 0.0131)) and not crept.lost(At(1.0, 0.0129))
    assert judge(fits=[0.004] * 5, early_fits=[0.02] * 5).lost(At(1.0, 0.0141))
    # Without recent frames nothing is out of line, by its residual or its misfit.
    assert not judge(residuals=[], fits=[]).lost(At(1e9, 0.5))
    # The floor: residuals below it all fit.
    assert not judge(residuals=[1e-6] * 3, residual_floor=0.1).lost(At(0.29))


def test_noisy_silhouettes_widen_the_misfit_margin():
    # Misfits of 14 % +- 1 % (median absolute deviation 1 %): the margin is SPREAD robust
    # standard deviations, 1.4826 * SPREAD %, not loss_fit's 1 %.
    noisy = judge(fits=[0.13, 0.14, 0.15, 0.14, 0.13, 0.15, 0.14])
    margin = SPREAD * 1.4826 * 0.01
    assert margin > 0.01
    assert not noisy.lost(At(1.0, 0.14 + margin - 1e-4))
    assert noisy.lost(At(1.0, 0.14 + margin + 1e-4))
    assert noisy.suspicious(At(1.0, 0.14 + margin / 2 + 1e-4))
    assert not noisy.suspicious(At(1.0, 0.14 + margin / 2 - 1e-4))
    # Steady misfits keep loss_fit's margin; too few frames have no spread.
    assert judge(fits=[0.14] * 7).lost(At(1.0, 0.1501))
    few = [0.10, 0.14, 0.18][:SPREAD_FRAMES - 1]
    assert judge(fits=few).lost(At(1.0, float(np.median(few)) + 0.0101))


def test_best_prefers_the_silhouettes_and_breaks_near_ties_by_residual():
    assert best([At(1.0, 0.02), At(2.0, 0.005), At(0.5, 0.03)]) == 1
    assert best([At(1.0, 0.005), At(0.8, 0.007), At(0.5, 0.0076)]) == 1
    assert best([At(1.0), At(0.8), At(0.9)]) == 1
    assert best([At(1.0, 0.01), At(0.8)]) == 1           # a misfit missing: by residual
