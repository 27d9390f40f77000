"""Refinement of the rest cage's vertices (cagetrack.cage.refine)."""

import numpy as np
from conftest import box_cage

from cagetrack.cage.refine import (_objective, _pullback, edge_folds, face_angles,
                                   refine_positions, shape_guarded)
from cagetrack.coords.mean_value import face_terms, mean_value_coordinates
from cagetrack.coords.subspace import subspace_projection


def _bent_points(seed=0, frames=4):
    """Points in a 1 x 1 x 3 box and frames bending its upper half about x: (s, 3), (t, s, 3)."""
    rng = np.random.default_rng(seed)
    p = rng.uniform([0.1, 0.1, 0.1], [0.9, 0.9, 2.9], size=(300, 3))
    motion = []
    for angle in np.linspace(0.1, 0.6, frames):
        # Smooth in z, so no cage spans it exactly: the residual is not zero.
        a = angle * np.clip((p[:, 2] - 1.0) / 1.5, 0.0, 1.0) ** 2
        y, z = p[:, 1] - 0.5, p[:, 2] - 1.0
        motion.append(np.column_stack([p[:, 0], 0.5 + np.cos(a) * y - np.sin(a) * z,
                                       1.0 + np.sin(a) * y + np.cos(a) * z]))
    return p, np.array(motion)


def _jittered_box(seed=1):
    v, f = box_cage([0, 0, 0], [1, 1, 3])
    v = v + np.random.default_rng(seed).uniform(-0.05, 0.05, v.shape)
    return v, f


def test_face_weights_scatter_to_mean_value_coordinates():
    v, f = _jittered_box()
    p, _ = _bent_points()
    w = np.zeros((p.shape[0], v.shape[0]))
    np.add.at(w.T, f.ravel(), face_terms(p, v[f]).w.reshape(p.shape[0], -1).T)
    np.testing.assert_allclose(w / w.sum(axis=1, keepdims=True),
                               mean_value_coordinates(p, v, f), atol=1e-12)


def test_pullback_matches_finite_differences():
    v, f = _jittered_box()
    p, _ = _bent_points()
    g = np.random.default_rng(2).normal(size=(p.shape[0], f.shape[0], 3))
    pulled = _pullback(face_terms(p, v[f]), g)
    step = 1e-6
    for face, corner, axis in [(0, 0, 0), (3, 1, 2), (7, 2, 1), (11, 0, 2)]:
        moved = [v[f].copy(), v[f].copy()]
        moved[0][face, corner, axis] += step
        moved[1][face, corner, axis] -= step
        fd = (np.sum(g * face_terms(p, moved[0]).w) -
              np.sum(g * face_terms(p, moved[1]).w)) / (2 * step)
        assert abs(fd - pulled[face, corner, axis]) <= 1e-6 * max(1.0, abs(fd))


def test_pulling_back_leaves_the_face_terms_for_the_next_pullback():
    # The objective pulls back through the face terms its value was computed from: the
    # pullback must not change them, and gives the bits of freshly computed ones.
    v, f = _jittered_box()
    p, _ = _bent_points()
    g = np.random.default_rng(4).normal(size=(p.shape[0], f.shape[0], 3))
    kept = face_terms(p, v[f])
    before = {name: np.array(getattr(kept, name)) for name in vars(kept)}
    first = _pullback(kept, g)
    for name, value in before.items():
        np.testing.assert_array_equal(np.array(getattr(kept, name)), value, err_msg=name)
    np.testing.assert_array_equal(_pullback(kept, g), first)
    np.testing.assert_array_equal(_pullback(face_terms(p, v[f]), g), first)


def test_objective_is_the_subspace_residual_and_its_gradient():
    v, f = _jittered_box()
    p, motion = _bent_points()
    stacked = motion.transpose(1, 0, 2).reshape(p.shape[0], -1)
    value, grad = _objective(v.ravel(), f, p, stacked)
    fitted = subspace_projection(mean_value_coordinates(p, v, f), motion)
    np.testing.assert_allclose(value, np.mean(np.sum((motion - fitted) ** 2, axis=2)),
                               rtol=1e-10)
    direction = np.random.default_rng(3).normal(size=grad.shape)
    step = 1e-6
    fd = (_objective(v.ravel() + step * direction, f, p, stacked)[0]
          - _objective(v.ravel() - step * direction, f, p, stacked)[0]) / (2 * step)
    np.testing.assert_allclose(grad @ direction, fd, rtol=1e-5)


def test_refinement_lowers_the_residual_within_reach():
    v, f = _jittered_box()
    p, motion = _bent_points()
    stacked = motion.transpose(1, 0, 2).reshape(p.shape[0], -1)
    reach = np.full(v.shape[0], 0.2)
    moved = refine_positions(v, f, p, motion, reach, iterations=5)
    assert np.all(np.abs(moved - v) <= reach[:, None] + 1e-12)
    before = _objective(v.ravel(), f, p, stacked)[0]
    after = _objective(moved.ravel(), f, p, stacked)[0]
    assert after < 0.8 * before


def test_shape_guard_stops_slivers_and_folds_but_keeps_harmless_moves():
    v, f = box_cage([0, 0, 0], [1, 1, 1])
    floor = face_angles(v, f).min()
    # Pulling a corner almost onto the opposite corner of a face makes a sliver there.
    corner = int(np.argmin(v.sum(axis=1)))
    far = int(np.argmax(v.sum(axis=1)))
    step = np.zeros_like(v)
    step[corner] = 0.9 * (v[far] - v[corner])
    guarded = shape_guarded(v, f, step)
    assert face_angles(v + guarded, f).min() >= floor - 1e-12
    assert edge_folds(v + guarded, f)[0].max() <= edge_folds(v, f)[0].max() + 1e-12
    assert np.linalg.norm(guarded[corner]) < np.linalg.norm(step[corner])
    # Scaling the cage changes no angle: the step is kept whole.
    np.testing.assert_array_equal(shape_guarded(v, f, 0.1 * v), 0.1 * v)


def test_edge_folds_of_a_box():
    v, f = box_cage([0, 0, 0], [1, 2, 3])
    folds, pairs = edge_folds(v, f)
    assert folds.size == 18 and pairs.shape == (18, 2)
    # 12 box edges at right angles, 6 face diagonals flat.
    np.testing.assert_allclose(np.sort(folds), [0.0] * 6 + [np.pi / 2] * 12, atol=1e-12)
