"""Local rotations of a deformed cage, for rotation-aware differential coordinates.

The paper's eq. 3 pulls every cage vertex's differential coordinate ``L c`` toward its
rest value ``delta``, which resists rotation: a limb that turns keeps its rest-pose
``delta`` and the fit flattens it, losing volume. Rotating each ``delta_k`` by the
rotation of vertex k's one-ring, estimated from the current fit, removes that bias.

Everything runs on "rows" layouts, (9, N) for N 3 × 3 matrices, so that each arithmetic
operation covers a long contiguous row, and the fitter hands over its cages frames-last,
(n, 3, F): then the covariances of all one-rings of all frames are one sparse product and
the rotated vectors come out in the layout of the fit's next matrix product.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp

from cagetrack.geom.mesh import unique_edges

# Columns per pass of the closed-form nearest rotation, and one-rings per frame chunk of
# the rotation: a pass's twenty-odd row temporaries then stay in the L2 cache.
_BLOCK = 4000
# Newton's iteration for the largest root of the quartic converges quadratically from
# above: once a step is below 1e-12 relative the root is exact to rounding; a handful of
# steps suffice. Roots left unconverged by the cap (near-double ones, of matrices the
# separation test sends to the SVD anyway) go there.
_ROOT_TOL = 1e-12
_MAX_NEWTON = 30
# Below this value of (s1 + s2)(s2 + s3)(s1 + s3) / (s1 + s2 + s3)³, s the signed singular
# values, the closed form's error, about 1e-16 / value², would pass 1e-12: near-singular
# or near-ambiguous reflected matrices go to the SVD.
_MIN_SEPARATION = 1e-2


def nearest_rotations(matrices: np.ndarray) -> np.ndarray:
    """The rotation closest to each 3 × 3 matrix A (Frobenius norm): argmax tr(Rᵀ A).

    Parameters
    ----------
    matrices : (..., 3, 3) float array

    Returns
    -------
    (..., 3, 3) float64, orthogonal with determinant +1.
    """
    a = np.asarray(matrices, dtype=np.float64)
    if a.ndim < 2 or a.shape[-2:] != (3, 3):
        raise ValueError(f"matrices must be (..., 3, 3), got {a.shape}")
    rows = np.ascontiguousarray(a.reshape(-1, 9).T)
    return _nearest_rotation_rows(rows).T.reshape(a.shape)


def _nearest_rotation_rows(x: np.ndarray) -> np.ndarray:
    """:func:`nearest_rotations` on (9, N) row-major entries, returning (9, N)."""
    if x.shape[1] <= _BLOCK:
        return _nearest_rotation_block(x)
    out = np.empty_like(x)
    for start in range(0, x.shape[1], _BLOCK):
        block = slice(start, start + _BLOCK)
        out[:, block] = _nearest_rotation_block(x[:, block])
    return out


def _nearest_rotation_block(x: np.ndarray) -> np.ndarray:
    """Closed-form nearest rotations of (9, B) row-major entries, returning (9, B).

    With A = U diag(s) Vᵀ, U and V rotations and s the singular values with s3 carrying
    the sign of det A, the answer is R = U Vᵀ = A (AᵀA)^(-1/2). Cayley-Hamilton on
    (AᵀA)^(1/2), whose invariants are i1 = s1 + s2 + s3, i2 = s1 s2 + s2 s3 + s3 s1 and
    det A, turns this into

        R = (A ((i1² + p) / 2 · I - AᵀA) + i1 cof(A)) / (i1 i2 - det A),

    p = |A|², i2 = (i1² - p) / 2. i1 is the largest eigenvalue of Horn's quaternion
    matrix, so the largest root of λ⁴ - 2 p λ² - 8 det(A) λ + p² - 4 |cof A|², found by
    Newton's method from the upper bound sqrt(p + 2 sqrt(3) |cof A|) (Cauchy-Schwarz on
    i2). It is as accurate as the SVD (to about 1e-14) at a fraction of its cost. The
    denominator is (s1 + s2)(s2 + s3)(s1 + s3): where
    it is small against i1³ (``_MIN_SEPARATION``), or A has rank <= 1, the SVD answers,
    with the smallest singular direction flipped for reflections.
    """
    cof = _cofactors(x)
    det = x[0] * cof[0] + x[1] * cof[1] + x[2] * cof[2]
    p = np.einsum("ij,ij->j", x, x)
    q = np.einsum("ij,ij->j", cof, cof)
    # Rank <= 1 (q = 0, zero matrices included): no unique answer and 0 / 0 in Newton's
    # steps, which would run to the cap; iterate on the identity's invariants instead.
    flat = q <= 1e-24 * p * p
    if flat.any():
        p[flat], q[flat], det[flat] = 3.0, 3.0, 1.0
    c0, d8 = p * p - 4.0 * q, 8.0 * det
    root = np.sqrt(p + 2.0 * np.sqrt(3.0 * q))
    for _ in range(_MAX_NEWTON):
        sq = root * root
        step = ((sq - 2.0 * p) * sq - d8 * root + c0) / (4.0 * root * (sq - p) - d8)
        root -= step
        if np.abs(step / root).max() <= _ROOT_TOL:
            break
    i2 = 0.5 * (root * root - p)
    inv = 1.0 / (root * i2 - det)
    ok = ~flat & (np.abs(step) <= _ROOT_TOL * root) & (inv > 0) & (
        inv * root ** 3 < 1.0 / _MIN_SEPARATION)
    # A ((i1² + p) / 2 · I - AᵀA) / denominator: scale the symmetric 3 × 3 factor, not A.
    a = x.reshape(3, 3, -1)
    gram = np.einsum("kin,kjn->ijn", a, a)
    gram *= -inv
    gram[[0, 1, 2], [0, 1, 2]] += 0.5 * (root * root + p) * inv
    out = np.einsum("ikn,kjn->ijn", a, gram).reshape(x.shape)
    out += cof * (root * inv)
    if not ok.all():
        bad = np.flatnonzero(~ok)
        u, _, vt = np.linalg.svd(x[:, bad].T.reshape(-1, 3, 3))
        u[:, :, 2] *= np.sign(np.linalg.det(u @ vt))[:, None]
        out[:, bad] = (u @ vt).reshape(-1, 9).T
    return out


def _cofactors(x: np.ndarray) -> np.ndarray:
    """Cofactor matrices of 3 × 3 matrices stored as (9, N) row-major entries."""
    x0, x1, x2, x3, x4, x5, x6, x7, x8 = x
    return np.stack([x4 * x8 - x5 * x7, x5 * x6 - x3 * x8, x3 * x7 - x4 * x6,
                     x7 * x2 - x8 * x1, x8 * x0 - x6 * x2, x6 * x1 - x7 * x0,
                     x1 * x5 - x2 * x4, x2 * x3 - x0 * x5, x0 * x4 - x1 * x3])


class OneRings:
    """Rotation of every cage vertex's one-ring between the rest cage and deformed cages.

    Vertex k's rotation is the one best aligning its rest edges ``r_j - r_k`` and its
    vertex normal (scaled to the mean edge length, so that a flat one-ring still fixes a
    rotation) with the deformed ones. Every edge weighs the same: the cotangent weights
    of a coarse cage can be negative and would flip the estimate.

    Parameters
    ----------
    rest : (n, 3) float array, scene units
        The rest cage.
    faces : (k, 3) int array
        Cage triangles, outward.
    """

    def __init__(self, rest: np.ndarray, faces: np.ndarray):
        self.rest = np.asarray(rest, dtype=np.float64)
        self.faces = np.asarray(faces, dtype=np.int64)
        if self.rest.ndim != 2 or self.rest.shape[1] != 3:
            raise ValueError(f"rest must be (n, 3), got {self.rest.shape}")
        if self.faces.ndim != 2 or self.faces.shape[1] != 3:
            raise ValueError(f"faces must be (k, 3), got {self.faces.shape}")
        n, k = self.rest.shape[0], self.faces.shape[0]
        self.edges = unique_edges(self.faces)
        e = self.edges.shape[0]
        # Unsigned incidences of edges and faces: vertex k sums over its edges and faces.
        edge_sum = sp.csr_matrix((np.ones(2 * e), (self.edges.T.ravel(),
                                  np.tile(np.arange(e), 2))), shape=(n, e))
        self._face_sum = sp.csr_matrix((np.ones(3 * k), (self.faces.T.ravel(),
                                        np.tile(np.arange(k), 3))), shape=(n, k))
        # The two edge vectors b - a and c - a of every face, rows (edge, face).
        self._face_edges = sp.csr_matrix(
            (np.tile([1.0, -1.0], 2 * k), (np.repeat(np.arange(2 * k), 2), np.concatenate(
                [self.faces[:, [1, 0]], self.faces[:, [2, 0]]]).ravel())), shape=(2 * k, n))
        adjacency = (edge_sum @ edge_sum.T).tocoo()
        degree = adjacency.diagonal()
        off = adjacency.row != adjacency.col
        near, far = adjacency.row[off], adjacency.col[off]
        # The edge part of vertex k's covariance, sum_j (c_j - c_k)[a] (r_j - r_k)[b] =
        # sum_j W_b[k, j] c_j[a] with W_b = adjacency ∘ (r_j - r_k)[b] - diag(sum_j (r_j -
        # r_k)[b]), is linear in the cage: one sparse (9n × 3n) operator from a frames-last
        # cage (rows j, a) to the covariances' rows ((a, b), k).
        sums = np.zeros((n, 3))
        np.add.at(sums, near, self.rest[far] - self.rest[near])
        rows, cols, vals = [], [], []
        for a in range(3):
            for b in range(3):
                rows += [(3 * a + b) * n + near, (3 * a + b) * n + np.arange(n)]
                cols += [3 * far + a, 3 * np.arange(n) + a]
                vals += [self.rest[far, b] - self.rest[near, b], -sums[:, b]]
        self._covariance_operator = sp.csr_matrix(
            (np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))),
            shape=(9 * n, 3 * n))
        rest_edges = self.rest[self.edges[:, 1]] - self.rest[self.edges[:, 0]]
        mean_edge = edge_sum @ np.linalg.norm(rest_edges, axis=1)
        self._normal_length = (mean_edge / np.maximum(degree, 1))[:, None]
        self._rest_normals = self._normals(self.rest[:, :, None])[:, :, 0]

    def _normals(self, cages: np.ndarray) -> np.ndarray:
        """Vertex normals of frames-last cages (n, 3, F), scaled to the rest one-ring's
        mean edge length, (n, 3, F)."""
        n, _, f = cages.shape
        k = self.faces.shape[0]
        u, v = (self._face_edges @ cages.reshape(n, 3 * f)).reshape(2, k, 3, f)
        face_n = np.empty((k, 3, f))
        for i in range(3):
            j, m = (i + 1) % 3, (i + 2) % 3
            np.multiply(u[:, j], v[:, m], out=face_n[:, i])
            face_n[:, i] -= u[:, m] * v[:, j]
        vert_n = (self._face_sum @ face_n.reshape(k, 3 * f)).reshape(n, 3, f)
        norm = np.sqrt(np.einsum("naf,naf->nf", vert_n, vert_n))
        return vert_n * (self._normal_length / np.maximum(norm, np.finfo(float).tiny))[:, None]

    def _covariances(self, cages: np.ndarray) -> np.ndarray:
        """Deformed-times-rest covariance of every one-ring of frames-last cages (n, 3, F),
        (9, n·F) rows, vertex-major."""
        n, f = self.rest.shape[0], cages.shape[2]
        cov = (self._covariance_operator @ cages.reshape(3 * n, f)).reshape(3, 3, n, f)
        cov += (self._normals(cages).transpose(1, 0, 2)[:, None]
                * self._rest_normals.T[None, :, :, None])
        return cov.reshape(9, n * f)

    def _frames_last(self, cages: np.ndarray) -> np.ndarray:
        """(F, n, 3) cages as a contiguous frames-last (n, 3, F) float64 array."""
        c = np.asarray(cages, dtype=np.float64)
        if c.ndim != 3 or c.shape[1:] != self.rest.shape:
            raise ValueError(f"cages must be (F, {self.rest.shape[0]}, 3), got {c.shape}")
        return np.ascontiguousarray(c.transpose(1, 2, 0))

    def rotations(self, cages: np.ndarray) -> np.ndarray:
        """Per-vertex rotations from the rest cage to each deformed cage.

        Parameters
        ----------
        cages : (F, n, 3) float array, scene units

        Returns
        -------
        (F, n, 3, 3) float64 rotations R with ``R @ rest_edge ≈ deformed_edge``.
        """
        c = self._frames_last(cages)
        rows = _nearest_rotation_rows(self._covariances(c))
        return rows.reshape(3, 3, *c.shape[::2]).transpose(3, 2, 0, 1)

    def rotate(self, vectors: np.ndarray, cages: np.ndarray) -> np.ndarray:
        """Per-vertex vectors rotated by each deformed cage's one-ring rotations.

        Same as ``rotations(cages) @ vectors[k]`` per vertex k.

        Parameters
        ----------
        vectors : (n, 3) float array
            E.g. the rest differential coordinates.
        cages : (F, n, 3) float array, scene units

        Returns
        -------
        (F, n, 3) float64.
        """
        return self.rotate_frames_last(vectors, self._frames_last(cages)).transpose(2, 0, 1)

    def rotate_frames_last(self, vectors: np.ndarray, cages: np.ndarray) -> np.ndarray:
        """:meth:`rotate` on frames-last cages, the fitter's layout.

        Parameters
        ----------
        vectors : (n, 3) float array
        cages : (n, 3, F) float64 C-contiguous array, scene units

        Returns
        -------
        (n, 3, F) float64: vertex k's vector rotated by its rotation in each frame.
        """
        vec = np.asarray(vectors, dtype=np.float64)
        if vec.shape != self.rest.shape:
            raise ValueError(f"vectors must be {self.rest.shape}, got {vec.shape}")
        if cages.ndim != 3 or cages.shape[:2] != self.rest.shape:
            raise ValueError(f"cages must be ({self.rest.shape[0]}, 3, F), got {cages.shape}")
        n, _, f = cages.shape
        out = np.empty(cages.shape)
        # Frame chunks of about _BLOCK one-rings: a chunk's covariances, rotations and
        # products stay in cache.
        step = max(1, _BLOCK // n)
        for start in range(0, f, step):
            frames = slice(start, start + step)
            chunk = np.ascontiguousarray(cages[:, :, frames])
            r = _nearest_rotation_rows(self._covariances(chunk))
            r = r.reshape(3, 3, n, -1)
            for i in range(3):
                out[:, i, frames] = (r[i, 0] * vec[:, :1] + r[i, 1] * vec[:, 1:2]
                                     + r[i, 2] * vec[:, 2:])
        return out
