"""Everything about a capture that is cheap to check, checked before any expensive stage.

Paths stay inside the capture folder, camera names are safe in file names, every frame's
file parses and matches the template (fit mode) or is a finite point set (track mode),
every image has its camera's size and is complete, the cameras see the template.
"""

from __future__ import annotations

import os
import re
from collections.abc import Callable, Iterable, Iterator
from concurrent.futures import ProcessPoolExecutor, ThreadPoolExecutor
from multiprocessing import get_context
from pathlib import Path, PurePosixPath

import numpy as np

from cagetrack.capture.cameras import check_in_front
from cagetrack.capture.folder import FRAME_PATTERNS, MANIFEST, Capture, missing_files
from cagetrack.capture.observations import read_observation
from cagetrack.errors import InputError
from cagetrack.geom.mesh import degenerate_edges, unique_edges
from cagetrack.io.images import check_image
from cagetrack.io.meshio import face_lines, read_mesh

# Names that end up in file names: no separators, no leading dot or dash.
SAFE_NAME = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.-]*$")


def check_paths(capture: Capture) -> None:
    """Every path of the manifest is relative and stays inside the capture folder.

    Judged on the text (``..`` components), so a capture cannot name a file outside by
    accident; a symbolic link inside the folder is the owner's deliberate choice.
    """
    manifest = capture.manifest
    keys = [k for k in (*FRAME_PATTERNS, "template", "cage") if k in manifest]
    values = {k: manifest[k] for k in keys}
    for k in ("file", "pmat"):
        if k in manifest["cameras"]:
            values[f"cameras.{k}"] = manifest["cameras"][k]
    for key, value in values.items():
        path = PurePosixPath(value.replace("\\", "/"))
        depth = 0
        for part in path.parts:
            depth += -1 if part == ".." else (0 if part == "." else 1)
            if depth < 0:
                break
        if path.is_absolute() or os.path.isabs(value) or depth < 0:
            raise InputError(capture.root / MANIFEST, f"{key}: {value!r} leaves the capture "
                                                      "folder (paths are relative to it and "
                                                      "stay inside)")


def load_checked_cameras(capture: Capture) -> list:
    """The capture's cameras, their names checked (:func:`check_camera_names`); an error
    names the file that holds them (the manifest's names are checked by its schema)."""
    cameras = capture.load_cameras()
    check_camera_names([c.name for c in cameras], capture.camera_names_path)
    return cameras


def check_camera_names(names: list[str], path: str | os.PathLike) -> None:
    """Camera names become parts of file names: letters, digits, ``_ . -`` only."""
    for name in names:
        if not SAFE_NAME.match(name):
            raise InputError(path, f"camera name {name!r} is not safe in file names "
                                   "(letters, digits, _ . - only, not starting with . or -)")


def check_files_exist(capture: Capture, names: list[str]) -> None:
    missing = missing_files(capture, names)
    if missing:
        shown = ", ".join(str(p.relative_to(capture.root)) for p in missing[:3])
        more = f" and {len(missing) - 3} more" if len(missing) > 3 else ""
        raise InputError(capture.root, f"{len(missing)} files are missing: {shown}{more}")


def corresponding_mesh(path: Path, m: int, faces: np.ndarray, *,
                       known_faces: tuple[bytes, np.ndarray] | None = None) -> np.ndarray:
    """A frame's mesh, checked to have the template's vertex count and triangles.

    Parameters
    ----------
    path : Path
        The frame's mesh (``meshes`` or ``ground_truth``).
    m : int
        The template's vertex count.
    faces : (f, 3) int array
        The template's triangles.
    known_faces : keyword-only, optional
        :func:`cagetrack.io.meshio.face_lines` of a file whose triangles are ``faces``
        (the face array itself): a file ending in those lines is only parsed before them.

    Returns
    -------
    (m, 3) float64, scene units: its positions, finite (:func:`read_mesh` refuses NaN).
    """
    vertices, frame_faces = read_mesh(path, known_faces=known_faces)
    if vertices.shape[0] != m:
        raise InputError(path, f"has {vertices.shape[0]} vertices, the template has {m}: "
                               "frames must be in full correspondence")
    if frame_faces is not faces and not np.array_equal(frame_faces, faces):
        raise InputError(path, "its triangles differ from the template's: frames must "
                               "share the template's connectivity")
    return vertices


def check_corresponding(paths: list[Path], m: int, faces: np.ndarray, *, threads: int = 2,
                        progress: Callable[[str], None] | None = None,
                        meanwhile: Callable[[], object] | None = None) -> list[int]:
    """Each file is a :func:`corresponding_mesh`, ``threads`` of them at once; ``progress``
    receives ``meshes: <k>/<n> checked`` every tenth of the way.

    Text meshes are parsed under Python's global lock: with more than one thread, in as
    many processes (forked, each given the template once), the first error in frame order
    reported as the check of one file at a time would report it. ``meanwhile``, if given,
    is called in this process while they parse (once they are forked: a fork copies no
    other thread, nor the locks it holds); it is not called with one thread.

    When the first file is a plain OBJ with the template's triangles, a file that ends
    in the same face lines is parsed only before them
    (:func:`cagetrack.io.meshio.face_lines`).

    Returns
    -------
    list of int: each mesh's zero-length edges (:func:`degenerate_edge_count`).
    """
    known = face_lines(paths[0]) if paths else None
    known = (known[0], faces) if known and np.array_equal(known[1], faces) else None
    if threads <= 1 or len(paths) <= 1:
        edges = unique_edges(faces)
        return _each(lambda path: _mesh_edges(path, m, faces, edges, known), paths, 1,
                     progress, "meshes")
    pool = ProcessPoolExecutor(max_workers=threads, mp_context=get_context("fork"),
                               initializer=_template_is, initargs=(m, faces, known))
    counts = []
    try:
        results = pool.map(_check_mesh, paths, chunksize=4)
        if meanwhile is not None:
            meanwhile()
        for result in _counted(results, len(paths), progress, "meshes"):
            if isinstance(result, tuple):
                raise InputError(*result)
            counts.append(result)
    finally:
        pool.shutdown(cancel_futures=True)
    return counts


_TEMPLATE: tuple = (0, np.zeros((0, 3), dtype=np.int64), np.zeros((0, 2), dtype=np.int64),
                   None)


def _template_is(m: int, faces: np.ndarray, known: tuple | None) -> None:
    """The template meshes are checked against, in this process: vertex count, triangles,
    their unique edges and their face lines (or None)."""
    global _TEMPLATE
    _TEMPLATE = (m, faces, unique_edges(faces), None if known is None else (known[0], faces))


def _mesh_edges(path: Path, m: int, faces: np.ndarray, edges: np.ndarray,
                known: tuple | None = None) -> int:
    """:func:`corresponding_mesh` of ``path`` (``known``: its ``known_faces``); its
    zero-length edges among the template's unique ``edges`` (E, 2)."""
    return int(degenerate_edges(corresponding_mesh(path, m, faces, known_faces=known),
                                edges).sum())


def _check_mesh(path: Path) -> int | tuple[str, str]:
    """:func:`_mesh_edges` of ``path`` against a checking process's template, or the
    error's (path, problem) (an InputError does not survive pickling whole)."""
    try:
        return _mesh_edges(path, *_TEMPLATE)
    except InputError as exc:
        return exc.path, exc.problem


def degenerate_edge_count(vertices: np.ndarray, faces: np.ndarray) -> int:
    """The mesh's zero-length edges (:func:`cagetrack.geom.mesh.degenerate_edges`)."""
    return int(degenerate_edges(vertices, unique_edges(faces)).sum())


def degenerate_edge_warning(template: int, frames: list[int], what: str) -> str | None:
    """One line about zero-length edges, which are allowed (real meshes have them) but left
    out of the edge-length variation; None when there are none.

    Parameters
    ----------
    template : int
        The template's zero-length edges.
    frames : list of int
        Each frame's (of ``what``, e.g. ``meshes``), possibly empty.
    """
    bad = [n for n in frames if n]
    if not template and not bad:
        return None
    where = [f"the template has {template}"] if template else []
    if bad:
        where.append(f"{len(bad)} of {len(frames)} {what} have some (up to {max(bad)})")
    return ("zero-length edges: " + ", ".join(where)
            + "; the scores leave them out of the edge-length variation")


def corresponding_meshes(paths: list[Path], m: int, faces: np.ndarray, *,
                         progress: Callable[[str], None] | None = None,
                         what: str = "meshes") -> Iterator[np.ndarray]:
    """Each file's :func:`corresponding_mesh`, (m, 3) float64, one at a time and in order
    (a long sequence is never whole in memory); ``progress`` as :func:`check_corresponding`,
    with ``what`` for ``meshes``."""
    return _counted((corresponding_mesh(path, m, faces) for path in paths), len(paths),
                    progress, what)


def check_reconstructions(paths: list[Path], read: Callable[[Path], np.ndarray], *,
                          threads: int = 2,
                          progress: Callable[[str], None] | None = None) -> None:
    """Each file reads (``read`` gives its (p, 3) points) and has at least 4 points."""
    def check(path):
        points = read(path)
        if points.shape[0] < 4:
            raise InputError(path, f"has {points.shape[0]} points: a reconstruction needs "
                                   "at least 4")

    _each(check, paths, threads, progress, "reconstructions")


def check_images(capture: Capture, cameras: list, *, threads: int = 1) -> int:
    """Every image, silhouette and background has its camera's size and is complete,
    judged from its header (and a PNG's last bytes), ``threads`` files at a time; the
    first bad file in order (kind, frame, camera) is the error.

    Returns the number of files checked.
    """
    jobs = []
    for kind in ("images", "silhouettes"):
        if capture.has(kind):
            jobs += [(capture.image_path(kind, c.name, f), (c.width, c.height))
                     for f in capture.frames for c in cameras]
    if capture.has("backgrounds"):
        jobs += [(capture.image_path("backgrounds", c.name), (c.width, c.height))
                 for c in cameras]
    _each(lambda job: check_image(job[0], expect_size=job[1]), jobs, threads, None, "images")
    return len(jobs)


def check_frame_files(capture: Capture, cameras: list, template: np.ndarray,
                      faces: np.ndarray, *, threads: int = 2,
                      progress: Callable[[str], None] | None = None) -> tuple[list[int], int]:
    """Every frame's files checked: the meshes (fit mode, :func:`check_corresponding`),
    the reconstructions (:func:`check_reconstructions`) and the images
    (:func:`check_images`), the first error in that order.

    The images' headers are read while other processes parse the meshes.

    Returns
    -------
    frame_edges : list of int
        Each mesh's zero-length edges (empty in track mode).
    images : int
        The number of image files checked.
    """
    images = _Deferred(lambda: check_images(capture, cameras, threads=threads))
    frame_edges = []
    if capture.mode == "fit":
        frame_edges = check_corresponding([capture.mesh_path(f) for f in capture.frames],
                                          template.shape[0], faces, threads=threads,
                                          progress=progress, meanwhile=images.run)
    if capture.has("reconstructions"):
        check_reconstructions([capture.reconstruction_path(f) for f in capture.frames],
                              lambda p: read_observation(p)[0], threads=threads,
                              progress=progress)
    return frame_edges, images.result()


class _Deferred:
    """A check run now or later, its error raised only when its result is asked for."""

    def __init__(self, check: Callable[[], object]):
        self._check, self._done, self._value, self._error = check, False, None, None

    def run(self) -> None:
        if not self._done:
            self._done = True
            try:
                self._value = self._check()
            except InputError as exc:
                self._error = exc

    def result(self):
        self.run()
        if self._error is not None:
            raise self._error
        return self._value


def check_cameras_see(capture: Capture, cameras: list, template: np.ndarray) -> None:
    """Every camera has the template in front of it; an error names the camera's file."""
    for cam in cameras:
        check_in_front(cam, template, path=capture.camera_path(cam.name))


def _each(check, paths, threads, progress, what) -> list:
    """Run ``check`` on every path (I/O and numpy release the GIL), first error wins in
    frame order, progress every tenth of the way; its results in order."""
    with ThreadPoolExecutor(max_workers=max(1, threads)) as pool:
        return list(_counted(pool.map(check, paths), len(paths), progress, what))


def _counted(results: Iterable, total: int, progress, what) -> Iterator:
    """``results`` as they come, with ``<what>: <k>/<total> checked`` to ``progress`` every
    tenth of the way."""
    step = max(1, total // 10)
    for i, result in enumerate(results, start=1):
        if progress is not None and (i % step == 0 or i == total):
            progress(f"{what}: {i}/{total} checked")
        yield result
