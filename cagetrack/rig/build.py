"""The rig: harmonic coordinates H of the template in its cage, with the cage Laplacian.

Built once per capture by the ``rig`` stage and read by every fit and regenerate job.
"""

from __future__ import annotations

import numpy as np

from cagetrack import settings
from cagetrack.coords.harmonic import harmonic_weights_on_tets, interpolate_on_tets
from cagetrack.coords.mean_value import mean_value_coordinates
from cagetrack.coords.tetmesh import TetMesh
from cagetrack.geom.laplacian import cotangent_laplacian
from cagetrack.geom.mesh import bbox_diagonal
from cagetrack.rig.store import Rig


def rig_checks(weights: np.ndarray, cage_vertices: np.ndarray,
               template_vertices: np.ndarray) -> dict:
    """Partition of unity, linear precision and positivity of a weight matrix.

    Returns
    -------
    dict with ``max_row_sum_error`` (max |sum_k h_k(i) - 1|), ``linear_precision_error``
    (max |H c - v|, scene units), ``linear_precision_error_pct_diag`` (the same in % of
    the template's bounding-box diagonal) and ``min_weight``.
    """
    lin = float(np.abs(weights @ cage_vertices - template_vertices).max())
    return {
        "max_row_sum_error": float(np.abs(weights.sum(axis=1) - 1.0).max()),
        "linear_precision_error": lin,
        "linear_precision_error_pct_diag": 100.0 * lin / bbox_diagonal(template_vertices),
        "min_weight": float(weights.min()),
    }


COORDINATES = ("harmonic", "mean_value")


def _assemble(weights, cage_vertices, cage_faces, template_vertices, template_faces,
              parameters: dict, checks: dict, tet_weights=None) -> Rig:
    """A Rig from weights: adds the cage Laplacian, its differential coordinates, checks."""
    lap = cotangent_laplacian(cage_vertices, cage_faces)
    return Rig(weights=weights, cage_vertices=cage_vertices, cage_faces=cage_faces,
               template_vertices=template_vertices,
               template_faces=np.asarray(template_faces, dtype=np.int64), laplacian=lap,
               delta=lap @ cage_vertices, parameters=parameters,
               checks={**rig_checks(weights, cage_vertices, template_vertices), **checks},
               tet_weights=tet_weights)


def build_harmonic_rig(mesh: TetMesh, cage_vertices: np.ndarray, cage_faces: np.ndarray,
                       template_vertices: np.ndarray, template_faces: np.ndarray, *,
                       solver: str = settings.block_defaults("rig")["solver"],
                       parameters: dict | None = None) -> Rig:
    """Harmonic coordinates of the template vertices in the cage.

    Parameters
    ----------
    mesh : TetMesh
        The cage interior (from :func:`cagetrack.coords.tetmesh.tetrahedralize_cage`).
    cage_vertices : (n, 3) float array, scene units
    cage_faces : (k, 3) int array
    template_vertices : (m, 3) float array, scene units
    template_faces : (f, 3) int array
    solver : {"superlu", "cholespy"}, keyword-only
    parameters : dict, keyword-only
        Recorded in the rig as how it was made.

    Returns
    -------
    Rig
    """
    cv = np.asarray(cage_vertices, dtype=np.float64)
    cf = np.asarray(cage_faces, dtype=np.int64)
    tv = np.asarray(template_vertices, dtype=np.float64)
    on_tets = harmonic_weights_on_tets(mesh, cf, cv.shape[0], solver=solver)
    weights, outside = interpolate_on_tets(tv, mesh, on_tets)
    at_cage, _ = interpolate_on_tets(cv, mesh, on_tets)
    checks = {
        "cage_interpolation_error": float(np.abs(at_cage - np.eye(cv.shape[0])).max()),
        "template_vertices_outside_tets": int((outside > 1e-9).sum()),
        "tet_vertices": int(mesh.vertices.shape[0]),
        "tets": int(mesh.tets.shape[0]),
        "max_boundary_snap": mesh.max_snap,
    }
    return _assemble(weights, cv, cf, tv, template_faces,
                     {"coordinates": "harmonic", "solver": solver, **(parameters or {})}, checks,
                     tet_weights=on_tets)


def build_mean_value_rig(cage_vertices: np.ndarray, cage_faces: np.ndarray,
                         template_vertices: np.ndarray, template_faces: np.ndarray, *,
                         parameters: dict | None = None) -> Rig:
    """Mean value coordinates of the template vertices in the cage (no tet mesh needed).

    Parameters as for :func:`build_harmonic_rig`, without ``mesh`` and ``solver``.
    """
    cv = np.asarray(cage_vertices, dtype=np.float64)
    cf = np.asarray(cage_faces, dtype=np.int64)
    tv = np.asarray(template_vertices, dtype=np.float64)
    weights = mean_value_coordinates(tv, cv, cf)
    return _assemble(weights, cv, cf, tv, template_faces,
                     {"coordinates": "mean_value", **(parameters or {})}, {})

