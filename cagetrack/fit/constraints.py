"""Choice of the constrained template vertices S (the paper's sparse positional constraints).

Two strategies and explicit lists:

- ``"random"``: uniformly at random, the paper's choice (its Fig. 5 and 7).
- ``"even"``: farthest-point sampling of the template, so the constraints cover the
  surface evenly. Random constraints cluster and leave holes, which the fit must bridge
  with the Laplacian term; even coverage comes closer to the all-vertex optimum and
  varies less between seeds.
- an explicit index list from a file (:func:`read_constraint_list`).

The ``"adaptive"`` strategy, which also needs the fit and calibration frames, is in
:mod:`cagetrack.fit.placement`.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from cagetrack.errors import InputError
from cagetrack.geom.kdtree import KDTree

STRATEGIES = ("random", "even")


# A cage larger than its constraints can pin down leaves vertices to the prior alone: at
# least this many constrained template vertices per cage vertex (9 equations per 3
# unknowns). At the paper's 141-vertex cage and 10k vertices 5 % is more (500 > 423).
PER_CAGE_VERTEX = 3


def constraint_count(m: int, fraction: float, minimum: int = 1) -> int:
    """Number of constraints for ``fraction`` of ``m`` vertices: ``round(fraction * m)``,
    at least ``minimum`` (and 1), at most ``m``.

    Raises
    ------
    ValueError
        If ``fraction`` is not in (0, 1] or ``m`` < 1.
    """
    if m < 1:
        raise ValueError(f"m must be >= 1, got {m}")
    if not 0.0 < fraction <= 1.0:
        raise ValueError(f"fraction must be in (0, 1], got {fraction}")
    return min(m, max(1, minimum, int(round(fraction * m))))


def select_constraints(vertices: np.ndarray, *, fraction: float, seed: int,
                       strategy: str = "even", minimum: int = 1) -> np.ndarray:
    """Indices of the template vertices constrained in every frame.

    Parameters
    ----------
    vertices : (m, 3) float array, scene units
        The template.
    fraction : float, keyword-only
        Share of vertices to constrain, in (0, 1]; 1 constrains all. At least one vertex
        is always chosen.
    seed : int, keyword-only
        Seed of the generator (the random choice, or the first sample of ``"even"``), so a
        run is reproducible.
    strategy : {"even", "random"}, keyword-only
        ``"even"``: farthest-point sampling (every new constraint is the vertex farthest
        from those chosen); ``"random"``: uniformly without replacement.
    minimum : int, keyword-only
        Least number of constraints (e.g. ``PER_CAGE_VERTEX`` times the cage's size).

    Returns
    -------
    (s,) int64, sorted, unique.
    """
    v = np.asarray(vertices, dtype=np.float64)
    if v.ndim != 2 or v.shape[1] != 3:
        raise ValueError(f"vertices must be (m, 3), got {v.shape}")
    if strategy not in STRATEGIES:
        raise ValueError(f"strategy must be one of {STRATEGIES}, got {strategy!r}")
    m = v.shape[0]
    count = constraint_count(m, fraction, minimum)
    if count == m:
        return np.arange(m, dtype=np.int64)
    if strategy == "random":
        rng = np.random.default_rng(seed)
        return np.sort(rng.choice(m, size=count, replace=False)).astype(np.int64)
    return np.sort(even_order(v, count, seed=seed))


def even_order(vertices: np.ndarray, count: int, *, seed: int) -> np.ndarray:
    """``"even"``'s ``count`` vertices (m, 3) in the order chosen, from ``seed``'s first.

    Farthest-point sampling (:func:`farthest_points`) whose first sample is the seed's
    first draw; every prefix of the order is an even sampling too. (count,) int64.
    """
    first = int(np.random.default_rng(seed).integers(len(vertices)))
    return farthest_points(vertices, count, first=first)


def farthest_points(points: np.ndarray, count: int, *, first: int) -> np.ndarray:
    """Greedy farthest-point sampling (Euclidean), starting from ``first``.

    A new sample can only lower the distances of points closer to it than their current
    distance, which is at most the current largest one; so each step updates the points
    in that ball only (a k-d tree query) and the cost falls from ``count * m`` distance
    evaluations to about ``m log m`` plus one ``argmax`` over ``m`` per sample.

    Parameters
    ----------
    points : (m, 3) float array
    count : int
        Number of samples, 1 <= count <= m.
    first : int, keyword-only
        Index of the first sample.

    Returns
    -------
    (count,) int64, in the order chosen.
    """
    p = np.asarray(points, dtype=np.float64)
    if not 1 <= count <= p.shape[0]:
        raise ValueError(f"count must be in 1..{p.shape[0]}, got {count}")
    tree = KDTree(p)
    chosen = np.empty(count, dtype=np.int64)
    dist = np.full(p.shape[0], np.inf)
    j = first
    for k in range(count):
        chosen[k] = j
        near = tree.query_ball_point(p[j], dist[j] if k else np.inf)
        dist[near] = np.minimum(dist[near], np.linalg.norm(p[near] - p[j], axis=1))
        j = int(np.argmax(dist))
    return chosen


def read_constraint_list(path: str | os.PathLike, m: int) -> np.ndarray:
    """An explicit constraint list: a text file of zero-based vertex indices.

    Indices are separated by whitespace or commas; lines starting with ``#`` are comments.

    Parameters
    ----------
    path : str or os.PathLike
    m : int
        Number of template vertices.

    Returns
    -------
    (s,) int64, sorted.

    Raises
    ------
    InputError
        If the file cannot be read, holds something other than integers, is empty, or
        has indices outside ``0..m-1`` or repeated.
    """
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as exc:
        raise InputError(path, f"cannot read constraint list ({exc.strerror or exc})") from None
    words = " ".join(line for line in text.splitlines()
                     if not line.lstrip().startswith("#")).replace(",", " ").split()
    try:
        idx = np.array([int(w) for w in words], dtype=np.int64)
    except ValueError as exc:
        raise InputError(path, f"constraint list must hold integers ({exc})") from None
    if idx.size == 0:
        raise InputError(path, "constraint list is empty")
    if idx.min() < 0 or idx.max() >= m:
        raise InputError(path, f"constraint indices must be in 0..{m - 1}, "
                               f"got {idx.min()}..{idx.max()}")
    idx = np.sort(idx)
    repeated = idx[1:][np.diff(idx) == 0]
    if repeated.size:
        raise InputError(path, f"constraint index {repeated[0]} is listed more than once")
    return idx
