"""PLY files through plyfile: ASCII and binary, little- and big-endian.

The one PLY reader and writer of the library; meshio (meshes) and pointcloud (point
clouds) build on it. A face element whose rows are all triangles, the usual layout,
is read in one block (plyfile's fixed-length lists); any other is read row by row.
Written files are binary little-endian: float32 vertex properties and, for faces, a
``uchar`` count and three ``int`` indices per triangle.
"""

from __future__ import annotations

import os

import numpy as np
from plyfile import (PlyData, PlyElement, PlyElementParseError, PlyListProperty, PlyParseError,
                     PlyProperty)

from cagetrack.io.atomic import write_bytes

# The names tools give the face element's list of vertex indices.
FACE_LISTS = ("vertex_indices", "vertex_index")
_TRIANGLES = {"face": {name: 3 for name in FACE_LISTS}}


def read_ply(path: str | os.PathLike) -> PlyData:
    """Parse a PLY file.

    Raises
    ------
    OSError
        If the file cannot be read.
    ValueError
        If it is not a PLY file plyfile can parse (the message says where).
    """
    try:
        try:
            return PlyData.read(os.fspath(path), known_list_len=_TRIANGLES)
        except PlyElementParseError as exc:
            if exc.message != "unexpected list length":
                raise
            return PlyData.read(os.fspath(path))       # polygons: lists of any length
    except PlyParseError as exc:
        raise ValueError(str(exc)) from None


def vertex_columns(ply: PlyData, names: tuple[str, ...]) -> np.ndarray:
    """The ``vertex`` element's properties ``names`` as a (p, len(names)) float64 array.

    Raises
    ------
    KeyError
        If there is no ``vertex`` element or it lacks one of the properties.
    """
    data = _element(ply, "vertex").data
    missing = [n for n in names if n not in (data.dtype.names or ())]
    if missing:
        raise KeyError(f"the vertex element has no property {missing[0]!r}")
    return np.stack([np.array(data[n], dtype=np.float64) for n in names], axis=1)


def face_polygons(ply: PlyData) -> list[np.ndarray]:
    """The ``face`` element's polygons grouped by corner count: a list of (k, c) int64
    arrays, one per count c (empty when the file has no faces)."""
    try:
        data = _element(ply, "face").data
    except KeyError:
        return []
    name = next((n for n in FACE_LISTS if n in (data.dtype.names or ())), None)
    if name is None:
        raise KeyError(f"the face element has none of the properties {FACE_LISTS}")
    lists = data[name]
    if lists.dtype != object:                          # read as fixed-length triangles
        return [np.array(lists, dtype=np.int64).reshape(len(lists), -1)]
    by_size: dict[int, list[np.ndarray]] = {}
    for row in lists:
        by_size.setdefault(len(row), []).append(row)
    return [np.array(rows, dtype=np.int64) for rows in by_size.values()]


def write_ply(path: str | os.PathLike, vertex: dict[str, np.ndarray],
              faces: np.ndarray | None = None) -> None:
    """Write a binary little-endian PLY file atomically.

    Parameters
    ----------
    path : str or os.PathLike
    vertex : dict of str to (n,) float arrays
        The vertex element's properties, in order, written as float32.
    faces : (f, 3) int array or None
        Zero-based triangles, written as a ``face`` element with ``vertex_indices``.
    """
    columns = list(vertex.items())
    rows = np.empty(len(columns[0][1]), dtype=[(name, "<f4") for name, _ in columns])
    for name, values in columns:
        rows[name] = values
    elements = [PlyElement("vertex", [PlyProperty(name, "float") for name, _ in columns],
                           len(rows))]
    body = rows.tobytes()
    if faces is not None:
        # A fixed-length list's layout: each row's count, then its indices.
        tri = np.empty(len(faces), dtype=[("count", "u1"), ("indices", "<i4", (3,))])
        tri["count"] = 3
        tri["indices"] = faces
        elements.append(PlyElement("face", [PlyListProperty("vertex_indices", "uchar", "int")],
                                   len(tri)))
        body += tri.tobytes()
    header = PlyData(elements, text=False, byte_order="<").header
    write_bytes(path, (header + "\n").encode("ascii") + body)


def _element(ply: PlyData, name: str) -> PlyElement:
    for element in ply.elements:
        if element.name == name:
            return element
    raise KeyError(f"no {name!r} element")
