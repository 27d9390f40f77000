"""The library's one k-d tree: nearest neighbours, pairs and balls of points.

Nearest-neighbour queries run on pykdtree (about twice as fast as scipy's cKDTree on
them, and with float32 trees for large clouds); pairs, balls and the leaf order on
scipy's cKDTree. Each is built on first use, so a tree used only for queries never
builds the other.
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
        Keep the points (and answer the queries) in float32: half the memory and
        faster queries, for large point clouds where seven digits are enough.

    Attributes
    ----------
    points : (n, d) C-contiguous float32 or float64 array
        The tree's points, in their original order (indices refer to this order).
    """

    def __init__(self, points: np.ndarray, *, float32: bool = False):
        dtype = np.float32 if float32 else np.float64
        self.points = np.ascontiguousarray(points, dtype=dtype)
        if self.points.ndim != 2 or self.points.shape[0] == 0:
            raise ValueError(f"points must be a non-empty (n, d) array, got "
                             f"{self.points.shape}")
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
        distances : (q,) or (q, k) array of the tree's float type
            ``(q,)`` when ``k == 1``.
        indices : (q,) or (q, k) intp array
            Row indices into ``points``.
        """
        if self._query_tree is None:
            self._query_tree = _QueryTree(self.points)
        q = np.ascontiguousarray(queries, dtype=self.points.dtype)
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
