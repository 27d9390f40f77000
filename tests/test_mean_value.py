import numpy as np
import pytest
from conftest import box_cage

from cagetrack.coords.mean_value import NXT, PRV, face_terms, mean_value_coordinates
from cagetrack.rig.build import build_mean_value_rig


def test_partition_of_unity_and_linear_precision():
    rng = np.random.default_rng(0)
    v, f = box_cage([0, 0, 0], [1, 2, 3])
    p = rng.uniform([0.05, 0.05, 0.05], [0.95, 1.95, 2.95], size=(400, 3))
    w = mean_value_coordinates(p, v, f, chunk=97)
    np.testing.assert_allclose(w.sum(axis=1), 1.0, atol=1e-13)
    np.testing.assert_allclose(w @ v, p, atol=1e-12)


def test_centre_of_cube_by_symmetry():
    v, f = box_cage([-1, -1, -1], [1, 1, 1])
    w = mean_value_coordinates(np.zeros((1, 3)), v, f)
    # The triangulation breaks the cube's symmetry, but the point reflection x -> -x maps
    # it onto itself, so opposite corners get equal weights, and linear precision holds.
    opposite = np.argmin(np.abs(v[:, None] + v[None]).sum(2), axis=1)
    np.testing.assert_allclose(w[0], w[0, opposite], atol=1e-14)
    np.testing.assert_allclose(w @ v, 0.0, atol=1e-14)


def test_on_face_and_on_vertex():
    v, f = box_cage([0, 0, 0], [1, 1, 1])
    p = np.array([[0.3, 0.2, 0.0], [0.5, 0.5, 0.0], [1.0, 1.0, 1.0]])
    w = mean_value_coordinates(p, v, f)
    np.testing.assert_allclose(w @ v, p, atol=1e-12)
    np.testing.assert_allclose(w[2], np.eye(8)[7], atol=0)
    # On a face, only that face's corners carry weight.
    assert np.count_nonzero(w[0] > 1e-12) <= 3


def test_rig_records_the_choice(small_rig):
    rig = build_mean_value_rig(small_rig.cage_vertices, small_rig.cage_faces,
                               small_rig.template_vertices, small_rig.template_faces)
    assert rig.parameters["coordinates"] == "mean_value"
    assert rig.checks["max_row_sum_error"] < 1e-12
    assert rig.checks["linear_precision_error"] < 1e-12
    # Mean value coordinates are positive inside a convex cage (Floater et al. 2005); the
    # subdivided box is convex.
    assert rig.checks["min_weight"] > 0


def test_bad_shapes():
    v, f = box_cage([0, 0, 0], [1, 1, 1])
    with pytest.raises(ValueError, match=r"points must be \(m, 3\), got \(4,\)"):
        mean_value_coordinates(np.zeros(4), v, f)


def test_face_terms_sums_are_numpy_reductions_bit_for_bit():
    # face_terms writes its sums over the three corners out (faster than a reduction
    # over a length-3 axis); they must be the same additions in the same order.
    rng = np.random.default_rng(7)
    v, f = box_cage([0, 0, 0], [1, 2, 3])
    v = v + rng.uniform(-0.1, 0.1, v.shape)
    x = np.concatenate([rng.uniform(0.2, 0.8, (60, 3)) * [1, 2, 3], v[:2]])  # 2 at corners
    with np.errstate(divide="ignore", invalid="ignore"):
        t = face_terms(x, v[f])
        w = (t.theta - t.c[:, :, NXT] * t.theta[:, :, PRV] - t.c[:, :, PRV] * t.theta[:, :, NXT]) \
            / t.denominator
    np.testing.assert_array_equal(t.half, t.theta.sum(axis=2, keepdims=True) / 2.0)
    skip = ((np.abs(t.s) <= 1e-10).any(axis=2, keepdims=True)
            | ~np.isfinite(w).all(axis=2, keepdims=True))
    np.testing.assert_array_equal(t.skip, skip)
    assert skip.any() and not skip.all()
    np.testing.assert_array_equal(t.w, np.where(skip, 0.0, w))
