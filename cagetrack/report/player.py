"""The animation player: one self-contained HTML page that replays a cage animation.

The page carries the rest cage, the per-frame cages and a compressed H, and regenerates
every frame's mesh in JavaScript (``H @ cages[k]``, eq. 2) as the paper's player did; it
draws with WebGL2 (the template ``templates/player.html`` beside this module, format
``FORMAT`` version ``FORMAT_VERSION`` in its data block). Compression keeps ``k``
weights of each vertex, the rig exports' skin (non-negative, a partition of unity,
fitted to the animation's frames), as 16-bit fixed point
(:func:`cagetrack.report.compress_weights`, module ``player_weights``);
:func:`cagetrack.report.regeneration_error` measures what that costs against the full
H. The arrays travel as one gzip block that the browser's own DecompressionStream
unpacks (``player_data``). Camera images are embedded as JPEG (``player_views``): for
each camera one full picture of the first frame and, per frame, only the rectangle the
subject ever covers in that camera (outside it every frame shows the same static scene),
so the file grows with the subject's size in the images, not theirs. The workflow
downscales the pictures beforehand, from the capture alone (``pictures``).
"""

from __future__ import annotations

import os
import tempfile
from collections.abc import Callable, Sequence
from concurrent.futures import ThreadPoolExecutor

import numpy as np
from markupsafe import Markup

from cagetrack import settings
from cagetrack.coords.deform import frame_blocks
from cagetrack.geom.mesh import unique_edges
from cagetrack.io.atomic import atomic_path
from cagetrack.report.player_data import (ERROR_LEVELS, Packed, in_order, motion_figures,
                                          script_json)
from cagetrack.report.player_views import IMAGE_WIDTH, camera_view
from cagetrack.report.player_weights import compress_weights
from cagetrack.report.templates import render

FORMAT = "cagetrack_player"
FORMAT_VERSION = 1
# The frames' meshes are made this many bytes of float64 positions at a time: a block
# is held about six times over (the full and the compressed regeneration, the truth,
# their differences), so that the page's memory is that of a block, whatever the
# sequence's length; the products are per frame, the same in any blocks.
BLOCK_BYTES = 1 << 22


def write_player(path: str | os.PathLike, animation: dict, *,
                 k: int = settings.block_defaults("player")["weights"],
                 cameras: Sequence = (), image: Callable[[str, int], np.ndarray] | None = None,
                 truth: Callable[[np.ndarray], np.ndarray] | None = None,
                 image_width: int = IMAGE_WIDTH, quality: int = 60, threads: int = 1,
                 progress: Callable[[str], None] | None = None) -> dict:
    """Write the player page of a cage animation, atomically.

    The frames' meshes are regenerated a block of frames at a time
    (:func:`cagetrack.coords.deform.frame_blocks` of :data:`BLOCK_BYTES`) and the page is
    written as it is made, so that no more than a block of frames is held in memory:
    first what the page says of the whole motion (its box, the cameras' depth ranges,
    the errors), then the page (the error levels from a scratch file of the per-vertex
    errors, beside ``path``).

    Parameters
    ----------
    path : str or os.PathLike
        The page to write (``player.html``).
    animation : dict
        As :func:`cagetrack.export.animation.read_animation` returns it.
    k : int, keyword-only
        Weights kept per vertex (:func:`compress_weights`; the setting
        ``player.weights``).
    cameras : list of cagetrack cameras, keyword-only
        Views to look through (may be empty).
    image : callable or None, keyword-only
        ``image(camera_name, frame)`` -> (h, w, c) RGB or grey picture, at the camera's
        size or already at the size shown (:func:`cagetrack.report.shown_size`, as
        :class:`cagetrack.report.PictureFile` gives them); None for views without
        pictures. Each frame's is asked for once.
    truth : callable or None, keyword-only
        ``truth(frames)`` -> (b, m, 3) float, the input meshes of those b frame numbers
        (consecutive frames of the animation), scene units; colours the mesh by
        per-vertex error.
    image_width : int, keyword-only
        Width of the embedded full pictures, pixels (crops at the same scale, cut from
        each frame's picture as shown).
    quality : int, keyword-only
        JPEG quality of the pictures.
    threads : int, keyword-only
        Pictures read and encoded at once (the decoders and encoders release the GIL).
    progress : callable or None, keyword-only
        Called with a line after each camera's pictures.

    Returns
    -------
    dict
        ``k``, ``bytes`` (the page's), ``image_bytes``, ``diagonal`` (scene units) and
        the compression's regeneration error ``rms`` and ``max`` (scene units) against
        the full H.
    """
    H, cages, frames, arrays, scale, diagonal = _page_arrays(animation, k)
    m, n = H.shape
    indices, q = arrays["indices"], arrays["weights"]
    specs = {name: (a.dtype, a.shape) for name, a in arrays.items()}
    if truth is not None:
        specs["vertex_error"] = (np.dtype(np.uint8), (frames.size, m))
    blocks = frame_blocks(frames.size, m, budget=BLOCK_BYTES)
    head, middle, tail = _template(f"cagetrack player: {animation.get('capture', '')}")
    written = {"bytes": 0}
    with atomic_path(path) as tmp, open(tmp, "wb") as out, \
            tempfile.TemporaryFile(dir=tmp.parent) as scratch:

        def put(text: str) -> None:
            data = text.encode("utf-8")
            out.write(data)
            written["bytes"] += len(data)

        motion = motion_figures(H, cages, frames, blocks, (indices, q, scale), cameras,
                                truth, scratch)
        packed = Packed(specs, put)
        meta = {"format": FORMAT, "format_version": FORMAT_VERSION,
                "capture": animation.get("capture", ""), "fps": float(animation["fps"]),
                "units": animation.get("units", "m"), "up": animation.get("up", "y"),
                "frames": frames.tolist(), "vertices": m, "cage_vertices": n,
                "k": q.shape[1], "scale": scale, "diagonal": diagonal,
                "low": motion["low"], "high": motion["high"], "figure": motion["figure"],
                "compression_error": motion["compression"],
                "vertex_error": motion["vertex_error"], "arrays": packed.table}
        put(head)
        put(script_json(meta)[:-1] + ',"cameras":[')
        image_bytes = _write_views(put, motion["seen"], frames.tolist(), image,
                                   image_width=image_width, quality=quality, threads=threads,
                                   progress=progress)
        put("]}" + middle)
        for name, a in arrays.items():
            packed.write(name, a)
        if truth is not None:
            _write_vertex_error(packed, scratch, blocks, m, motion["vertex_error"]["top"])
        packed.close()
        put(tail)
    return {"k": q.shape[1], "bytes": written["bytes"], "image_bytes": image_bytes,
            "diagonal": diagonal, **motion["compression"]}


def _page_arrays(animation: dict, k: int) -> tuple:
    """The animation's arrays as the page carries them.

    Returns
    -------
    H : (m, n) float64
    cages : (F, n, 3) float32
    frames : (F,) int64
    arrays : dict
        The page's arrays by name, in the order they are packed (``indices``, ``weights``
        of :func:`compress_weights`, ``cages``, ``rest``, ``faces``, ``edges``,
        ``cage_edges``).
    scale : int
        The weights' fixed-point scale.
    diagonal : float
        Of the rest pose's box, scene units.
    """
    H = np.asarray(animation["H"], dtype=np.float64)
    cages = np.asarray(animation["cages"], dtype=np.float32)
    frames = np.asarray(animation["frames"], dtype=np.int64)
    faces = np.asarray(animation["template/faces"])
    m, n = H.shape
    if cages.shape != (frames.size, n, 3):
        raise ValueError(f"cages must be ({frames.size}, {n}, 3), got {cages.shape}")
    rest_cage = np.asarray(animation["cage/rest"], dtype=np.float64)
    # The rest cage is fitted too: the page can show the rest pose.
    indices, q, scale = compress_weights(H, k, np.concatenate([rest_cage[None], cages]))
    rest = H @ rest_cage
    diagonal = float(np.linalg.norm(rest.max(axis=0) - rest.min(axis=0)))
    vertex_type = np.uint16 if m <= 65536 else np.uint32
    arrays = {"indices": indices, "weights": q, "cages": cages,
              "rest": rest_cage.astype(np.float32),
              "faces": faces.astype(vertex_type),
              "edges": unique_edges(faces).astype(vertex_type),
              "cage_edges": unique_edges(animation["cage/faces"]).astype(np.uint16)}
    return H, cages, frames, arrays, scale, diagonal


def _write_views(put: Callable[[str], None], seen: Sequence, frames: list[int],
                 image: Callable[[str, int], np.ndarray] | None, *, image_width: int,
                 quality: int, threads: int, progress: Callable[[str], None] | None) -> int:
    """Write the cameras' views (the page's ``cameras`` list, without its brackets), their
    crops made ``threads`` at a time; returns the bytes of their pictures."""
    image_bytes = 0
    with ThreadPoolExecutor(max(1, threads)) as pool:
        for i, camera in enumerate(seen):
            view, crop = camera_view(camera, frames, image, image_width, quality)
            image_bytes += len(view.get("full", ""))
            text = script_json(view)
            if crop is None:
                put(("," if i else "") + text)
                continue
            put(("," if i else "") + text[:-1] + ',"crops":[')
            for j, uri in enumerate(in_order(pool, crop, frames, 2 * threads)):
                put(("," if j else "") + script_json(uri))
                image_bytes += len(uri)
            put("]}")
            if progress is not None:
                progress(f"camera {camera.camera.name}: {len(frames)} pictures ({i + 1} of "
                         f"{len(seen)} cameras)")
    return image_bytes


def _write_vertex_error(packed: Packed, scratch, blocks: Sequence[slice], m: int,
                        top: float) -> None:
    """Pack the per-vertex error levels of every frame from ``scratch`` (the (b, m)
    float64 distances of each block, in order), as differences from the previous frame
    (mod 256), which compress well."""
    scratch.seek(0)
    previous = np.zeros(m, dtype=np.int16)
    for block in blocks:
        d = np.fromfile(scratch, dtype=np.float64,
                        count=(block.stop - block.start) * m).reshape(-1, m)
        level = np.rint(np.clip(d / top, 0, 1) * ERROR_LEVELS).astype(np.int16)
        packed.write("vertex_error", np.diff(level, axis=0, prepend=previous[None])
                     .astype(np.uint8))
        previous = level[-1]


_META, _DATA = "@@cagetrack-player-meta@@", "@@cagetrack-player-data@@"


def _template(title: str) -> tuple[str, str, str]:
    """The page's text before its meta block, between its meta and data blocks, after
    its data block."""
    page = render("player.html", title=title, meta=Markup(_META), data=_DATA)
    head, rest = page.split(_META)
    middle, tail = rest.split(_DATA)
    return head, middle, tail
