"""Choice of the constrained template vertices S (the paper's sparse positional constraints)."""

from __future__ import annotations

import numpy as np

STRATEGIES = ("random",)


def select_constraints(m: int, *, fraction: float, seed: int,
                       strategy: str = "random") -> np.ndarray:
    """Indices of the template vertices constrained in every frame.

    Parameters
    ----------
    m : int
        Number of template vertices.
    fraction : float, keyword-only
        Share of vertices to constrain, in (0, 1]; 1 constrains all. At least one vertex
        is always chosen.
    seed : int, keyword-only
        Seed of the generator, so a run is reproducible.
    strategy : {"random"}, keyword-only
        ``"random"``: uniformly at random without replacement (the paper's choice).

    Returns
    -------
    (s,) int64, sorted, unique.
    """
    if not 0.0 < fraction <= 1.0:
        raise ValueError(f"fraction must be in (0, 1], got {fraction}")
    if strategy not in STRATEGIES:
        raise ValueError(f"strategy must be one of {STRATEGIES}, got {strategy!r}")
    count = max(1, int(round(fraction * m)))
    if count >= m:
        return np.arange(m, dtype=np.int64)
    rng = np.random.default_rng(seed)
    return np.sort(rng.choice(m, size=count, replace=False)).astype(np.int64)
