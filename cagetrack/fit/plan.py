"""The plan of a fit: the constrained vertices S and the precomputed fit of eq. 3, chosen
as the workflow's ``fit`` settings say (the plan_fit stage, and the accuracy curve at
every share of constraints it measures)."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from cagetrack.fit.constraints import PER_CAGE_VERTEX, select_constraints
from cagetrack.fit.placement import adaptive_constraints
from cagetrack.fit.solver import CageFitter, FitOptions
from cagetrack.fit.weight import CANDIDATES, choose_weight


def least_constraints(rig) -> int:
    """The fewest constraints a plan takes by default: ``PER_CAGE_VERTEX`` per cage vertex,
    so a large cage is not left to the prior between the constraints."""
    return PER_CAGE_VERTEX * rig.cage_vertices.shape[0]


def plan_fit(rig, *, fraction: float, strategy: str, seed: int, weight,
             options: FitOptions = FitOptions(), calibration: np.ndarray | None = None,
             calibration_frames: Sequence[int] = (), constraints: np.ndarray | None = None,
             minimum: int | None = None) -> tuple[CageFitter, np.ndarray, dict]:
    """The constraints, the Laplacian weight and the fitter, as plan_fit chooses them.

    Parameters
    ----------
    rig : cagetrack.rig.Rig
    fraction : float, keyword-only
        Share of the template's vertices to constrain, in (0, 1].
    strategy : {"random", "even", "adaptive"}, keyword-only
        How they are chosen (:func:`cagetrack.fit.constraints.select_constraints`,
        :func:`cagetrack.fit.placement.adaptive_constraints`).
    seed : int, keyword-only
        Seed of the choice.
    weight : float or "auto", keyword-only
        Scale-free Laplacian weight, >= 0, or ``"auto"``: chosen on ``calibration`` by
        :func:`cagetrack.fit.weight.choose_weight` (on the unconstrained vertices, or by
        leave-one-out when every vertex is constrained).
    options : FitOptions, keyword-only
    calibration : (C, m, 3) float array, scene units, keyword-only
        Whole calibration frames; needed by ``weight="auto"`` and ``strategy="adaptive"``.
    calibration_frames : sequence of int, keyword-only
        Their frame numbers, recorded in the parameters.
    constraints : (s,) int array, keyword-only, optional
        An explicit list of constrained vertices: ``fraction`` and ``strategy`` are not
        used (the strategy recorded is ``"explicit"``).
    minimum : int, keyword-only, optional
        Least number of constraints; default :func:`least_constraints`.

    Returns
    -------
    fitter : CageFitter
    constraints : (s,) int64, sorted
    parameters : dict
        ``constraint_fraction`` (s / m), ``constraints`` (s), ``seed``, ``strategy``,
        ``laplacian_weight`` (the value used), ``weight_choice`` (fixed, heldout or loo)
        and, when chosen, ``weight_search`` (``calibration_frames``, ``candidates`` and
        every candidate's ``heldout_rms`` or ``loo_rms``), as ``schemas/fit_solver.yaml``
        stores them.

    Raises
    ------
    ValueError
        If ``calibration`` is missing where it is needed or not (C, m, 3).
    """
    m = rig.weights.shape[0]
    adaptive = strategy == "adaptive" and constraints is None
    if (weight == "auto" or adaptive) and calibration is None:
        raise ValueError("laplacian weight auto and the adaptive strategy need calibration "
                         "frames")
    whole = None if calibration is None else np.asarray(calibration, dtype=np.float64)
    if whole is not None and (whole.ndim != 3 or whole.shape[1:] != (m, 3)):
        raise ValueError(f"calibration must be (C, {m}, 3), got {whole.shape}")
    minimum = least_constraints(rig) if minimum is None else minimum
    if constraints is not None:
        chosen, strategy = np.sort(np.asarray(constraints, dtype=np.int64)), "explicit"
    elif adaptive:
        chosen = adaptive_constraints(rig, whole, fraction=fraction, seed=seed,
                                      minimum=minimum,
                                      weight=None if weight == "auto" else weight,
                                      options=options)
    else:
        chosen = select_constraints(rig.template_vertices, fraction=fraction, seed=seed,
                                    strategy=strategy, minimum=minimum)
    params = {"constraint_fraction": chosen.size / m, "constraints": int(chosen.size),
              "seed": seed, "strategy": strategy}
    if weight != "auto":
        fitter = CageFitter.solve(rig, chosen, weight=weight, options=options)
        return fitter, chosen, {**params, "laplacian_weight": weight, "weight_choice": "fixed"}
    # The frames are whole meshes: score each weight on the vertices the fit does not see
    # (leave-one-out favours smoothing); leave-one-out only when all are constrained.
    choice = "heldout" if chosen.size < m else "loo"
    fitter, weight, scores = choose_weight(rig, chosen, whole[:, chosen], options=options,
                                           frames=whole if choice == "heldout" else None)
    return fitter, chosen, {
        **params, "laplacian_weight": weight, "weight_choice": choice,
        "weight_search": {"calibration_frames": [int(f) for f in calibration_frames],
                          "candidates": list(CANDIDATES), f"{choice}_rms": scores}}
