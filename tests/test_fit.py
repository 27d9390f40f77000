import h5py
import numpy as np
import pytest
import scipy.linalg as la
from scipy.spatial.transform import Rotation

from cagetrack import settings
from cagetrack.errors import InputError
from cagetrack.fit.constraints import select_constraints
from cagetrack.fit.robust import huber_weights
from cagetrack.fit.solver import CageFitter, FitOptions, fit_frames, read_solver, write_solver
from cagetrack.geom.mesh import bbox_diagonal
from cagetrack.geom.rotations import OneRings

PAPER = FitOptions(rotations=False)


def moved_cages(rig, frames, seed):
    """Random smooth-ish cage motions: rest cage + per-vertex offsets."""
    rng = np.random.default_rng(seed)
    return rig.cage_vertices + rng.normal(scale=0.05, size=(frames,) + rig.cage_vertices.shape)


def constrained(rig, fraction, seed=0):
    return select_constraints(rig.template_vertices, fraction=fraction, seed=seed)


@pytest.mark.parametrize("options", [PAPER, FitOptions(), FitOptions(loss="huber", iterations=3)])
def test_exact_recovery_all_vertices_no_regularization(small_rig, options):
    cages = moved_cages(small_rig, 4, seed=0)
    frames = small_rig.weights @ cages                        # truth lies in span(H)
    s = constrained(small_rig, 1.0)
    fitter = CageFitter.solve(small_rig, s, weight=0.0, options=options)
    regenerated = small_rig.weights @ fitter.fit(frames[:, s])
    diag = bbox_diagonal(small_rig.template_vertices)
    assert np.abs(regenerated - frames).max() < 1e-6 * diag


def test_rotation_aware_recovers_a_rigid_motion_the_paper_flattens(small_rig):
    # A rotated and shifted rest cage is a fixed point of the rotation-aware energy (L R c
    # = R delta and every constraint is met), so alternating converges to it exactly; the
    # paper's fixed delta resists the rotation whatever the iterations.
    rotation = Rotation.from_rotvec([0.3, -0.5, 0.8]).as_matrix()
    cage = small_rig.cage_vertices @ rotation.T + [0.1, 0.2, -0.3]
    s = constrained(small_rig, 0.2)
    targets = (small_rig.weights @ cage)[s]
    aware = CageFitter.solve(small_rig, s, weight=1.0, options=FitOptions(iterations=40))
    paper = CageFitter.solve(small_rig, s, weight=1.0, options=PAPER)
    np.testing.assert_allclose(aware.fit(targets), cage, atol=1e-10)
    assert np.abs(paper.fit(targets) - cage).max() > 0.03


def test_one_rotation_pass_is_the_linear_fit_with_rotated_deltas(small_rig):
    # c = D (R_k delta_k) + P v per frame, R from the linear fit c0 = offset + P v.
    frames = small_rig.weights @ moved_cages(small_rig, 3, seed=10)
    s = constrained(small_rig, 0.3)
    fitter = CageFitter.solve(small_rig, s, weight=0.3)
    linear = CageFitter.solve(small_rig, s, weight=0.3, options=PAPER).fit(frames[:, s])
    rotations = OneRings(small_rig.cage_vertices, small_rig.cage_faces).rotations(linear)
    for f in range(3):
        rotated = np.einsum("nij,nj->ni", rotations[f], fitter.delta)
        expected = fitter.delta_map @ rotated + fitter.matrix @ frames[f, s]
        np.testing.assert_allclose(fitter.fit(frames[f, s]), expected, atol=1e-12)
    got = fitter.fit(frames[:, s])
    assert got.flags.c_contiguous and got.shape == (3,) + small_rig.cage_vertices.shape


@pytest.mark.parametrize("options", [PAPER, FitOptions(), FitOptions(loss="huber")])
@pytest.mark.parametrize("weight", [0.01, 1.0, 100.0])
def test_rest_and_translation_are_fixed_points(small_rig, weight, options):
    # L annihilates translations and L @ rest = delta, so both terms of eq. 3 vanish.
    s = constrained(small_rig, 0.2, seed=1)
    fitter = CageFitter.solve(small_rig, s, weight=weight, options=options)
    shift = np.array([0.3, -0.1, 0.2])
    cages = fitter.fit(np.stack([small_rig.template_vertices[s],
                                 small_rig.template_vertices[s] + shift]))
    np.testing.assert_allclose(cages[0], small_rig.cage_vertices, atol=1e-9)
    np.testing.assert_allclose(cages[1], small_rig.cage_vertices + shift, atol=1e-9)


def test_regularization_pulls_toward_rest_shape(small_rig):
    cages = moved_cages(small_rig, 1, seed=2)
    frame = (small_rig.weights @ cages)[0]
    s = constrained(small_rig, 0.3)
    fits = [CageFitter.solve(small_rig, s, weight=w, options=PAPER).fit(frame[s])
            for w in (1e-6, 1e3)]
    rough = [np.linalg.norm(small_rig.laplacian @ c - small_rig.delta) for c in fits]
    assert rough[1] < 0.1 * rough[0]


def test_single_frame_equals_stacked(small_rig):
    frames = (small_rig.weights @ moved_cages(small_rig, 3, seed=3))
    s = constrained(small_rig, 0.3)
    fitter = CageFitter.solve(small_rig, s, weight=0.1, options=FitOptions(iterations=2))
    stacked = fitter.fit(frames[:, s])
    np.testing.assert_allclose(fitter.fit(frames[1, s]), stacked[1], atol=1e-12)


def test_huber_beats_least_squares_on_outliers(small_rig):
    # Truth in the subspace; a tenth of the constraints moved by 0.3 (half the limb).
    rng = np.random.default_rng(4)
    frames = small_rig.weights @ moved_cages(small_rig, 3, seed=4)
    s = constrained(small_rig, 0.5)
    targets = frames[:, s].copy()
    bad = rng.choice(s.size, size=s.size // 10, replace=False)
    targets[:, bad] += 0.3 * rng.choice([-1.0, 1.0], size=(3, bad.size, 3))
    errors = {}
    for loss in ("l2", "huber"):
        fitter = CageFitter.solve(small_rig, s, weight=0.01,
                                  options=FitOptions(rotations=False, loss=loss, iterations=10))
        errors[loss] = np.abs(small_rig.weights @ fitter.fit(targets) - frames).max()
    assert errors["huber"] < 0.2 * errors["l2"]


def test_one_huber_pass_is_the_weighted_least_squares_fit(small_rig):
    # The low-rank re-solve equals the dense weighted normal equations.
    frames = small_rig.weights @ moved_cages(small_rig, 2, seed=5)
    s = constrained(small_rig, 0.4)
    targets = frames[:, s] + np.random.default_rng(5).normal(scale=0.02, size=(2, s.size, 3))
    options = FitOptions(rotations=False, loss="huber", huber_threshold=1.0, iterations=1)
    fitter = CageFitter.solve(small_rig, s, weight=0.5, options=options)
    linear = CageFitter.solve(small_rig, s, weight=0.5, options=PAPER).fit(targets)
    hs = small_rig.weights[s]
    omega = huber_weights(np.linalg.norm(targets - np.matmul(hs, linear), axis=2), threshold=1.0)
    assert (omega < 1).any() and (omega == 1).any()
    lap = small_rig.laplacian.toarray()
    w = fitter.weight_effective
    for f in range(2):
        system = w * lap.T @ lap + hs.T @ (omega[f][:, None] * hs)
        rhs = w * lap.T @ small_rig.delta + hs.T @ (omega[f][:, None] * targets[f])
        np.testing.assert_allclose(fitter.fit(targets[f]), la.solve(system, rhs), atol=1e-10)


def test_fit_is_deterministic(small_rig):
    frames = small_rig.weights @ moved_cages(small_rig, 3, seed=6)
    s = constrained(small_rig, 0.3, seed=9)
    options = FitOptions(loss="huber", iterations=3)
    a = CageFitter.solve(small_rig, s, weight=0.2, options=options).fit(frames[:, s])
    b = CageFitter.solve(small_rig, s, weight=0.2, options=options).fit(frames[:, s])
    np.testing.assert_array_equal(a, b)


def test_underdetermined_without_weight_is_an_error(small_rig):
    with pytest.raises(ValueError, match="do not determine"):
        CageFitter.solve(small_rig, np.arange(5), weight=0.0)


def test_bad_inputs(small_rig):
    s = constrained(small_rig, 0.3)
    with pytest.raises(ValueError, match="constraints must be"):
        CageFitter.solve(small_rig, np.array([0, 10**6]), weight=1.0)
    with pytest.raises(ValueError, match="weight must be"):
        CageFitter.solve(small_rig, s, weight=-1.0)
    fitter = CageFitter.solve(small_rig, s, weight=1.0)
    with pytest.raises(ValueError, match=r"got \(2, 3\)"):
        fitter.fit(np.zeros((2, 3)))
    for bad in ({"loss": "tukey"}, {"iterations": 0}, {"huber_threshold": 0.0},
                {"temporal_weight": -1.0}):
        with pytest.raises(ValueError):
            FitOptions(**bad)


def test_options_from_a_fit_block_take_its_options_and_leave_the_rest():
    assert FitOptions.from_settings(settings.block_defaults("fit")) == FitOptions()
    block = {**settings.block_defaults("fit"), "loss": "huber", "iterations": 3,
             "constraint_fraction": 0.5}
    assert FitOptions.from_settings(block) == FitOptions(loss="huber", iterations=3)
    with pytest.raises(ValueError):
        FitOptions.from_settings({"iterations": 0})


def test_fit_frames_chunks_agree_with_the_whole_sequence(small_rig):
    # With temporal smoothing a chunk is fitted through its halo: chunks, a single frame
    # and the whole sequence give the same cages (to the halo's 1e-6 tolerance).
    rng = np.random.default_rng(7)
    sequence = list(range(10, 70))
    motion = np.cumsum(rng.normal(scale=0.01,
                                  size=(len(sequence),) + small_rig.cage_vertices.shape),
                       axis=0)
    frames = dict(zip(sequence, small_rig.weights @ (small_rig.cage_vertices + motion)))
    s = constrained(small_rig, 0.3)
    fitter = CageFitter.solve(small_rig, s, weight=0.1,
                              options=FitOptions(rotations=False, temporal_weight=2.0))
    whole = fit_frames(fitter, lambda f: frames[f][s], sequence, sequence)
    chunked = np.concatenate([fit_frames(fitter, lambda f: frames[f][s], sequence,
                                         sequence[i:i + 20]) for i in range(0, 60, 20)])
    single = fit_frames(fitter, lambda f: frames[f][s], sequence, [37])
    scale = np.abs(motion).max()
    np.testing.assert_allclose(chunked, whole, atol=1e-6 * scale)
    np.testing.assert_allclose(single[0], whole[27], atol=1e-6 * scale)
    plain = fitter.fit(np.stack([frames[f][s] for f in sequence]))
    assert np.abs(whole - plain).max() > 10 * 1e-6 * scale      # it did smooth
    with pytest.raises(ValueError, match="frame 5 is not in the sequence"):
        fit_frames(fitter, lambda f: frames[f][s], sequence, [5])


def test_fit_frames_without_temporal_weight_is_the_per_frame_fit(small_rig):
    frames = small_rig.weights @ moved_cages(small_rig, 4, seed=8)
    s = constrained(small_rig, 0.3)
    fitter = CageFitter.solve(small_rig, s, weight=0.1)
    got = fit_frames(fitter, lambda f: frames[f][s], [0, 1, 2, 3], [3, 1])
    np.testing.assert_array_equal(got, fitter.fit(frames[[3, 1]][:, s]))


def test_solver_file_round_trip(tmp_path, small_rig):
    s = constrained(small_rig, 0.5)
    options = FitOptions(loss="huber", huber_threshold=3.0, iterations=2, temporal_weight=0.5)
    fitter = CageFitter.solve(small_rig, s, weight=0.1, options=options)
    write_solver(tmp_path / "solver.h5", fitter, s, {"seed": 0})
    back, s2, params = read_solver(tmp_path / "solver.h5")
    np.testing.assert_array_equal(s2, s)
    assert back.options == options
    assert params["weight_effective"] == fitter.weight_effective and params["seed"] == 0
    targets = (small_rig.weights @ moved_cages(small_rig, 2, seed=9))[:, s]
    np.testing.assert_array_equal(back.fit(targets), fitter.fit(targets))


def test_solver_file_with_bad_options_is_an_input_error(tmp_path, small_rig):
    s = constrained(small_rig, 0.5)
    write_solver(tmp_path / "solver.h5", CageFitter.solve(small_rig, s, weight=0.1), s, {})
    with h5py.File(tmp_path / "solver.h5", "r+") as f:
        f.attrs["parameters"] = f.attrs["parameters"].replace('"l2"', '"cubic"')
    with pytest.raises(InputError, match=r"solver\.h5: bad fit options"):
        read_solver(tmp_path / "solver.h5")
