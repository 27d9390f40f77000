"""Automatic choice of the Laplacian weight, on calibration frames.

Two scores, the candidate with the smallest wins:

- held out (:func:`heldout_rms`), when the calibration frames are whole meshes (the fit
  mode's captures): the RMS error of the vertices that are not constrained, fitted from
  the constrained ones; the quantity the fit is judged by, on vertices the fit does not see.
- leave-one-out (:func:`loo_rms`), when only the constrained vertices are observed: how
  well the fit predicts each constraint when that constraint is left out. For the linear
  fit ``c = D delta + P v_S`` the leave-one-out residual is exact without refitting:
  ``r_i / (1 - A_ii)``, with ``A = H_S P`` the hat matrix (the PRESS statistic). With
  rotation-aware coordinates or a robust loss the formula is applied to the refined fit,
  with the rotations and robust weights held fixed (first order).

Leaving a constraint out of evenly spread ones opens a hole about twice their spacing, so
leave-one-out judges the fit farther from its data than any unconstrained vertex is and
favours smoothing; the held-out score picks less smoothing and a lower error. The held-out
error is the RMS: where the cage cannot follow the motion (the benchmarks' capsule figure)
less smoothing can lower the RMS and raise the largest error. Either score costs one QR
and one fit of the calibration frames per candidate.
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


def heldout_rms(fitter: CageFitter, weights: np.ndarray, constraints: np.ndarray,
                frames: np.ndarray) -> float:
    """RMS error of the unconstrained vertices of whole frames, fitted from the constrained ones.

    Parameters
    ----------
    fitter : CageFitter
        Solved for ``constraints``.
    weights : (m, n) float array
        H, the rig's coordinates of all template vertices.
    constraints : (s,) int array
        The constrained vertices, s < m.
    frames : (F, m, 3) float array, scene units
        Whole frames in correspondence with the template.

    Returns
    -------
    float, scene units.
    """
    v = np.asarray(frames, dtype=np.float64)
    free = np.ones(v.shape[1], dtype=bool)
    free[constraints] = False
    cages = fitter.fit(v[:, constraints])
    residual = frames_product(np.asarray(weights)[free], cages) - v[:, free]
    return float(np.sqrt(np.mean(np.sum(np.square(residual), axis=2))))


def choose_weight(rig, constraints: np.ndarray, targets: np.ndarray, *,
                  options: FitOptions = FitOptions(),
                  candidates: Sequence[float] = CANDIDATES,
                  frames: np.ndarray | None = None) -> tuple[CageFitter, float, list]:
    """The candidate weight with the smallest calibration error, and its fitter.

    Parameters
    ----------
    rig : cagetrack.rig.Rig
    constraints : (s,) int array
    targets : (F, s, 3) float array, scene units
        Constraint positions of calibration frames (:func:`cagetrack.capture.frames.evenly_spaced`).
    options : FitOptions, keyword-only
    candidates : sequence of float, keyword-only
        Scale-free weights to try, each > 0.
    frames : (F, m, 3) float array, scene units, keyword-only
        The same calibration frames whole (``frames[:, constraints]`` is ``targets``): each
        weight is then scored by :func:`heldout_rms`, else by :func:`loo_rms`. Needs at
        least one unconstrained vertex.

    Returns
    -------
    fitter : CageFitter
        Solved with the chosen weight.
    weight : float
        The chosen scale-free weight.
    scores : list of float
        Held-out or leave-one-out RMS (scene units) of every candidate, in order; ``inf``
        for a weight too small to determine the cage.
    """
    v = np.asarray(targets, dtype=np.float64)
    s = np.size(constraints)
    if v.ndim != 3 or v.shape[1:] != (s, 3):
        raise ValueError(f"targets must be (F, {s}, 3), got {v.shape}")
    if frames is not None:
        m = rig.weights.shape[0]
        if np.shape(frames) != (v.shape[0], m, 3):
            raise ValueError(f"frames must be ({v.shape[0]}, {m}, 3), got {np.shape(frames)}")
        if s >= m:
            raise ValueError("held-out scores need an unconstrained vertex; all are constrained")
    if len(candidates) == 0 or min(candidates) <= 0:
        raise ValueError(f"candidates must be positive weights, got {list(candidates)}")
    best, scores = None, []
    for w in candidates:
        try:
            fitter = CageFitter.solve(rig, constraints, weight=w, options=options)
        except ValueError:       # too weak to determine the cage with these constraints
            scores.append(float("inf"))
            continue
        scores.append(loo_rms(fitter, v) if frames is None
                      else heldout_rms(fitter, rig.weights, constraints, frames))
        if scores[-1] == min(scores):
            best = (fitter, float(w))
    if best is None:
        raise ValueError(f"no candidate weight determines the cage with {s} constraints")
    return best[0], best[1], scores
