"""Another mesh in the same cage: its coordinates in an existing rig, without a new solve.

Harmonic coordinates are the rig's coordinate functions at the tet mesh's vertices,
linear in each tet (that is how H was made at the template's vertices), so a point
anywhere in the cage gets them by barycentric interpolation in its tet; mean value
coordinates are in closed form. Either way the rebound mesh keeps partition of unity and
linear precision: at the rest cage it is reproduced, and an affine motion of the cage
moves it by that motion.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from cagetrack.coords.harmonic import interpolate_on_tets
from cagetrack.coords.mean_value import mean_value_coordinates
from cagetrack.coords.tetmesh import TetMesh
from cagetrack.geom.distance import signed_distance
from cagetrack.rig.build import rig_checks
from cagetrack.rig.store import Rig


class OutsideCage(ValueError):
    """Points of a mesh to rebind are outside the rig's rest cage."""

    def __init__(self, outside: int, total: int, depth: float):
        super().__init__(f"{outside} of {total} vertices are outside the cage (up to "
                         f"{depth:.4g} scene units); a rebound mesh must lie inside it")
        self.outside, self.total, self.depth = outside, total, depth


def rebind_weights(points: np.ndarray, rig: Rig, tets: TetMesh | None = None) -> np.ndarray:
    """Coordinates of points in a rig's rest cage, made as the rig's H was.

    Parameters
    ----------
    points : (q, 3) float, scene units
        Inside the rest cage (``rig.cage_vertices``).
    rig : Rig
        With ``parameters["coordinates"]`` harmonic (then ``tet_weights``) or mean_value.
    tets : TetMesh, optional
        The tet mesh the harmonic rig was computed on (``cage/tetmesh.h5``).

    Returns
    -------
    (q, n) float64
        Rows summing to one, with ``weights @ rig.cage_vertices == points`` (linear
        precision) up to rounding.

    Raises
    ------
    OutsideCage
        If any point is not strictly inside the cage.
    ValueError
        If a harmonic rig has no tet weights, or ``tets`` is missing or not theirs.
    """
    x = np.asarray(points, dtype=np.float64)
    if x.ndim != 2 or x.shape[1] != 3 or x.shape[0] == 0:
        raise ValueError(f"points must be (q, 3) with q > 0, got {x.shape}")
    signed = signed_distance(x, rig.cage_vertices, rig.cage_faces)[0]
    outside = signed <= 0
    if outside.any():
        raise OutsideCage(int(outside.sum()), x.shape[0], float(-signed.min()))
    coordinates = rig.parameters.get("coordinates", "harmonic")
    if coordinates == "mean_value":
        return mean_value_coordinates(x, rig.cage_vertices, rig.cage_faces)
    if coordinates != "harmonic":
        raise ValueError(f"unknown coordinates {coordinates!r}")
    if rig.tet_weights is None:
        raise ValueError("the harmonic rig has no coordinates at its tet vertices "
                         "(tets/weights; rigs written before they were kept): rebuild it")
    if tets is None or tets.vertices.shape[0] != rig.tet_weights.shape[0]:
        got = "none" if tets is None else f"{tets.vertices.shape[0]} vertices"
        raise ValueError(f"the rig's coordinates are on a tet mesh of "
                         f"{rig.tet_weights.shape[0]} vertices, got {got}")
    return interpolate_on_tets(x, tets, rig.tet_weights)[0]


def rebound_rig(rig: Rig, vertices: np.ndarray, faces: np.ndarray,
                tets: TetMesh | None = None) -> Rig:
    """The rig of another mesh in the same cage (:func:`rebind_weights`).

    Parameters
    ----------
    rig : Rig
    vertices : (q, 3) float, scene units
        The mesh at the rest cage.
    faces : (f, 3) int
    tets : TetMesh, optional
        For a harmonic rig.

    Returns
    -------
    Rig
        The same cage, Laplacian and parameters; the mesh as its template, its
        coordinates as H and their checks (:func:`cagetrack.rig.build.rig_checks`).
    """
    weights = rebind_weights(vertices, rig, tets)
    vertices = np.asarray(vertices, dtype=np.float64)
    return dataclasses.replace(rig, weights=weights, template_vertices=vertices,
                               template_faces=np.asarray(faces, dtype=np.int64),
                               checks=rig_checks(weights, rig.cage_vertices, vertices),
                               tet_weights=None)
