import numpy as np
import pytest

from cagetrack.constraints import select_constraints
from cagetrack.fit import CageFitter, read_solver, write_solver
from cagetrack.geometry import bbox_diagonal


def moved_cages(rig, frames, seed):
    """Random smooth-ish cage motions: rest cage + per-vertex offsets."""
    rng = np.random.default_rng(seed)
    return rig.cage_vertices + rng.normal(scale=0.05, size=(frames,) + rig.cage_vertices.shape)


def test_exact_recovery_all_vertices_no_regularization(small_rig):
    cages = moved_cages(small_rig, 4, seed=0)
    frames = small_rig.weights @ cages                        # truth lies in span(H)
    s = select_constraints(small_rig.weights.shape[0], fraction=1.0, seed=0)
    fitter = CageFitter.solve(small_rig.weights[s], small_rig.laplacian, small_rig.delta,
                              weight=0.0)
    regenerated = small_rig.weights @ fitter.fit(frames[:, s])
    diag = bbox_diagonal(small_rig.template_vertices)
    assert np.abs(regenerated - frames).max() < 1e-6 * diag


@pytest.mark.parametrize("weight", [0.01, 1.0, 100.0])
def test_rest_and_translation_are_fixed_points(small_rig, weight):
    # L annihilates translations and L @ rest = delta, so both terms of eq. 3 vanish.
    s = select_constraints(small_rig.weights.shape[0], fraction=0.2, seed=1)
    fitter = CageFitter.solve(small_rig.weights[s], small_rig.laplacian, small_rig.delta,
                              weight=weight)
    shift = np.array([0.3, -0.1, 0.2])
    cages = fitter.fit(np.stack([small_rig.template_vertices[s],
                                 small_rig.template_vertices[s] + shift]))
    np.testing.assert_allclose(cages[0], small_rig.cage_vertices, atol=1e-9)
    np.testing.assert_allclose(cages[1], small_rig.cage_vertices + shift, atol=1e-9)


def test_regularization_pulls_toward_rest_shape(small_rig):
    cages = moved_cages(small_rig, 1, seed=2)
    frame = (small_rig.weights @ cages)[0]
    s = select_constraints(small_rig.weights.shape[0], fraction=0.3, seed=0)
    fits = [CageFitter.solve(small_rig.weights[s], small_rig.laplacian, small_rig.delta,
                             weight=w).fit(frame[s]) for w in (1e-6, 1e3)]
    lap = small_rig.laplacian
    rough = [np.linalg.norm(lap @ c - small_rig.delta) for c in fits]
    assert rough[1] < 0.1 * rough[0]


def test_underdetermined_without_weight_is_an_error(small_rig):
    s = np.arange(5)
    with pytest.raises(ValueError, match="do not determine"):
        CageFitter.solve(small_rig.weights[s], small_rig.laplacian, small_rig.delta, weight=0.0)


def test_constraints_reproducible_and_sized():
    a = select_constraints(10002, fraction=0.05, seed=7)
    b = select_constraints(10002, fraction=0.05, seed=7)
    c = select_constraints(10002, fraction=0.05, seed=8)
    np.testing.assert_array_equal(a, b)
    assert not np.array_equal(a, c)
    assert a.size == 500 and np.all(np.diff(a) > 0)
    np.testing.assert_array_equal(select_constraints(10, fraction=1.0, seed=0), np.arange(10))
    with pytest.raises(ValueError):
        select_constraints(10, fraction=0.0, seed=0)


def test_solver_file_round_trip(tmp_path, small_rig):
    s = select_constraints(small_rig.weights.shape[0], fraction=0.5, seed=0)
    fitter = CageFitter.solve(small_rig.weights[s], small_rig.laplacian, small_rig.delta,
                              weight=0.1)
    write_solver(tmp_path / "solver.h5", fitter, s, {"seed": 0})
    back, s2, params = read_solver(tmp_path / "solver.h5")
    np.testing.assert_array_equal(s2, s)
    np.testing.assert_array_equal(back.matrix, fitter.matrix)
    assert params["weight_effective"] == fitter.weight_effective
