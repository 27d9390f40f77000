"""Local rotations of a deformed cage, for rotation-aware differential coordinates.

The paper's eq. 3 pulls every cage vertex's differential coordinate ``L c`` toward its
rest value ``delta``, which resists rotation: a limb that turns keeps its rest-pose
``delta`` and the fit flattens it, losing volume. Rotating each ``delta_k`` by the
rotation of vertex k's one-ring, estimated from the current fit, removes that bias.

Everything runs on "rows" layouts, (9, N) for N 3 × 3 matrices and (3, N) for vectors,
so that each arithmetic operation covers a long contiguous row: for 141 cage vertices
this is two to four times faster than per-matrix LAPACK calls (a batched SVD takes
0.4 ms per frame).
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp

from cagetrack.geometry import unique_edges

# Newton's polar iteration converges quadratically: after a step of size t the error is
# about t², so stopping at t < 1e-7 leaves errors at rounding level. The cap only bounds
# the loop on pathological input.
_NEWTON_TOL = 1e-7
_MAX_NEWTON = 30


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
    """:func:`nearest_rotations` on (9, N) row-major entries, returning (9, N).

    Scaled Newton iteration for the polar factor (Higham), ``X <- (X/g + g X^-T) / 2``
    with ``g`` the cube root of det X, using the closed-form cofactors. Matrices with a
    non-positive determinant (reflections, rank deficiency), whose polar factor is not a
    rotation, get the SVD answer with the smallest singular direction flipped.
    """
    cof = _cofactors(x)
    det = x[0] * cof[0] + x[1] * cof[1] + x[2] * cof[2]
    good = det > 1e-9 * np.einsum("ij,ij->j", x, x) ** 1.5
    out = np.empty_like(x)
    y, cof, det = x[:, good], cof[:, good], det[good]
    for _ in range(_MAX_NEWTON):
        root = np.cbrt(det)
        new = y * (0.5 / root) + cof * (0.5 * root / det)     # cof / det = y^-T
        # The step is only measured once the scaling has settled (root ≈ 1): it costs
        # two full passes, a third of an iteration.
        settled = np.abs(root - 1.0).max(initial=0.0) < _NEWTON_TOL
        y, old = new, y
        if settled and np.abs(y - old).max(initial=0.0) < _NEWTON_TOL:
            break
        cof = _cofactors(y)
        det = y[0] * cof[0] + y[1] * cof[1] + y[2] * cof[2]
    out[:, good] = y
    if not good.all():
        u, _, vt = np.linalg.svd(x[:, ~good].T.reshape(-1, 3, 3))
        u[:, :, 2] *= np.sign(np.linalg.det(u @ vt))[:, None]
        out[:, ~good] = (u @ vt).reshape(-1, 9).T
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
        self._edge_sum = sp.csr_matrix((np.ones(2 * e), (self.edges.T.ravel(),
                                        np.tile(np.arange(e), 2))), shape=(n, e))
        self._face_sum = sp.csr_matrix((np.ones(3 * k), (self.faces.T.ravel(),
                                        np.tile(np.arange(k), 3))), shape=(n, k))
        self._adjacency = (self._edge_sum @ self._edge_sum.T).tocsr()
        degree = self._adjacency.diagonal()
        self._adjacency.setdiag(0)
        self._adjacency.eliminate_zeros()
        self._edge_vectors = self._adjacency @ self.rest - degree[:, None] * self.rest
        rest_edges = self.rest[self.edges[:, 1]] - self.rest[self.edges[:, 0]]
        mean_edge = self._edge_sum @ np.linalg.norm(rest_edges, axis=1)
        self._normal_length = (mean_edge / np.maximum(degree, 1))[:, None, None]
        self._rest_normals = self._normals(self.rest[:, None, :])[:, 0]

    def _normals(self, cages_t: np.ndarray) -> np.ndarray:
        """Vertex normals scaled to the rest one-ring's mean edge length, (n, F, 3).

        ``cages_t`` is (n, F, 3): vertex-major, so every gather below is contiguous.
        """
        a, b, c = (cages_t[self.faces[:, i]] for i in range(3))          # (k, F, 3)
        u, v = b - a, c - a
        face_n = np.stack([u[..., 1] * v[..., 2] - u[..., 2] * v[..., 1],
                           u[..., 2] * v[..., 0] - u[..., 0] * v[..., 2],
                           u[..., 0] * v[..., 1] - u[..., 1] * v[..., 0]], axis=-1)
        vert_n = (self._face_sum @ face_n.reshape(face_n.shape[0], -1)).reshape(
            -1, cages_t.shape[1], 3)
        norm = np.sqrt(np.einsum("nfi,nfi->nf", vert_n, vert_n))[..., None]
        return vert_n * (self._normal_length / np.maximum(norm, np.finfo(float).tiny))

    def _covariances(self, cages: np.ndarray) -> np.ndarray:
        """Deformed-times-rest covariance of every one-ring, (9, n·F) rows, vertex-major."""
        c = np.asarray(cages, dtype=np.float64)
        if c.ndim != 3 or c.shape[1:] != self.rest.shape:
            raise ValueError(f"cages must be (F, {self.rest.shape[0]}, 3), got {c.shape}")
        # sum_j (c_j - c_k)(r_j - r_k)ᵀ = sum_j c_j r_jᵀ - (sum_j c_j) r_kᵀ - c_k e_kᵀ with
        # e_k = sum_j (r_j - r_k): per-vertex outer products and two adjacency products,
        # three times fewer operations than per-edge outer products.
        ct = c.transpose(1, 0, 2)                                          # (n, F, 3) view
        n, f = ct.shape[:2]
        pair = ct[..., :, None] * self.rest[:, None, None, :]             # (n, F, 3, 3)
        cov = (self._adjacency @ pair.reshape(n, -1)).reshape(n, f, 3, 3)
        near = (self._adjacency @ ct.reshape(n, -1)).reshape(n, f, 3)
        cov -= near[..., :, None] * self.rest[:, None, None, :]
        cov -= ct[..., :, None] * self._edge_vectors[:, None, None, :]
        cov += self._normals(ct)[..., :, None] * self._rest_normals[:, None, None, :]
        return np.ascontiguousarray(cov.reshape(-1, 9).T)

    def rotations(self, cages: np.ndarray) -> np.ndarray:
        """Per-vertex rotations from the rest cage to each deformed cage.

        Parameters
        ----------
        cages : (F, n, 3) float array, scene units

        Returns
        -------
        (F, n, 3, 3) float64 rotations R with ``R @ rest_edge ≈ deformed_edge``.
        """
        rows = _nearest_rotation_rows(self._covariances(cages))
        n = self.rest.shape[0]
        return rows.T.reshape(n, -1, 3, 3).transpose(1, 0, 2, 3)

    def rotate(self, vectors: np.ndarray, cages: np.ndarray) -> np.ndarray:
        """Per-vertex vectors rotated by each deformed cage's one-ring rotations.

        Same as ``rotations(cages) @ vectors[k]`` per vertex k, without forming the
        (F, n, 3, 3) array.

        Parameters
        ----------
        vectors : (n, 3) float array
            E.g. the rest differential coordinates.
        cages : (F, n, 3) float array, scene units

        Returns
        -------
        (F, n, 3) float64.
        """
        vec = np.asarray(vectors, dtype=np.float64)
        if vec.shape != self.rest.shape:
            raise ValueError(f"vectors must be {self.rest.shape}, got {vec.shape}")
        r = _nearest_rotation_rows(self._covariances(cages))
        frames = r.shape[1] // vec.shape[0]
        v = np.repeat(vec.T, frames, axis=1)                                # (3, n·F)
        out = np.stack([r[3 * i] * v[0] + r[3 * i + 1] * v[1] + r[3 * i + 2] * v[2]
                        for i in range(3)])
        return out.reshape(3, vec.shape[0], frames).transpose(2, 1, 0)
