"""Nearest neighbours of the tracked samples, found again only where a sample moved.

Within one frame the Gauss-Newton steps move most samples by much less than the data's
spacing, so most samples' nearest data points are those of the previous iteration. A
neighbour kept while its sample moved at most ``tol`` is at most ``2 tol`` further than
the nearest one: with ``tol`` half the data's spacing, the nearest point or one next to
it, whose tangent plane is the same to first order. That holds for plane terms, which
let a sample slide along its plane; a point-to-point term would hold the sample at the
kept point, which then stays kept, so the cloud's matches are found every step and the
rims' kept (:class:`cagetrack.track.terms.FrameTerms`).
"""

from __future__ import annotations

import numpy as np
from cagetrack.geom.kdtree import KDTree


class NearestCache:
    """Nearest points of a fixed k-d tree for a fixed set of slots that move.

    A slot is one query that recurs across iterations (a sample, or a sample seen by one
    camera); the cache keeps each slot's neighbour and the 3-D position of its sample
    when it was found.

    Parameters
    ----------
    tree : cagetrack.geom.kdtree.KDTree
        The data points (any dimension).
    slots : int
        Number of slots.
    tol : float, keyword-only
        A slot keeps its neighbour while its sample moved at most this since it was
        found, scene units, >= 0 (0: every query is made).
    """

    def __init__(self, tree: KDTree, slots: int, *, tol: float = 0.0):
        if not tol >= 0:
            raise ValueError(f"tol must be >= 0, got {tol}")
        self.tree = tree
        self.tol = float(tol)
        self.index = np.full(slots, tree.n, dtype=np.intp)
        self.anchor = np.full((slots, 3), np.inf)

    def query(self, slots: np.ndarray, queries: np.ndarray, positions: np.ndarray
              ) -> np.ndarray:
        """Each slot's neighbour, found again where its sample moved more than ``tol``.

        Parameters
        ----------
        slots : (r,) int array
            Distinct slots.
        queries : (r, d) float64
            Their query points, in the tree's units.
        positions : (r, 3) float64, scene units
            Their samples' positions, what ``tol`` is measured on.

        Returns
        -------
        (r,) intp: indices into the tree's points.
        """
        # np.take: a quarter of the time of fancy indexing for these row gathers.
        moved = positions - np.take(self.anchor, slots, axis=0)
        stale = np.flatnonzero(~(np.einsum("ij,ij->i", moved, moved) <= self.tol ** 2))
        if stale.size:
            fresh = np.take(slots, stale)
            self.index[fresh] = self.tree.query(np.take(queries, stale, axis=0))[1]
            self.anchor[fresh] = np.take(positions, stale, axis=0)
        return np.take(self.index, slots)
