"""Cotangent Laplacian of a triangle mesh: the cage smoothness operator of the paper's eq. 3."""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp


def cotangent_laplacian(vertices: np.ndarray, faces: np.ndarray) -> sp.csr_matrix:
    """Symmetric cotangent Laplacian ``L`` (positive semi-definite sign convention).

    ``(L @ x)_i = sum_j w_ij (x_i - x_j)`` with ``w_ij = (cot a_ij + cot b_ij) / 2``, the
    angles opposite edge ij, so ``L @ vertices`` are the differential coordinates
    ``delta`` in the units of ``vertices``. Rows sum to zero, hence ``L`` annihilates
    translations.

    Parameters
    ----------
    vertices : (n, 3) float array
        Positions, scene units.
    faces : (f, 3) int array
        Triangles, zero-based.

    Returns
    -------
    L : (n, n) scipy.sparse.csr_matrix, float64
    """
    v = np.asarray(vertices, dtype=np.float64)
    f = np.asarray(faces, dtype=np.int64)
    if v.ndim != 2 or v.shape[1] != 3:
        raise ValueError(f"vertices must be (n, 3), got {v.shape}")
    if f.ndim != 2 or f.shape[1] != 3:
        raise ValueError(f"faces must be (f, 3), got {f.shape}")
    n = v.shape[0]
    rows, cols, vals = [], [], []
    for k in range(3):  # the corner k, opposite the edge (i, j)
        i, j = f[:, (k + 1) % 3], f[:, (k + 2) % 3]
        a = v[i] - v[f[:, k]]
        b = v[j] - v[f[:, k]]
        cross = np.linalg.norm(np.cross(a, b), axis=1)
        cot = np.einsum("ij,ij->i", a, b) / np.maximum(cross, np.finfo(float).tiny)
        w = 0.5 * cot
        rows += [i, j]
        cols += [j, i]
        vals += [-w, -w]
    off = sp.coo_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))),
                        shape=(n, n)).tocsr()
    return (off - sp.diags(np.asarray(off.sum(axis=1)).ravel())).tocsr()
