"""The held-out weight choice: scored on the vertices the fit does not see."""

import numpy as np
import pytest

from cagetrack.coords.deform import deform
from cagetrack.fit.constraints import select_constraints
from cagetrack.fit.solver import CageFitter, FitOptions
from cagetrack.fit.weight import choose_weight, heldout_rms, loo_rms

PAPER = FitOptions(rotations=False)
CANDIDATES = [0.001, 0.01, 0.1, 1.0, 10.0]


def bent_frames(rig, count, seed):
    """Frames a cage cannot quite follow: each cage vertex moved by a smooth random field
    (so a Laplacian prior helps) plus a little vertex noise, (count, m, 3)."""
    rng = np.random.default_rng(seed)
    c = rig.cage_vertices
    out = []
    for _ in range(count):
        a, k = rng.normal(scale=0.08, size=(2, 3)), rng.normal(scale=4.0, size=(3, 3))
        cage = c + a[0] * np.sin(c @ k[0])[:, None] + a[1] * np.cos(c @ k[1])[:, None]
        out.append(rig.weights @ cage)
    return np.stack(out) + rng.normal(scale=0.003, size=(count,) + rig.template_vertices.shape)


def test_heldout_rms_is_the_error_of_the_unconstrained_vertices(small_rig):
    s = select_constraints(small_rig.template_vertices, fraction=0.2, seed=0)
    frames = bent_frames(small_rig, 3, seed=1)
    fitter = CageFitter.solve(small_rig, s, weight=0.1, options=PAPER)
    free = np.setdiff1d(np.arange(frames.shape[1]), s)
    error = np.linalg.norm(deform(small_rig.weights, fitter.fit(frames[:, s])) - frames,
                           axis=2)[:, free]
    assert heldout_rms(fitter, small_rig.weights, s, frames) == pytest.approx(
        np.sqrt(np.mean(error ** 2)), rel=1e-12)


def test_heldout_choice_is_the_best_weight_on_the_unseen_vertices(small_rig):
    s = select_constraints(small_rig.template_vertices, fraction=0.2, seed=0)
    frames = bent_frames(small_rig, 4, seed=2)
    fitter, weight, scores = choose_weight(small_rig, s, frames[:, s], options=PAPER,
                                           candidates=CANDIDATES, frames=frames)
    free = np.setdiff1d(np.arange(frames.shape[1]), s)
    truth = []
    for w in CANDIDATES:
        f = CageFitter.solve(small_rig, s, weight=w, options=PAPER)
        e = np.linalg.norm(deform(small_rig.weights, f.fit(frames[:, s])) - frames, axis=2)
        truth.append(np.sqrt(np.mean(e[:, free] ** 2)))
    np.testing.assert_allclose(scores, truth, rtol=1e-12)
    assert weight == CANDIDATES[int(np.argmin(truth))]
    assert fitter.weight_effective == CageFitter.solve(small_rig, s, weight=weight).weight_effective
    # Leave-one-out, from the constraints alone, scores differently.
    _, _, loo = choose_weight(small_rig, s, frames[:, s], options=PAPER, candidates=CANDIDATES)
    assert loo[0] == pytest.approx(loo_rms(CageFitter.solve(small_rig, s, weight=CANDIDATES[0],
                                                            options=PAPER), frames[:, s]))
    assert not np.allclose(loo, scores)


def test_heldout_choice_checks_its_frames(small_rig):
    s = select_constraints(small_rig.template_vertices, fraction=0.2, seed=0)
    frames = bent_frames(small_rig, 2, seed=3)
    with pytest.raises(ValueError, match=r"frames must be \(2, "):
        choose_weight(small_rig, s, frames[:, s], frames=frames[:1])
    everything = np.arange(frames.shape[1])
    with pytest.raises(ValueError, match="unconstrained vertex"):
        choose_weight(small_rig, everything, frames, frames=frames)
