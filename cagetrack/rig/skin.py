"""Skin weights: ``k`` non-negative weights per vertex that replay a cage animation.

A skin (glTF, UsdSkel, Blender's armature, the player page) moves vertex i by
``sum_j w_ij c_j`` over at most ``k`` cage vertices j, where H has a weight for every
cage vertex. :func:`skin_weights` chooses each vertex's ``k`` cage vertices and their
weights, non-negative and summing to one (what a skin can hold), so that they reproduce
``H @ cages[f]`` over the given frames as closely as possible in least squares:

1. the candidates are the ``k + 8`` largest weights of the row of H;
2. backward elimination: the equality-constrained least-squares fit on the candidates,
   then, one at a time, the candidate whose removal raises the residual least is dropped
   and the fit updated exactly (a rank-one downdate of the inverse of its KKT matrix),
   until ``k`` are left;
3. the fit on those ``k`` with the weights kept non-negative (an active-set method), and
   the same fit on the ``k`` largest weights of H: each vertex keeps the better of the
   two.

Every fit is over the frames' cage trajectories, centred on each frame's cage centroid
(sums of weights are one, so nothing depends on where the scene's origin is) and reduced
to the Gram matrix of the cage trajectories, (n, n): a vertex's problem costs k^2, not
its frames. A small ridge (1e-6 of the mean squared distance of the vertex's trajectory
from the cage vertices') pulls the weights towards H's along directions the frames never
move.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp

_RIDGE = 1e-6
_EXTRA = 8          # candidates beyond k per vertex
_CHUNK = 512        # vertices solved at once: their (k, k) systems stay in the cache


def skin_weights(weights: np.ndarray, k: int, cages: np.ndarray | None = None
                 ) -> tuple[np.ndarray, np.ndarray]:
    """At most ``k`` non-negative weights per vertex, fitted to reproduce ``H @ cages``.

    Parameters
    ----------
    weights : (m, n) float
        H, rows summing to one.
    k : int
        Weights kept per vertex, >= 1; ``k >= n`` keeps all n.
    cages : (F, n, 3) float, scene units, or a list of (b, n, 3) blocks, optional
        The cage positions to fit to (the animation's frames and, to keep the rest pose,
        the rest cage); blocks are taken one after the other, as their concatenation
        would be, without making it. None: no fit, the ``k`` largest weights of each
        row, the negative ones set to zero, divided by their sum.

    Returns
    -------
    indices : (m, k') int64
        Cage vertex of each weight, increasing along each row, ``k' = min(k, n)``.
    skin : (m, k') float64
        The weights, >= 0, each row summing to one (some may be zero).

    Raises
    ------
    ValueError
        For a bad shape or ``k``, or a row of H with no positive weight.
    """
    h = np.asarray(weights, dtype=np.float64)
    if h.ndim != 2 or int(k) != k or k < 1:
        raise ValueError(f"weights must be (m, n) and k an integer >= 1, got {h.shape} "
                         f"and k={k!r}")
    m, n = h.shape
    k = min(int(k), n)
    if m and not (h.max(axis=1) > 0).all():
        raise ValueError("a row of H has no positive weight")
    if cages is None:
        top = _largest(h, k)
        return top, _clipped(np.take_along_axis(h, top, axis=1))
    gram = _trajectory_gram(cages if isinstance(cages, list) else [cages], n)
    pool = min(n, k + _EXTRA)
    indices = np.empty((m, k), dtype=np.int64)
    skin = np.empty((m, k))
    for s in range(0, m, _CHUNK):
        rows = slice(s, s + _CHUNK)
        indices[rows], skin[rows] = _fit_rows(h[rows], gram, k, pool)
    return indices, skin


def _trajectory_gram(blocks: list, n: int) -> np.ndarray:
    """The Gram matrix (n, n) of the cage vertices' trajectories over the frames of
    ``blocks``, each frame centred on its centroid; held as one (n, F, 3) array."""
    blocks = [np.asarray(b, dtype=np.float64) for b in blocks]
    for b in blocks:
        if b.ndim != 3 or b.shape[1:] != (n, 3):
            raise ValueError(f"cages must be (F, {n}, 3), got {b.shape}")
    trajectories = np.empty((n, sum(b.shape[0] for b in blocks), 3))
    at = 0
    for block in blocks:
        # A frame's centroid is summed over its vertices alone: the same in any block.
        for s in range(0, block.shape[0], _CHUNK):
            part = block[s:s + _CHUNK]
            centred = part - part.mean(axis=1, keepdims=True)
            trajectories[:, at:at + part.shape[0]] = centred.transpose(1, 0, 2)
            at += part.shape[0]
    trajectories = trajectories.reshape(n, -1)
    return trajectories @ trajectories.T


def skinned_positions(indices: np.ndarray, skin: np.ndarray, cages: np.ndarray
                      ) -> np.ndarray:
    """Vertices moved by a skin: ``sum_j skin[i, j] cages[f, indices[i, j]]``.

    Parameters
    ----------
    indices, skin : (m, k)
        As :func:`skin_weights` returns them.
    cages : (F, n, 3) float, scene units

    Returns
    -------
    (F, m, 3) float64, scene units
    """
    indices = np.asarray(indices)
    m, k = indices.shape
    cages = np.asarray(cages, dtype=np.float64)
    frames, n = cages.shape[:2]
    # One sparse product over every frame at once: 10x faster than gathering the cage
    # vertices one weight at a time.
    w = sp.csr_matrix((np.asarray(skin, dtype=np.float64).ravel(),
                       indices.astype(np.int64).ravel(), np.arange(0, m * k + 1, k)),
                      shape=(m, n))
    by_vertex = cages.transpose(1, 0, 2).reshape(n, 3 * frames)
    return (w @ by_vertex).reshape(m, frames, 3).transpose(1, 0, 2)


def regeneration_error(expected: np.ndarray, got: np.ndarray) -> dict:
    """Distance between two regenerations of the same vertices.

    Parameters
    ----------
    expected, got : (F, m, 3) float, scene units

    Returns
    -------
    dict of float, scene units
        ``rms`` and ``max`` of the per-vertex distance over all frames and vertices.
    """
    error = RegenerationError(*np.shape(got)[:2])
    error.add(expected, got)
    return error.result()


class RegenerationError:
    """:func:`regeneration_error` of F frames of m vertices, given a block of frames at a
    time (in order): the same figures, to the last bit, without holding every frame.

    Parameters
    ----------
    frames, vertices : int
        F and m, the size of the whole.
    """

    def __init__(self, frames: int, vertices: int):
        self._squares = ExactSum(int(frames) * int(vertices))
        self._max = -np.inf

    def add(self, expected: np.ndarray, got: np.ndarray) -> np.ndarray:
        """Add the next frames, (b, m, 3) each; returns their per-vertex distances (b, m)."""
        distances = np.linalg.norm(np.asarray(got, dtype=np.float64) - expected, axis=2)
        self.add_distances(distances)
        return distances

    def add_distances(self, distances: np.ndarray) -> None:
        """Add the next frames' per-vertex distances, (b, m), scene units."""
        if distances.size:
            self._squares.add(distances ** 2)
            self._max = max(self._max, float(distances.max()))

    def result(self) -> dict:
        """``rms`` and ``max``, scene units, once every frame is in (ValueError before)."""
        return {"rms": float(np.sqrt(self._squares.total() / self._squares.n)),
                "max": self._max}


class ExactSum:
    """The sum of ``n`` float64 values given block by block, bit for bit numpy's sum of
    them all at once (``np.sum`` of a contiguous array).

    numpy sums pairwise: a run of more than 128 values is split after half its length
    rounded down to a multiple of 8 and the two sums are added; a shorter run is summed
    in one pass. Runs inside one block are summed by numpy itself (the operations depend
    on the run's length only), a short run across blocks once it is whole, and the sums
    are added up the same tree.

    Parameters
    ----------
    n : int
        How many values, >= 1.
    """

    _RUN = 128

    def __init__(self, n: int):
        if int(n) < 1:
            raise ValueError(f"n must be >= 1, got {n!r}")
        self.n = int(n)
        self._at = 0
        self._sums: dict[tuple[int, int], float] = {}
        self._waiting: dict[tuple[int, int], list[np.ndarray]] = {}

    def add(self, values: np.ndarray) -> None:
        """Add the next values (any shape, C order)."""
        values = np.ascontiguousarray(values, dtype=np.float64).reshape(-1)
        lo, hi = self._at, self._at + values.size
        if hi > self.n:
            raise ValueError(f"more than the {self.n} values announced")
        todo = [(0, self.n)]
        while todo:
            a, b = todo.pop()
            if b <= lo or a >= hi:
                continue
            if lo <= a and b <= hi:
                self._sums[a, b] = float(np.add.reduce(values[a - lo:b - lo]))
            elif b - a <= self._RUN:
                parts = self._waiting.setdefault((a, b), [])
                parts.append(values[max(a, lo) - lo:min(b, hi) - lo].copy())
                if b <= hi:
                    self._sums[a, b] = float(np.add.reduce(np.concatenate(parts)))
                    del self._waiting[a, b]
            else:
                half = self._half(a, b)
                todo += [(a, half), (half, b)]
        self._at = hi

    def total(self) -> float:
        """The sum, once all ``n`` values are in."""
        if self._at != self.n:
            raise ValueError(f"{self._at} of the {self.n} values are in")
        return self._node(0, self.n)

    def _node(self, a: int, b: int) -> float:
        if (a, b) in self._sums:
            return self._sums[a, b]
        half = self._half(a, b)
        return self._node(a, half) + self._node(half, b)

    @staticmethod
    def _half(a: int, b: int) -> int:
        half = (b - a) // 2
        return a + half - half % 8


def _largest(h: np.ndarray, k: int) -> np.ndarray:
    """Column indices of the ``k`` largest entries of each row, increasing."""
    n = h.shape[1]
    if k == n:
        return np.broadcast_to(np.arange(n), h.shape).copy()
    return np.sort(np.argpartition(-h, k - 1, axis=1)[:, :k], axis=1)


def _clipped(w: np.ndarray) -> np.ndarray:
    """Rows with negative entries set to zero, divided by their sum (> 0)."""
    w = np.maximum(w, 0.0)
    return w / w.sum(axis=1, keepdims=True)


def _fit_rows(h, gram, k, pool):
    """:func:`skin_weights` for a block of rows of H: (indices, skin) of the block."""
    cross = h @ gram                                      # a_ij = C_j . x_i
    # Squared distance of vertex i's trajectory from cage vertex j's, summed over frames.
    far = np.diag(gram)[None] - 2.0 * cross + np.einsum("ij,ij->i", cross, h)[:, None]
    ridge = _RIDGE * far.mean(axis=1)
    ridge = np.where(ridge > 0, ridge, 1.0)              # a still cage: any ridge keeps H
    candidates = _largest(h, pool)
    by_weight = np.argsort(-np.take_along_axis(h, candidates, axis=1), axis=1)
    top = np.sort(np.take_along_axis(candidates, by_weight[:, :k], axis=1), axis=1)
    support = np.sort(_backward(h, gram, cross, ridge, candidates, k), axis=1)
    w, cost = _nonnegative_fit(h, gram, cross, ridge, support,
                               _clipped(np.take_along_axis(h, support, axis=1)))
    # Where elimination left other weights than the k largest, fit those too and keep
    # the better.
    other = np.flatnonzero((support != top).any(axis=1))
    if other.size:
        rows, at = h[other], top[other]
        w_top, cost_top = _nonnegative_fit(rows, gram, cross[other], ridge[other], at,
                                           _clipped(np.take_along_axis(rows, at, axis=1)))
        better = cost_top < cost[other]
        support[other[better]], w[other[better]] = at[better], w_top[better]
    return support, w


def _system(h, gram, cross, ridge, support):
    """Q (c, s, s) and p (c, s) of the fit ``min w'Qw - 2p'w`` on each row's support."""
    s, n = support.shape[1], gram.shape[0]
    q = gram.ravel()[support[:, :, None] * n + support[:, None, :]]      # one flat gather
    q += ridge[:, None, None] * np.eye(s)
    p = np.take_along_axis(cross, support, axis=1) + ridge[:, None] * np.take_along_axis(
        h, support, axis=1)
    return q, p


def _backward(h, gram, cross, ridge, candidates, k):
    """Backward elimination from ``candidates`` (c, P) down to ``k`` per row, with the
    sum-to-one constraint alone (signs are settled by the fit that follows).

    With ``Z = Q^-1 - Q^-1 1 1' Q^-1 / (1' Q^-1 1)`` the weights' block of the inverse
    KKT matrix, forcing ``w_j`` to zero raises the residual by ``w_j^2 / Z_jj``, moves
    the fit by ``-w_j Z[:, j] / Z_jj`` and takes ``Z[:, j] Z[j] / Z_jj`` off Z. Z is
    kept as ``Q^-1`` less the rank-one terms taken off so far.
    """
    c, size = candidates.shape
    drops = size - k
    if drops == 0:
        return candidates
    q, p = _system(h, gram, cross, ridge, candidates)
    inverse = np.linalg.inv(q)
    ones = inverse.sum(axis=2)                                   # Q^-1 1, (c, P)
    total = ones.sum(axis=1)                                     # 1' Q^-1 1 > 0
    w = np.einsum("cij,cj->ci", inverse, p)
    w += ones * ((1.0 - w.sum(axis=1)) / total)[:, None]
    terms = np.empty((c, drops + 1, size))                       # Z = Q^-1 - terms' terms
    terms[:, 0] = ones / np.sqrt(total)[:, None]
    diagonal = np.einsum("cii->ci", inverse) - terms[:, 0] ** 2
    rows = np.arange(c)
    alive = np.ones((c, size), dtype=bool)
    for t in range(1, drops + 1):
        cost = np.where(alive, w * w / np.maximum(diagonal, 1e-300), np.inf)
        j = cost.argmin(axis=1)
        column = inverse[rows, j] - np.einsum("ct,ctp->cp", terms[rows, :t, j],
                                              terms[:, :t])
        pivot = np.maximum(column[rows, j], 1e-300)
        w -= (w[rows, j] / pivot)[:, None] * column
        terms[:, t] = column / np.sqrt(pivot)[:, None]
        diagonal -= terms[:, t] ** 2
        alive[rows, j] = False
    order = np.argsort(~alive, axis=1, kind="stable")[:, :k]   # the survivors, in order
    return np.take_along_axis(candidates, order, axis=1)


def _nonnegative_fit(h, gram, cross, ridge, support, start, *, passes: int | None = None):
    """``min w'Qw - 2p'w`` subject to ``w >= 0``, ``sum w = 1`` on each row's support.

    Lawson-Hanson's active set, all rows at once: solve on the free weights; a row whose
    solution has negative weights steps from its feasible point towards it until the
    first one reaches zero, which leaves the free set; a row whose solution is feasible
    frees the fixed weight whose gradient most wants it up, or is done. ``start`` must be
    feasible.

    Returns
    -------
    w : (c, s) float64
    objective : (c,) float64
        ``w'Qw - 2p'w``: each row's residual less a constant of the row.
    """
    q, p = _system(h, gram, cross, ridge, support)
    c, s = support.shape
    w = start.copy()
    free = w > 0
    todo = np.ones(c, dtype=bool)
    eye = np.eye(s)
    for _ in range(passes or 4 * s + 4):
        act = np.flatnonzero(todo)
        if act.size == 0:
            break
        f = free[act]
        kkt = np.zeros((act.size, s + 1, s + 1))
        kkt[:, :s, :s] = np.where(f[:, :, None] & f[:, None, :], q[act], 0.0) \
            + (~f)[:, :, None] * eye
        kkt[:, :s, s] = kkt[:, s, :s] = f
        rhs = np.concatenate([np.where(f, p[act], 0.0), np.ones((act.size, 1))], axis=1)
        sol = np.linalg.solve(kkt, rhs[..., None])[..., 0]
        target, nu = sol[:, :s], sol[:, s]
        negative = f & (target < 0)
        stepping = negative.any(axis=1)
        if stepping.any():
            r, at = np.flatnonzero(stepping), act[stepping]
            old, new = w[at], target[r]
            with np.errstate(divide="ignore", invalid="ignore"):
                ratio = np.where(negative[r], old / (old - new), np.inf)
            alpha = ratio.min(axis=1, keepdims=True)
            moved = np.maximum(old + alpha * (new - old), 0.0)
            hit = negative[r] & (ratio <= alpha * (1.0 + 1e-12))
            moved[hit] = 0.0
            w[at] = moved / moved.sum(axis=1, keepdims=True)
            free[at] = free[at] & ~hit
        ok = np.flatnonzero(~stepping)
        if ok.size:
            at = act[ok]
            w[at] = np.where(free[at], target[ok], 0.0)
            # Stationarity: Qw - p + nu/2 = kappa/2 with kappa >= 0 on the fixed weights.
            grad = np.einsum("cij,cj->ci", q[at], w[at]) - p[at] + 0.5 * nu[ok, None]
            grad = np.where(free[at], np.inf, grad)
            j = grad.argmin(axis=1)
            scale = np.abs(np.einsum("cii->ci", q[at])).max(axis=1)
            wants = grad[np.arange(at.size), j] < -1e-12 * scale
            todo[at[~wants]] = False
            free[at[wants], j[wants]] = True
    return w, np.einsum("ci,cij,cj->c", w, q, w) - 2.0 * np.einsum("ci,ci->c", w, p)
