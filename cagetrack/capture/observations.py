"""A frame's reconstruction as the tracker sees it: points and, if known, their normals.

A reconstruction is a point cloud (PLY, with or without normals) or a mesh of any
topology (OBJ or PLY with faces), whose vertices stand for points and whose faces give
their normals.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from cagetrack.errors import InputError
from cagetrack.geom.mesh import vertex_normals
from cagetrack.io.meshio import read_mesh
from cagetrack.io.pointcloud import read_points


def read_observation(path: str | os.PathLike) -> tuple[np.ndarray, np.ndarray | None]:
    """Points (p, 3) float64, scene units, and unit normals (p, 3) or None of one frame.

    Raises
    ------
    InputError
        If the file is missing, malformed or of an unknown type.
    """
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix == ".ply":
        points, normals = read_points(path)
        if normals is not None:
            return points, normals
    elif suffix != ".obj":
        raise InputError(path, f"unknown reconstruction format {suffix!r} (expected .ply "
                               "or .obj)")
    vertices, faces = read_mesh(path)
    if faces.size == 0:
        return vertices, None
    return vertices, vertex_normals(vertices, faces)
