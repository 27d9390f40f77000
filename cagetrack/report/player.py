"""The animation player: one self-contained HTML page that replays a cage animation.

The page carries the rest cage, the per-frame cages and a compressed H, and regenerates
every frame's mesh in JavaScript (``H @ cages[k]``, eq. 2) as the paper's player did; it
draws with WebGL2 (the template ``templates/player.html`` beside this module, format
``FORMAT`` version ``FORMAT_VERSION`` in its data block). Compression keeps ``k``
weights of each vertex, the rig exports' skin (non-negative, a partition of unity,
fitted to the animation's frames), as 16-bit fixed point (:func:`compress_weights`);
:func:`regeneration_error` measures what that costs against the full H. The arrays
travel as one gzip block that the browser's own DecompressionStream unpacks. Camera
images are embedded as JPEG: for each camera one full picture of the first frame and,
per frame, only the rectangle the subject ever covers in that camera (outside it every
frame shows the same static scene), so the file grows with the subject's size in the
images, not theirs.
"""

from __future__ import annotations

import base64
import gzip
import json
from collections.abc import Callable, Sequence
from concurrent.futures import ThreadPoolExecutor

import numpy as np
from markupsafe import Markup

from cagetrack import settings
from cagetrack.geom.mesh import unique_edges
from cagetrack.report.datauri import jpeg_data_uri
from cagetrack.report.templates import render
from cagetrack.rig.skin import regeneration_error as skin_error
from cagetrack.rig.skin import skin_weights, skinned_positions

FORMAT = "cagetrack_player"
FORMAT_VERSION = 1
_INT16_MAX = 32767
ERROR_LEVELS = 31  # colours of the per-vertex error (0 .. 31)


def compress_weights(weights: np.ndarray, k: int, cages: np.ndarray | None = None
                     ) -> tuple[np.ndarray, np.ndarray, int]:
    """The skin of :func:`cagetrack.rig.skin.skin_weights` as 16-bit fixed point.

    At most ``k`` non-negative weights per vertex, summing to one, fitted to reproduce
    ``H @ cages[f]`` over ``cages`` (the frames the page shows), as the rig exports are;
    then ``weight = q / scale`` with integers ``q`` rounded by largest remainder so that
    every row of ``q`` sums to ``scale``.

    Parameters
    ----------
    weights : (m, n) float
        H, rows summing to one.
    k : int
        Weights kept per vertex; ``k >= n`` keeps them all (only rounding remains).
    cages : (F, n, 3) float, scene units, optional
        Cage positions to fit the kept weights to (None: the largest weights, clipped
        at zero and renormalized).

    Returns
    -------
    indices : (m, k') uint8 or uint16
        Cage vertex of each kept weight, sorted, ``k' = min(k, n)``; uint8 when
        ``n <= 256``.
    q : (m, k') int16
        Fixed-point weights.
    scale : int
        ``q / scale`` are the weights; each row of ``q`` sums to ``scale``.
    """
    idx, kept = skin_weights(weights, k, cages)
    n = np.shape(weights)[1]
    scale = _INT16_MAX
    x = kept * scale
    q = np.floor(x)
    short = scale - q.sum(axis=1).astype(np.int64)          # in [0, k): whole units to add
    rank = np.argsort(np.argsort(q - x, axis=1), axis=1)    # 0 = largest remainder
    q += rank < short[:, None]
    dtype = np.uint8 if n <= 256 else np.uint16
    return idx.astype(dtype), q.astype(np.int16), scale


def compressed_positions(indices: np.ndarray, q: np.ndarray, scale: int,
                         cages: np.ndarray) -> np.ndarray:
    """Vertices regenerated from compressed weights, as the page computes them.

    Parameters
    ----------
    indices, q, scale
        As returned by :func:`compress_weights`, (m, k) each.
    cages : (F, n, 3) float, scene units

    Returns
    -------
    (F, m, 3) float64, scene units
    """
    return skinned_positions(indices, q.astype(np.float64) / scale, cages)


def regeneration_error(full: np.ndarray, indices: np.ndarray, q: np.ndarray, scale: int,
                       cages: np.ndarray) -> dict:
    """What compression costs: distance between compressed and full regeneration.

    Parameters
    ----------
    full : (F, m, 3) float, scene units
        The full regeneration, :func:`vertex_positions` of the full H and ``cages``.
    indices, q, scale
        The compression of H (:func:`compress_weights`).
    cages : (F, n, 3) float, scene units

    Returns
    -------
    dict of float, scene units
        ``rms`` and ``max`` of the per-vertex distance over all frames and vertices.
    """
    return skin_error(full, compressed_positions(indices, q, scale, cages))


def vertex_positions(weights: np.ndarray, cages: np.ndarray) -> np.ndarray:
    """``H @ cages[k]`` for every frame: (F, m, 3) float64, scene units."""
    # A matrix product (BLAS), which np.einsum would not use here.
    return np.matmul(np.asarray(weights, dtype=np.float64), np.asarray(cages, dtype=np.float64))


def camera_clip_matrix(camera, near: float, far: float) -> np.ndarray:
    """OpenGL clip matrix of a pinhole camera: world point -> clip coordinates.

    Pixel ``(u, v)`` (OpenCV: centre of the top-left pixel at (0, 0), y down) maps to
    normalized device coordinates ``x = 2 (u + 0.5) / W - 1``, ``y = 1 - 2 (v + 0.5) / H``;
    camera depths ``near`` and ``far`` map to -1 and 1. Lens distortion is not applied.

    Parameters
    ----------
    camera : cagetrack camera
        With ``K`` (3, 3), ``R`` (3, 3), ``t`` (3,), ``width``, ``height``.
    near, far : float, scene units
        Depth range, ``0 < near < far``.

    Returns
    -------
    (4, 4) float64
        Row-major; the page transposes it for WebGL.
    """
    K, W, H = camera.K, camera.width, camera.height
    proj = np.array([
        [2 * K[0, 0] / W, 2 * K[0, 1] / W, 2 * (K[0, 2] + 0.5) / W - 1, 0],
        [0, -2 * K[1, 1] / H, 1 - 2 * (K[1, 2] + 0.5) / H, 0],
        [0, 0, (far + near) / (far - near), -2 * far * near / (far - near)],
        [0, 0, 1, 0]])
    view = np.eye(4)
    view[:3, :3], view[:3, 3] = camera.R, camera.t
    return proj @ view


def subject_rect(camera, points: np.ndarray, *, margin: float = 0.1) -> tuple[int, ...]:
    """Pixel rectangle that holds every projection of ``points``, widened by ``margin``.

    Parameters
    ----------
    camera : cagetrack camera
    points : (p, 3) float, scene units
        Every position the subject takes (all frames' vertices).
    margin : float
        Added on each side, as a fraction of the rectangle's size.

    Returns
    -------
    (x0, y0, x1, y1) int, pixels
        Clamped to the image; ``x1``, ``y1`` exclusive.
    """
    uv = camera.project(points[camera.depth(points) > 0])
    if uv.size == 0:
        return 0, 0, 0, 0
    lo, hi = uv.min(axis=0), uv.max(axis=0)
    pad = (hi - lo) * margin + 1.0
    lo = np.clip(np.floor(lo - pad), 0, [camera.width, camera.height]).astype(int)
    hi = np.clip(np.ceil(hi + pad), 0, [camera.width, camera.height]).astype(int)
    return int(lo[0]), int(lo[1]), int(hi[0]), int(hi[1])


def camera_views(cameras: Sequence, frames: Sequence[int], positions: np.ndarray,
                 image: Callable[[str, int], np.ndarray] | None, *, image_width: int,
                 quality: int, threads: int = 1,
                 progress: Callable[[str], None] | None = None) -> list[dict]:
    """What the page needs to look through each capture camera.

    Parameters
    ----------
    cameras : list of cagetrack cameras
    frames : (F,) int
        Frame numbers.
    positions : (F, m, 3) float, scene units
        Every frame's vertices (they set the depth range and the subject's rectangle).
    image : callable or None
        ``image(camera_name, frame)`` -> (h, w, 3) RGB picture at the camera's size; None
        for views without pictures.
    image_width : int
        Width, pixels, of the downscaled full picture; crops use the same scale.
    quality : int
        JPEG quality.
    threads : int
        Pictures read and encoded at once (the decoders release the GIL).
    progress : callable or None
        Called with a line after each camera's pictures.

    Returns
    -------
    list of dict
        Per camera: ``name``, ``width``, ``height``, ``clip`` (4 x 4 row-major list),
        ``center`` (optical centre, scene units),
        and with pictures ``full`` (data URI of the first frame's downscaled picture),
        ``crops`` (one data URI per frame of the subject's rectangle at the same scale)
        and ``crop_at`` (x, y: where the crops go in ``full``, its pixels).
    """
    points = positions.reshape(-1, 3)
    views = []
    with ThreadPoolExecutor(max(1, threads)) as pool:
        for i, cam in enumerate(cameras):
            views.append(_camera_view(cam, frames, points, image, image_width, quality, pool))
            if image is not None and progress is not None:
                progress(f"camera {cam.name}: {len(frames)} pictures ({i + 1} of "
                         f"{len(cameras)} cameras)")
    return views


def _camera_view(cam, frames: Sequence[int], points: np.ndarray,
                 image: Callable[[str, int], np.ndarray] | None, image_width: int,
                 quality: int, pool: ThreadPoolExecutor) -> dict:
    """:func:`camera_views` for one camera; ``points`` (p, 3) every frame's vertices."""
    depth = cam.depth(points)
    ahead = depth[depth > 0]
    near = 0.5 * float(ahead.min()) if ahead.size else 0.01
    far = 2.0 * float(ahead.max()) if ahead.size else 100.0
    view = {"name": cam.name, "width": cam.width, "height": cam.height,
            "clip": camera_clip_matrix(cam, near, far).tolist(),
            "center": cam.center.tolist()}
    if image is None:
        return view
    s = min(1.0, image_width / cam.width)
    full = np.maximum(1, np.rint(np.array([cam.width, cam.height]) * s)).astype(int)
    x0, y0, x1, y1 = subject_rect(cam, points)
    # Where the crop goes in the downscaled picture, and its size there: the page pastes
    # each frame's crop into the first frame's picture.
    at = np.minimum(np.rint(np.array([x0, y0]) * s).astype(int), full - 1)
    size = np.clip(np.rint(np.array([x1 - x0, y1 - y0]) * s).astype(int), 1, full - at)
    view["crop_at"] = at.tolist()
    # One extra read of the first frame: holding every frame's full picture would take
    # gigabytes on a real capture.
    view["full"] = jpeg_data_uri(image(cam.name, frames[0]), tuple(full), quality)

    def crop(frame: int) -> str:
        return jpeg_data_uri(image(cam.name, frame)[y0:y1, x0:x1], tuple(size), quality)

    view["crops"] = list(pool.map(crop, frames)) if x1 > x0 and y1 > y0 else []
    return view


def _pack(arrays: dict[str, np.ndarray]) -> tuple[str, dict]:
    """Arrays as one gzip-compressed, base64 block and the table to find them in it."""
    table, parts, offset = {}, [], 0
    for name, a in arrays.items():
        a = np.ascontiguousarray(a)
        pad = -offset % 8                      # typed arrays need aligned offsets
        parts.append(b"\0" * pad)
        offset += pad
        table[name] = {"dtype": a.dtype.name, "shape": list(a.shape), "offset": offset,
                       "bytes": a.nbytes}
        parts.append(a.astype(a.dtype.newbyteorder("<"), copy=False).tobytes())
        offset += a.nbytes
    # zlib's default level: much faster than 9 (the player is on the workflow's critical
    # path) for a slightly larger page.
    data = gzip.compress(b"".join(parts), compresslevel=6, mtime=0)
    return base64.b64encode(data).decode("ascii"), table


def _script_json(value) -> str:
    """JSON that cannot end the <script> element it sits in."""
    return json.dumps(value, separators=(",", ":")).replace("</", "<\\/")


def build_player(animation: dict, *, k: int = settings.block_defaults("player")["weights"],
                 cameras: Sequence = (),
                 image: Callable[[str, int], np.ndarray] | None = None,
                 truth: np.ndarray | None = None, image_width: int = 400,
                 quality: int = 60, threads: int = 1,
                 progress: Callable[[str], None] | None = None) -> tuple[str, dict]:
    """The player page of a cage animation.

    Parameters
    ----------
    animation : dict
        As :func:`cagetrack.export.animation.read_animation` returns it.
    k : int, keyword-only
        Weights kept per vertex (:func:`compress_weights`; the setting
        ``player.weights``).
    cameras : list of cagetrack cameras, keyword-only
        Views to look through (may be empty).
    image : callable or None, keyword-only
        ``image(camera_name, frame)`` -> (h, w, 3) RGB picture; None for no pictures.
    truth : (F, m, 3) float or None, keyword-only
        Input mesh of every frame, scene units; colours the mesh by per-vertex error.
    image_width : int, keyword-only
        Width of the embedded pictures, pixels (crops at the same scale).
    quality : int, keyword-only
        JPEG quality of the pictures.
    threads, progress : keyword-only
        As :func:`camera_views`.

    Returns
    -------
    page : str
        The page's HTML.
    stats : dict
        ``k``, ``bytes``, ``image_bytes``, ``diagonal`` (scene units) and the compression's
        regeneration error ``rms`` and ``max`` (scene units) against the full H.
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
    full = vertex_positions(H, cages)
    rest = H @ rest_cage
    diagonal = float(np.linalg.norm(rest.max(axis=0) - rest.min(axis=0)))
    error = regeneration_error(full, indices, q, scale, cages)
    vertex_type = np.uint16 if m <= 65536 else np.uint32
    arrays = {"indices": indices, "weights": q, "cages": cages,
              "rest": rest_cage.astype(np.float32),
              "faces": faces.astype(vertex_type),
              "edges": unique_edges(faces).astype(vertex_type),
              "cage_edges": unique_edges(animation["cage/faces"]).astype(np.uint16)}
    vertex_error = None
    if truth is not None:
        truth = np.asarray(truth, dtype=np.float64)
        if truth.shape != full.shape:
            raise ValueError(f"truth must be {full.shape}, got {truth.shape}")
        d = np.linalg.norm(full - truth, axis=2)
        # The colour scale tops out at the 99.9th percentile: a few outliers would
        # otherwise wash every other vertex out to the bottom colour. 32 levels, stored
        # as differences from the previous frame (mod 256), which compress well.
        top = float(np.quantile(d, 0.999)) or 1.0
        level = np.rint(np.clip(d / top, 0, 1) * ERROR_LEVELS).astype(np.int16)
        arrays["vertex_error"] = np.diff(level, axis=0, prepend=0).astype(np.uint8)
        vertex_error = {"top": top, "levels": ERROR_LEVELS,
                        "rms": float(np.sqrt(np.mean(d ** 2))),
                        "max": float(d.max()),
                        "frame_rms": np.sqrt(np.mean(d ** 2, axis=1)).tolist()}
    data, table = _pack(arrays)
    views = camera_views(cameras, frames.tolist(), full, image, image_width=image_width,
                         quality=quality, threads=threads, progress=progress)
    # low, high: the box of the whole motion; figure: the largest frame's diagonal.
    figure = np.linalg.norm(full.max(axis=1) - full.min(axis=1), axis=1).max()
    meta = {"format": FORMAT, "format_version": FORMAT_VERSION,
            "capture": animation.get("capture", ""), "fps": float(animation["fps"]),
            "units": animation.get("units", "m"), "up": animation.get("up", "y"),
            "frames": frames.tolist(), "vertices": m, "cage_vertices": n, "k": q.shape[1],
            "scale": scale, "diagonal": diagonal, "low": full.min(axis=(0, 1)).tolist(),
            "high": full.max(axis=(0, 1)).tolist(), "figure": float(figure),
            "compression_error": error, "vertex_error": vertex_error, "arrays": table,
            "cameras": views}
    page = render("player.html", title=f"cagetrack player: {meta['capture']}",
                  meta=Markup(_script_json(meta)), data=data)
    image_bytes = sum(len(v.get("full", "")) + sum(map(len, v.get("crops", ())))
                      for v in views)
    stats = {"k": q.shape[1], "bytes": len(page.encode("utf-8")), "image_bytes": image_bytes,
             "diagonal": diagonal, **error}
    return page, stats
