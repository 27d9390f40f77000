"""The tracked surface: a fixed, evenly spread subsample of template vertices whose
positions and normals follow the cage through the rows of H.

Matching every one of the template's vertices against every frame's cloud would cost
tens of milliseconds per iteration; an area-even subsample of one or two thousand
vertices carries the same information at the data's resolution, and its rows of H give
the Jacobian of the data terms directly (positions are linear in the cage).
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp

from cagetrack.geom.mesh import unique_edges, vertex_normals


def farthest_point_subsample(points: np.ndarray, count: int, *, start: int = 0) -> np.ndarray:
    """Indices of ``count`` points spread evenly by greedy farthest-point sampling.

    Parameters
    ----------
    points : (m, 3) float array, scene units
    count : int
        How many to keep (all of them when ``count >= m``).
    start : int, keyword-only
        The first point kept (deterministic).

    Returns
    -------
    (min(count, m),) int64 indices, distinct, in the order chosen: every prefix is
    itself evenly spread.
    """
    p = np.asarray(points, dtype=np.float64)
    count = min(count, p.shape[0])
    chosen = np.empty(count, dtype=np.int64)
    # One coordinate at a time into preallocated buffers: 8x faster than the (m, 3)
    # temporaries of a row-wise norm, on the track stage's start-up of every chunk.
    columns = [np.ascontiguousarray(p[:, k]) for k in range(3)]
    dist, new, step = np.full(len(p), np.inf), np.empty(len(p)), np.empty(len(p))
    for k in range(count):
        at = start if k == 0 else int(np.argmax(dist))
        chosen[k] = at
        new.fill(0.0)
        for c in columns:
            np.subtract(c, c[at], out=step)
            np.multiply(step, step, out=step)
            new += step
        np.minimum(dist, new, out=dist)
    return chosen


class TrackedSurface:
    """The template's mesh driven by a cage, evaluated on a vertex subsample.

    A sample's normal is the cross product of two chords of its one-ring, the longest
    one and the one most across it, chosen on the template: chords are linear in the
    cage (differences of rows of H), so positions and both chords of every sample are
    one (3s × n) matrix product, where the faces' normals around each sample would
    need most of the mesh regenerated.

    Parameters
    ----------
    weights : (m, n) float array
        H of the rig.
    template_vertices : (m, 3) float array, scene units
    template_faces : (f, 3) int array, outward-oriented
    samples : (s,) int array
        Template vertices tracked (see :func:`farthest_point_subsample`).

    Attributes
    ----------
    h : (s, n) float64
        The samples' rows of H.
    """

    def __init__(self, weights: np.ndarray, template_vertices: np.ndarray,
                 template_faces: np.ndarray, samples: np.ndarray):
        h = np.asarray(weights, dtype=np.float64)
        x = np.asarray(template_vertices, dtype=np.float64)
        faces = np.asarray(template_faces, dtype=np.int64)
        self.samples = np.asarray(samples, dtype=np.int64)
        s = self.samples.size
        edges = unique_edges(faces)
        adjacency = sp.csr_matrix((np.ones(2 * len(edges)), (edges.T.ravel(),
                                   edges[:, ::-1].T.ravel())), shape=(x.shape[0],) * 2)
        rows = adjacency[self.samples]
        degree = np.diff(rows.indptr)
        if degree.min() < 2:
            raise ValueError("every tracked sample needs at least two neighbours")
        # Neighbours padded to the largest degree by repeating the first one (a repeated
        # neighbour only adds zero chords).
        width = int(degree.max())
        slot = np.minimum(np.arange(width)[None, :], degree[:, None] - 1)
        ring = rows.indices[rows.indptr[:-1, None] + slot]                # (s, K)
        chord = x[ring][:, :, None] - x[ring][:, None, :]                 # (s, K, K, 3)
        length = np.einsum("skld,skld->skl", chord, chord).reshape(s, -1)
        first = np.argmax(length, axis=1)
        a, b = np.divmod(first, width)
        pick = np.arange(s)
        e1 = x[ring[pick, a]] - x[ring[pick, b]]
        normal0 = vertex_normals(x, faces)[self.samples]
        across = np.einsum("skld,sd->skl", np.cross(e1[:, None, None], chord),
                           normal0).reshape(s, -1)
        second = np.argmax(np.abs(across), axis=1)
        c, d = np.divmod(second, width)
        flip = across[pick, second] < 0           # orient e1 x e2 outward
        c, d = np.where(flip, d, c), np.where(flip, c, d)
        self.h = np.ascontiguousarray(h[self.samples])
        # float32: half the memory traffic of the tracker's most repeated product, and
        # positions to 1e-7 of the scene's size.
        self._stack = np.ascontiguousarray(np.vstack([
            self.h, h[ring[pick, a]] - h[ring[pick, b]], h[ring[pick, c]] - h[ring[pick, d]]]),
            dtype=np.float32)

    def points(self, cage: np.ndarray) -> np.ndarray:
        """Sample positions ``H_s c``, (s, 3) float64, scene units, for a cage (n, 3)."""
        return self.h @ cage

    def evaluate(self, cage: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Sample positions (s, 3), scene units, and unit normals (s, 3) for a cage."""
        s = self.samples.size
        out = (self._stack @ np.asarray(cage, dtype=np.float32)).astype(np.float64)
        n = np.cross(out[s:2 * s], out[2 * s:])
        return out[:s], n / np.maximum(np.linalg.norm(n, axis=1, keepdims=True),
                                       np.finfo(float).tiny)
