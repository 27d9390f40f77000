"""Discrete curvature of a triangle mesh, per vertex."""

from __future__ import annotations

import numpy as np

from cagetrack.geom.laplacian import cotangent_laplacian
from cagetrack.geom.mesh import vertex_normals


def max_principal_curvature(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """The larger principal curvature at every vertex, (m,) float64, 1 / scene units.

    From the discrete mean curvature (the cotangent Laplacian over the barycentric area)
    and the Gaussian curvature (the angle defect over the same area): ``k1 = H +
    sqrt(max(H² - K, 0))``. Positive where the surface bends away from its outward
    normals (a convex part); about ``1 / R`` on a sphere or a cylinder of radius ``R``.
    Noisy at irregular vertices (``H² - K`` amplifies the error of both): aggregate over
    a neighbourhood where it matters.

    Parameters
    ----------
    vertices : (m, 3) float array, scene units
    faces : (f, 3) int array
        Outward-oriented triangles of a closed mesh.
    """
    v = np.asarray(vertices, dtype=np.float64)
    f = np.asarray(faces, dtype=np.int64)
    tri = v[f]
    area = 0.5 * np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1)
    mass = np.bincount(f.ravel(), weights=np.repeat(area / 3.0, 3), minlength=len(v))
    mean = np.einsum("ij,ij->i", cotangent_laplacian(v, f) @ v, vertex_normals(v, f)) \
        / (2.0 * mass)
    angles = np.zeros(len(v))
    for k in range(3):
        a, b = tri[:, (k + 1) % 3] - tri[:, k], tri[:, (k + 2) % 3] - tri[:, k]
        cos = np.einsum("ij,ij->i", a, b) / (np.linalg.norm(a, axis=1) * np.linalg.norm(b, axis=1))
        angles += np.bincount(f[:, k], weights=np.arccos(np.clip(cos, -1.0, 1.0)),
                              minlength=len(v))
    gauss = (2.0 * np.pi - angles) / mass
    return mean + np.sqrt(np.maximum(mean * mean - gauss, 0.0))
