"""Constraints placed where the fit is worst (the ``"adaptive"`` strategy).

Even coverage (:func:`cagetrack.fit.constraints.farthest_points`) spends the constraints
by area, but a cage fits some places much worse than others (where the legs part, say),
and whether an even constraint happens to land there decides the largest error. Here
most constraints cover the template evenly and the rest go, a few at a time, to the
vertices whose held-out error in whole calibration frames is largest, each batch spread
at least the even constraints' covering radius apart (the worst vertices of one round
are neighbours of each other). This lowers the largest error for a slightly higher RMS
(docs/benchmarks.md).
"""

from __future__ import annotations

import numpy as np

from cagetrack.coords.deform import frames_product
from cagetrack.fit import constraints
from cagetrack.fit.constraints import constraint_count, even_order
from cagetrack.fit.solver import CageFitter, FitOptions
from cagetrack.fit.weight import choose_weight
from cagetrack.geom.kdtree import KDTree

# Every strategy the fit offers: select_constraints' and this module's.
STRATEGIES = (*constraints.STRATEGIES, "adaptive")

# The share of the constraints placed by error, and in how many rounds: enough to pin the
# worst places, few enough that the coverage stays even where the fit is already good.
WORST_SHARE = 0.1
ROUNDS = 5


def adaptive_constraints(rig, frames: np.ndarray, *, fraction: float, seed: int,
                         minimum: int = 1, weight: float | None = None,
                         options: FitOptions = FitOptions()) -> np.ndarray:
    """Even constraints, then ``WORST_SHARE`` of them where the held-out error is largest.

    Parameters
    ----------
    rig : cagetrack.rig.store.Rig
    frames : (F, m, 3) float array, scene units
        Whole calibration frames in correspondence with the template.
    fraction, seed, minimum : keyword-only
        As for :func:`cagetrack.fit.constraints.select_constraints`: the count, and the
        first even sample (the same as ``"even"``'s).
    weight : float or None, keyword-only
        Scale-free Laplacian weight of the fits that rank the vertices; None: chosen for
        the even constraints by :func:`cagetrack.fit.weight.choose_weight` (held out).
    options : FitOptions, keyword-only

    Returns
    -------
    (s,) int64, sorted, unique.
    """
    vertices = rig.template_vertices
    v = np.asarray(frames, dtype=np.float64)
    m = vertices.shape[0]
    if v.ndim != 3 or v.shape[1:] != (m, 3):
        raise ValueError(f"frames must be (F, {m}, 3), got {v.shape}")
    count = constraint_count(m, fraction, minimum)
    extra = int(round(WORST_SHARE * count)) if count < m else 0
    chosen = even_order(vertices, count - extra, seed=seed)
    if extra == 0:
        return np.sort(chosen)
    # Farther than this from every constraint no vertex is: new ones closer to each other
    # than that would crowd one place.
    radius = float(KDTree(vertices[chosen]).query(vertices)[0].max())
    if weight is None:
        weight = choose_weight(rig, chosen, v[:, chosen], options=options, frames=v)[1]
    for batch in np.array_split(np.arange(extra), ROUNDS):
        fitter = CageFitter.solve(rig, chosen, weight=weight, options=options)
        error = np.linalg.norm(frames_product(rig.weights, fitter.fit(v[:, chosen])) - v,
                               axis=2).max(axis=0)
        error[chosen] = -np.inf
        chosen = np.concatenate([chosen, _spread(vertices, np.argsort(error)[::-1],
                                                 len(batch), radius)])
    return np.sort(chosen)


def _spread(vertices: np.ndarray, ranked: np.ndarray, count: int, radius: float) -> np.ndarray:
    """``count`` of ``ranked`` (vertex indices, best first): greedily those at least
    ``radius`` (scene units) from the ones taken, then, if too few are, the best others.
    ``vertices`` (m, 3). A loop over a round's few picks and their near neighbours only."""
    picked = []
    for i in ranked:
        if len(picked) == count:
            break
        if all(np.linalg.norm(vertices[i] - vertices[j]) >= radius for j in picked):
            picked.append(int(i))
    rest = ranked[~np.isin(ranked, picked)][:count - len(picked)]
    return np.concatenate([np.asarray(picked, dtype=np.int64), rest.astype(np.int64)])
