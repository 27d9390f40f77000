import numpy as np
import pytest

from cagetrack.fit.constraints import select_constraints
from cagetrack.fit.solver import CageFitter, FitOptions, effective_weight
from cagetrack.fit.weight import choose_weight, loo_rms

PAPER = FitOptions(rotations=False)


def noisy_frames(rig, count, seed):
    rng = np.random.default_rng(seed)
    cages = rig.cage_vertices + rng.normal(scale=0.05, size=(count,) + rig.cage_vertices.shape)
    return rig.weights @ cages + rng.normal(scale=0.01, size=(count,) + rig.template_vertices.shape)


def test_closed_form_leave_one_out_equals_refitting(small_rig):
    # Leaving constraint i out and refitting with the same effective weight predicts v_i
    # with residual r_i / (1 - A_ii): the PRESS identity, exact for the linear fit.
    s = select_constraints(small_rig.template_vertices, fraction=0.15, seed=0)
    frames = noisy_frames(small_rig, 2, seed=1)[:, s]
    fitter = CageFitter.solve(small_rig, s, weight=0.3, options=PAPER)
    per_unit = effective_weight(np.ones((1, 1)), small_rig.laplacian, 1.0)   # 1 / ||L||²
    errors = []
    for i in range(s.size):
        rest = np.delete(s, i)
        hs = small_rig.weights[rest]
        # The scale-free weight that gives the same effective weight without row i.
        weight = fitter.weight_effective / (per_unit * np.square(hs).sum())
        left_out = CageFitter.solve(small_rig, rest, weight=weight, options=PAPER)
        cages = left_out.fit(np.delete(frames, i, axis=1))
        predicted = np.einsum("n,fnd->fd", small_rig.weights[s[i]], cages)
        errors.append(np.linalg.norm(frames[:, i] - predicted, axis=1))
    expected = np.sqrt(np.mean(np.square(errors)))
    assert loo_rms(fitter, frames) == pytest.approx(expected, rel=1e-9)


def test_choose_weight_takes_the_smallest_score(small_rig):
    s = select_constraints(small_rig.template_vertices, fraction=0.15, seed=0)
    frames = noisy_frames(small_rig, 3, seed=2)[:, s]
    candidates = [0.0001, 0.01, 1.0, 100.0]
    fitter, weight, scores = choose_weight(small_rig, s, frames, options=PAPER,
                                           candidates=candidates)
    assert len(scores) == 4 and weight == candidates[int(np.argmin(scores))]
    assert fitter.weight_effective == CageFitter.solve(small_rig, s, weight=weight).weight_effective
    # Both extremes lose: no smoothing overfits the noise, heavy smoothing ignores the data.
    assert scores[0] > min(scores) and scores[-1] > min(scores)
    with pytest.raises(ValueError, match="positive"):
        choose_weight(small_rig, s, frames, candidates=[0.0, 1.0])
    with pytest.raises(ValueError, match=r"targets must be \(F, "):
        choose_weight(small_rig, s, frames[0])
