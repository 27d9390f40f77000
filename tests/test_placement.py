"""Adaptive constraints: even coverage, then the rest where the held-out fit is worst."""

import numpy as np
import pytest
from test_fit_weight_heldout import bent_frames

from cagetrack.coords.deform import deform
from cagetrack.fit.constraints import even_order, select_constraints
from cagetrack.fit.placement import WORST_SHARE, _spread, adaptive_constraints
from cagetrack.fit.solver import FitOptions
from cagetrack.fit.weight import choose_weight

PAPER = FitOptions(rotations=False)


def bumped_frames(rig, count, seed):
    """bent_frames with one patch of the template pushed out along the radius by up to
    5 cm in every frame: a bump the cage cannot follow, so its fit is worst there.
    Returns the frames (count, m, 3) and the patch's vertex indices."""
    frames = bent_frames(rig, count, seed)
    v = rig.template_vertices
    d = np.linalg.norm(v - v[np.argmax(v[:, 0] + v[:, 1])], axis=1)
    bump = 0.05 * np.exp(-(d / 0.12) ** 2)
    radial = v * [0.0, 1.0, 1.0]                    # away from the capsule's axis (x)
    radial /= np.maximum(np.linalg.norm(radial, axis=1, keepdims=True), 1e-12)
    return frames + bump[:, None] * radial, np.flatnonzero(bump > 0.025)


def worst_error(rig, constraints, frames):
    """Max vertex error (scene units) of the held-out-weighted fit of ``frames``."""
    fitter, _, _ = choose_weight(rig, constraints, frames[:, constraints], options=PAPER,
                                 frames=frames)
    return np.linalg.norm(deform(rig.weights, fitter.fit(frames[:, constraints])) - frames,
                          axis=2).max()


def test_adaptive_keeps_the_even_prefix_and_the_count(small_rig):
    frames, _ = bumped_frames(small_rig, 3, seed=1)
    m = small_rig.template_vertices.shape[0]
    s = adaptive_constraints(small_rig, frames, fraction=0.2, seed=4, options=PAPER)
    even = select_constraints(small_rig.template_vertices, fraction=0.2, seed=4)
    assert s.size == even.size and np.all(np.diff(s) > 0) and s.dtype == np.int64
    prefix = even_order(small_rig.template_vertices,
                        even.size - round(WORST_SHARE * even.size), seed=4)
    assert np.isin(prefix, s).all()
    # All constrained: nothing is left to place.
    np.testing.assert_array_equal(
        adaptive_constraints(small_rig, frames, fraction=1.0, seed=0, options=PAPER),
        np.arange(m))


def test_adaptive_constrains_where_the_fit_is_worst(small_rig):
    frames, patch = bumped_frames(small_rig, 4, seed=2)
    s = adaptive_constraints(small_rig, frames, fraction=0.3, seed=0, options=PAPER)
    even = select_constraints(small_rig.template_vertices, fraction=0.3, seed=0)
    placed = np.setdiff1d(s, even)
    # The bump is a sixteenth of the template, and most of the placed constraints land on
    # it (60 % on the small rig, which is the same every run); the worst error falls by
    # 12.4 % on it, 10 % required.
    assert np.isin(placed, patch).mean() >= 0.5 > np.isin(even, patch).mean()
    assert worst_error(small_rig, s, frames) < 0.90 * worst_error(small_rig, even, frames)


def test_adaptive_with_a_fixed_weight_and_bad_frames(small_rig):
    frames, _ = bumped_frames(small_rig, 2, seed=3)
    s = adaptive_constraints(small_rig, frames, fraction=0.2, seed=0, weight=0.1,
                             options=PAPER)
    assert s.size == select_constraints(small_rig.template_vertices, fraction=0.2,
                                        seed=0).size
    with pytest.raises(ValueError, match=r"frames must be \(F, "):
        adaptive_constraints(small_rig, frames[:, :10], fraction=0.2, seed=0)


def test_spread_skips_neighbours_of_the_ones_taken():
    v = np.array([[0.0, 0, 0], [0.01, 0, 0], [1.0, 0, 0], [0.02, 0, 0], [2.0, 0, 0]])
    np.testing.assert_array_equal(_spread(v, np.arange(5), 3, radius=0.5), [0, 2, 4])
    # Too few far apart: the best of the others fill the count.
    np.testing.assert_array_equal(_spread(v, np.array([0, 1, 3]), 2, radius=0.5), [0, 1])
