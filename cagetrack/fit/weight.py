"""Automatic choice of the Laplacian weight by leave-one-out cross-validation.

Only the constrained vertices are observed, so the weight is judged by how well the
fit predicts each constraint when that constraint is left out. For the linear fit
``c = D delta + P v_S`` the leave-one-out residual is exact without refitting:
``r_i / (1 - A_ii)``, with ``A = H_S P`` the hat matrix (the PRESS statistic), so a
weight costs one QR and one fit of the calibration frames. With rotation-aware
coordinates or a robust loss the formula is applied to the refined fit, with the
rotations and robust weights held fixed (first order). On crane the choice lands within
1 % of the RMS error of the best weight in hindsight at 5 % constraints and within 4 %
at 1 %, while the chosen weight moves from 1 (1 % constraints) to 0.003 (all vertices).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from cagetrack.coords.deform import frames_product
from cagetrack.fit.solver import CageFitter, FitOptions

# Quarter decades from 1e-3 to 10: the optimum's basin is wide, a finer grid changes the
# error by less than 0.5 %.
CANDIDATES = tuple(float(w) for w in 10.0 ** (np.arange(-12, 5) / 4))


def loo_rms(fitter: CageFitter, targets: np.ndarray) -> float:
    """RMS length of the constraints' leave-one-out residuals, scene units.

    Parameters
    ----------
    fitter : CageFitter
    targets : (F, s, 3) float array, scene units
        Constraint positions of some frames.
    """
    v = np.asarray(targets, dtype=np.float64)
    residual = v - frames_product(fitter.weights_s, fitter.fit(v))
    loo = np.linalg.norm(residual, axis=2) / (1.0 - fitter.leverages())
    return float(np.sqrt(np.mean(np.square(loo))))


def choose_weight(rig, constraints: np.ndarray, targets: np.ndarray, *,
                  options: FitOptions = FitOptions(),
                  candidates: Sequence[float] = CANDIDATES) -> tuple[CageFitter, float, list]:
    """The candidate weight with the smallest leave-one-out error, and its fitter.

    Parameters
    ----------
    rig : cagetrack.rig.Rig
    constraints : (s,) int array
    targets : (F, s, 3) float array, scene units
        Constraint positions of calibration frames (:func:`cagetrack.capture.frames.evenly_spaced`).
    options : FitOptions, keyword-only
    candidates : sequence of float, keyword-only
        Scale-free weights to try, each > 0.

    Returns
    -------
    fitter : CageFitter
        Solved with the chosen weight.
    weight : float
        The chosen scale-free weight.
    scores : list of float
        Leave-one-out RMS (scene units) of every candidate, in order; ``inf`` for a
        weight too small to determine the cage.
    """
    v = np.asarray(targets, dtype=np.float64)
    if v.ndim != 3 or v.shape[1:] != (np.size(constraints), 3):
        raise ValueError(f"targets must be (F, {np.size(constraints)}, 3), got {v.shape}")
    if len(candidates) == 0 or min(candidates) <= 0:
        raise ValueError(f"candidates must be positive weights, got {list(candidates)}")
    best, scores = None, []
    for w in candidates:
        try:
            fitter = CageFitter.solve(rig, constraints, weight=w, options=options)
        except ValueError:       # too weak to determine the cage with these constraints
            scores.append(float("inf"))
            continue
        scores.append(loo_rms(fitter, v))
        if scores[-1] == min(scores):
            best = (fitter, float(w))
    if best is None:
        raise ValueError(f"no candidate weight determines the cage with {np.size(constraints)} "
                         "constraints")
    return best[0], best[1], scores
