"""Read and write triangle meshes: Wavefront OBJ and PLY (ASCII or binary, either byte order).

Only what a mesh sequence in correspondence needs: vertex positions and triangle faces.
Polygons with more than three corners are fanned into triangles, so a quad mesh reads
as the triangle mesh it renders as. OBJ parsing is vectorized with numpy; PLY goes
through :mod:`cagetrack.io.ply`.
"""

from __future__ import annotations

import io
import os
import re
from pathlib import Path

import numpy as np

from cagetrack.errors import InputError
from cagetrack.io.atomic import write_bytes
from cagetrack.io.ply import face_polygons, read_ply, vertex_columns, write_ply


def read_mesh(path: str | os.PathLike, *, known_faces: tuple[bytes, np.ndarray] | None = None
              ) -> tuple[np.ndarray, np.ndarray]:
    """Read a triangle mesh from an OBJ or PLY file.

    Parameters
    ----------
    path : str or os.PathLike
        ``.obj`` or ``.ply`` file.
    known_faces : (bytes, (f, 3) int64 array), keyword-only, optional
        :func:`face_lines` of another OBJ file: an OBJ file that ends in those very face
        lines, with no face before them, has those triangles (the array is returned as
        it is) and only its lines before them are parsed. The result is the same.

    Returns
    -------
    vertices : (n, 3) float64 array
        Positions, in the file's units.
    faces : (f, 3) int64 array
        Zero-based vertex indices of each triangle.

    Raises
    ------
    InputError
        If the file is missing, unreadable, of an unknown type, has no vertices, has
        non-finite coordinates or faces that index missing vertices.
    """
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix not in (".obj", ".ply"):
        raise InputError(path, f"unknown mesh format {suffix!r} (expected .obj or .ply)")
    try:
        if suffix == ".obj":
            data = path.read_bytes()
            known = None if known_faces is None else _with_faces(data, *known_faces)
            vertices, faces = known or _parse_obj(data)
        else:
            ply = read_ply(path)
            vertices, faces = vertex_columns(ply, ("x", "y", "z")), _fan(face_polygons(ply))
    except OSError as exc:
        raise InputError(path, f"cannot read mesh ({exc.strerror or exc})") from None
    except (ValueError, IndexError, KeyError, UnicodeDecodeError) as exc:
        raise InputError(path, f"malformed {suffix[1:].upper()} file ({exc})") from None
    return _checked(path, vertices, faces)


def face_lines(path: str | os.PathLike) -> tuple[bytes, np.ndarray] | None:
    """The face lines of a plain OBJ file (``v`` lines, then ``f`` lines only, as
    :func:`write_mesh` writes them) and its triangles, for :func:`read_mesh`'s
    ``known_faces``; None for any other file, or one that does not read."""
    try:
        data = Path(path).read_bytes()
        plain = _parse_plain_obj(data) if Path(path).suffix.lower() == ".obj" else None
    except (OSError, ValueError):
        return None
    if plain is None or plain[1].size == 0:
        return None
    start = data.find(b"\nf ") + 1
    return data[start:], plain[1]


def _with_faces(data: bytes, text: bytes, faces: np.ndarray):
    """(vertices, ``faces``) of an OBJ file's ``data`` that ends in the face lines
    ``text`` with only other lines than faces before them; None otherwise."""
    head = data[:len(data) - len(text)]
    if not data.endswith(text) or not head.endswith(b"\n"):
        return None
    try:
        vertices, head_faces = _parse_obj(head)
    except (ValueError, IndexError, KeyError, UnicodeDecodeError):
        return None          # the whole file's parse says what is wrong
    return None if head_faces.size else (vertices, faces)


def check_finite(path, points: np.ndarray, one: str, many: str) -> None:
    """InputError naming the file when any of the (p, 3) ``points`` is NaN or infinite:
    ``<k> <many> have NaN or infinite coordinates (first: <one> <i>)``."""
    bad = ~np.isfinite(points).all(axis=1)
    if bad.any():
        raise InputError(path, f"{int(bad.sum())} {many} have NaN or infinite "
                               f"coordinates (first: {one} {int(np.argmax(bad))})")


def _checked(path, vertices, faces):
    if vertices.shape[0] == 0:
        raise InputError(path, "mesh has no vertices")
    check_finite(path, vertices, "vertex", "vertices")
    if faces.size and (faces.min() < 0 or faces.max() >= vertices.shape[0]):
        raise InputError(path, f"faces index vertices outside 0..{vertices.shape[0] - 1}")
    return vertices, faces


def _fan(polygons: list[np.ndarray]) -> np.ndarray:
    """Triangulate (k, p) arrays of p-gons as fans around their first corner."""
    if len(polygons) == 1 and polygons[0].shape[1] == 3:          # triangles only
        return polygons[0]
    tris = [poly[:, [0, j, j + 1]] for poly in polygons for j in range(1, poly.shape[1] - 1)]
    return np.concatenate(tris) if tris else np.empty((0, 3), np.int64)


def _parse_plain_obj(data: bytes) -> tuple[np.ndarray, np.ndarray] | None:
    """Fast path for the common plain OBJ: ``v x y z`` lines, then ``f a b c`` lines.

    Applies only when every line is exactly a letter and three fields separated by single
    spaces, all ``v`` lines come before the first ``f`` line and every field parses as a
    number (faces: a positive integer, no ``/``); then the result is the general parser's,
    about ten times faster (the regular expressions and the per-face split dominate).
    Returns ``None`` whenever any of this does not hold, and the general parser decides.
    """
    if not data.startswith(b"v ") or b"/" in data:
        return None
    body = data if data.endswith(b"\n") else data + b"\n"
    raw = np.frombuffer(body, dtype=np.uint8)
    ends = np.flatnonzero(raw == ord("\n"))
    starts = np.concatenate(([0], ends[:-1] + 1))
    spaces = np.searchsorted(np.flatnonzero(raw == ord(" ")), ends)  # spaces before each end
    if not (np.diff(spaces, prepend=0) == 3).all() or (raw[starts + 1] != ord(" ")).any():
        return None
    letters = raw[starts]
    n_v = int(np.argmax(letters != ord("v"))) if (letters != ord("v")).any() else letters.size
    if not ((letters[:n_v] == ord("v")).all() and (letters[n_v:] == ord("f")).all()):
        return None
    split = int(starts[n_v]) if n_v < letters.size else len(body)
    try:
        v = np.fromstring(body[:split].replace(b"v", b" "), sep=" ")
        f = np.fromstring(body[split:].replace(b"f", b" "), dtype=np.int64, sep=" ")
    except ValueError:  # a field that is not a number: let the general parser report it
        return None
    if v.size != 3 * n_v or f.size != 3 * (letters.size - n_v) or (f.size and f.min() < 1):
        return None
    return v.reshape(-1, 3), f.reshape(-1, 3) - 1


def _parse_obj(data: bytes) -> tuple[np.ndarray, np.ndarray]:
    plain = _parse_plain_obj(data)
    if plain is not None:
        return plain
    text = data.decode("utf-8", errors="strict")
    vlines = re.findall(r"^v[ \t]+(\S+)[ \t]+(\S+)[ \t]+(\S+)", text, flags=re.M)
    if len(vlines) != len(re.findall(r"^v[ \t]", text, flags=re.M)):
        short = next(i for i, line in enumerate(text.splitlines(), 1)
                     if re.match(r"v[ \t]", line) and len(line.split()) < 4)
        raise ValueError(f"line {short}: a vertex with fewer than 3 coordinates")
    vertices = np.array(vlines, dtype=np.float64).reshape(-1, 3)
    # Keep only the vertex index of each corner ("7/3/2" -> 7); group faces by corner count.
    flines = re.findall(r"^f[ \t]+(.+?)\s*$", text, flags=re.M)
    by_size: dict[int, list[list[str]]] = {}
    for line in flines:
        corners = [c.split("/", 1)[0] for c in line.split()]
        if len(corners) < 3:
            raise ValueError(f"face with {len(corners)} corners")
        by_size.setdefault(len(corners), []).append(corners)
    n = vertices.shape[0]
    polygons = []
    for corners in by_size.values():
        idx = np.array(corners, dtype=np.int64)
        polygons.append(np.where(idx < 0, idx + n, idx - 1))  # OBJ: 1-based, negative = relative
    return vertices, _fan(polygons)


def write_mesh(path: str | os.PathLike, vertices: np.ndarray, faces: np.ndarray) -> None:
    """Write a triangle mesh atomically; the format follows the suffix.

    Parameters
    ----------
    path : str or os.PathLike
        ``.obj`` (text, every float64 digit) or ``.ply`` (binary little-endian, float32 positions).
    vertices : (n, 3) float array
        Positions.
    faces : (f, 3) int array
        Zero-based triangle indices.
    """
    path = Path(path)
    vertices = np.asarray(vertices, dtype=np.float64)
    faces = np.asarray(faces, dtype=np.int64)
    if vertices.ndim != 2 or vertices.shape[1] != 3:
        raise ValueError(f"vertices must be (n, 3), got {vertices.shape}")
    if faces.ndim != 2 or faces.shape[1] != 3:
        raise ValueError(f"faces must be (f, 3), got {faces.shape}")
    suffix = path.suffix.lower()
    if suffix == ".obj":
        buf = io.StringIO()
        np.savetxt(buf, vertices, fmt="v %.17g %.17g %.17g")  # round-trips float64
        np.savetxt(buf, faces + 1, fmt="f %d %d %d")
        write_bytes(path, buf.getvalue().encode("ascii"))
    elif suffix == ".ply":
        write_ply(path, dict(zip("xyz", vertices.T)), faces)
    else:
        raise ValueError(f"unknown mesh format {suffix!r} (expected .obj or .ply)")
