"""The library's one k-d tree: nearest neighbours, pairs and balls of points.

Built on scipy's cKDTree and, for fast nearest-neighbour queries, pykdtree (about twice
as fast on them, and float32 trees for large clouds). The two agree on every distance;
among equidistant neighbours they may pick different ones, so a tree keeps to one of
them for its queries. Each is built on first use.
"""

from __future__ import annotations

import numpy as np
from pykdtree.kdtree import KDTree as _QueryTree
from scipy.spatial import cKDTree


class KDTree:
    """A k-d tree over a fixed set of points.

    Parameters
    ----------
    points : (n, d) float array
        The points, any units; kept as given when float32 or float64, else as float64.
    float32 : bool
        Keep the points (and answer the queries) in float32: half the memory, for large
        point clouds where seven digits are enough. Implies ``fast``.
    fast : bool
        Answer :meth:`query` with pykdtree rather than cKDTree.

    Attributes
    ----------
    points : (n, d) C-contiguous float32 or float64 array
        The tree's points, in their original order (indices refer to this order).
    n : int
        How many points.
    """

    def __init__(self, points: np.ndarray, *, float32: bool = False, fast: bool = False):
        dtype = np.float32 if float32 else np.float64
        self.fast = fast or float32
        self.points = np.ascontiguousarray(points, dtype=dtype)
        if self.points.ndim != 2 or self.points.shape[0] == 0:
            raise ValueError(f"points must be a non-empty (n, d) array, got "
                             f"{self.points.shape}")
        self.n = self.points.shape[0]
        self._query_tree = None
        self._scipy_tree = None

    def _scipy(self) -> cKDTree:
        if self._scipy_tree is None:
            self._scipy_tree = cKDTree(self.points)
        return self._scipy_tree

    def query(self, queries: np.ndarray, k: int = 1, *,
              distance_upper_bound: float = np.inf) -> tuple[np.ndarray, np.ndarray]:
        """The ``k`` nearest tree points of each query point (Euclidean).

        Parameters
        ----------
        queries : (q, d) float array
            Converted to the tree's float type.
        k : int
            Neighbours per query, nearest first.
        distance_upper_bound : float
            Neighbours farther than this are not returned: their distance is ``inf``
            and their index ``n`` (the number of tree points).

        Returns
        -------
        distances : (q,) or (q, k) array
            ``(q,)`` when ``k == 1``; float32 for a float32 tree, else float64.
        indices : (q,) or (q, k) intp array
            Row indices into ``points``.
        """
        q = np.ascontiguousarray(queries, dtype=self.points.dtype)
        if not self.fast:
            dist, index = self._scipy().query(q, k=k, distance_upper_bound=distance_upper_bound)
            return dist, index.astype(np.intp)
        if self._query_tree is None:
            self._query_tree = _QueryTree(self.points)
        dist, index = self._query_tree.query(q, k=k, distance_upper_bound=distance_upper_bound)
        return dist, index.astype(np.intp)

    def query_pairs(self, r: float) -> np.ndarray:
        """Every pair of tree points at most ``r`` apart: (p, 2) intp array, ``i < j``
        in each row, rows in no particular order."""
        return self._scipy().query_pairs(r, output_type="ndarray").astype(np.intp)

    def query_ball_point(self, x: np.ndarray, r: float) -> np.ndarray:
        """The tree points at most ``r`` from the single point ``x`` (d,): intp array
        of their indices, in no particular order."""
        return np.asarray(self._scipy().query_ball_point(x, r=r), dtype=np.intp)

    @property
    def leaf_order(self) -> np.ndarray:
        """A permutation (n,) of the points that lists each leaf's points together:
        points near in the order are near in space (a cache-friendly order)."""
        return self._scipy().indices
