"""Point clouds as PLY: positions and optional normals, one ``vertex`` element, no faces.

Per-frame reconstructions (visual hulls, MVS clouds) come as such files. Written binary
little-endian with float32 ``x y z`` and, when there are normals, ``nx ny nz``; read
from any PLY (ASCII or binary, either byte order) with any further vertex properties
(colours, confidences) ignored. A mesh PLY reads too: its faces are skipped.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from cagetrack.errors import InputError
from cagetrack.io.meshio import check_finite
from cagetrack.io.ply import read_ply, vertex_columns, write_ply


def write_points(path: str | os.PathLike, points: np.ndarray,
                 normals: np.ndarray | None = None) -> None:
    """Write a point cloud as binary little-endian PLY, float32, atomically.

    Parameters
    ----------
    path : str or os.PathLike
        ``.ply`` file.
    points : (p, 3) float array, scene units
    normals : (p, 3) float array or None
        Unit normals, written as ``nx ny nz``.
    """
    pts = np.asarray(points, dtype=np.float64)
    if pts.ndim != 2 or pts.shape[1] != 3:
        raise ValueError(f"points must be (p, 3), got {pts.shape}")
    columns = dict(zip("xyz", pts.T))
    if normals is not None:
        nrm = np.asarray(normals, dtype=np.float64)
        if nrm.shape != pts.shape:
            raise ValueError(f"normals must be {pts.shape}, got {nrm.shape}")
        columns.update(zip(("nx", "ny", "nz"), nrm.T))
    write_ply(path, columns)


def read_points(path: str | os.PathLike) -> tuple[np.ndarray, np.ndarray | None]:
    """Read a PLY point cloud.

    Parameters
    ----------
    path : str or os.PathLike

    Returns
    -------
    points : (p, 3) float64, scene units
    normals : (p, 3) float64 or None
        The ``nx ny nz`` properties when the file has all three.

    Raises
    ------
    InputError
        If the file is missing, not a PLY point cloud of a supported format, has no
        points or non-finite coordinates.
    """
    path = Path(path)
    try:
        ply = read_ply(path)
        points = vertex_columns(ply, ("x", "y", "z"))
        try:
            normals = vertex_columns(ply, ("nx", "ny", "nz"))
        except KeyError:
            normals = None
    except OSError as exc:
        raise InputError(path, f"cannot read point cloud ({exc.strerror or exc})") from None
    except (ValueError, IndexError, KeyError, UnicodeDecodeError) as exc:
        raise InputError(path, f"malformed PLY point cloud ({exc})") from None
    if points.shape[0] == 0:
        raise InputError(path, "point cloud has no points")
    check_finite(path, points, "point", "points")
    return points, normals
