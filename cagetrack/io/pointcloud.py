"""Point clouds as PLY: positions and optional normals, one ``vertex`` element, no faces.

Per-frame reconstructions (visual hulls, MVS clouds) come as such files. Written binary
little-endian with float32 ``x y z`` and, when there are normals, ``nx ny nz``; read
from binary little-endian or ASCII PLY with any further vertex properties (colours,
confidences) ignored. A mesh PLY reads too: its faces are skipped.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from cagetrack.errors import InputError
from cagetrack.io.atomic import write_bytes
from cagetrack.io.meshio import PLY_TYPES, check_finite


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
    columns = [pts]
    props = "property float x\nproperty float y\nproperty float z\n"
    if normals is not None:
        nrm = np.asarray(normals, dtype=np.float64)
        if nrm.shape != pts.shape:
            raise ValueError(f"normals must be {pts.shape}, got {nrm.shape}")
        columns.append(nrm)
        props += "property float nx\nproperty float ny\nproperty float nz\n"
    header = (f"ply\nformat binary_little_endian 1.0\nelement vertex {pts.shape[0]}\n"
              f"{props}end_header\n").encode("ascii")
    write_bytes(path, header + np.hstack(columns).astype("<f4").tobytes())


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
        data = path.read_bytes()
    except OSError as exc:
        raise InputError(path, f"cannot read point cloud ({exc.strerror or exc})") from None
    try:
        block, names = _vertex_block(data)
        points = np.stack([block[:, names.index(a)] for a in "xyz"], axis=1)
        normals = (np.stack([block[:, names.index(a)] for a in ("nx", "ny", "nz")], axis=1)
                   if {"nx", "ny", "nz"} <= set(names) else None)
    except (ValueError, IndexError, KeyError, UnicodeDecodeError) as exc:
        raise InputError(path, f"malformed PLY point cloud ({exc})") from None
    if points.shape[0] == 0:
        raise InputError(path, "point cloud has no points")
    check_finite(path, points, "point", "points")
    return points, normals


def _vertex_block(data: bytes) -> tuple[np.ndarray, list[str]]:
    """The ``vertex`` element as a (p, k) float64 array and its k property names."""
    end = data.find(b"end_header")
    if not data.startswith(b"ply") or end < 0:
        raise ValueError("missing 'ply' magic or 'end_header'")
    body = data[data.index(b"\n", end) + 1:]
    fmt, elements = None, []
    for words in (line.split() for line in data[:end].decode("ascii").splitlines()):
        if not words:
            continue
        if words[0] == "format":
            fmt = words[1]
        elif words[0] == "element":
            elements.append((words[1], int(words[2]), []))
        elif words[0] == "property":
            elements[-1][2].append(("list",) if words[1] == "list" else (words[2], words[1]))
    if fmt not in ("ascii", "binary_little_endian"):
        raise ValueError(f"unsupported PLY format {fmt!r}")
    if not elements or elements[0][0] != "vertex":
        raise ValueError("the first element must be 'vertex'")
    _, count, props = elements[0]
    if any(p == ("list",) for p in props):
        raise ValueError("list properties in 'vertex' are not supported")
    names = [p[0] for p in props]
    if fmt == "ascii":
        # Only the vertex lines: faces (if any) follow them.
        lines = body.split(b"\n", count)[:count]
        block = np.array(b" ".join(lines).split(), dtype=np.float64).reshape(count, len(props))
        return block, names
    dtype = np.dtype([(name, "<" + PLY_TYPES[kind]) for name, kind in props])
    raw = np.frombuffer(body, dtype=dtype, count=count)
    return np.stack([raw[name].astype(np.float64) for name in names], axis=1), names
