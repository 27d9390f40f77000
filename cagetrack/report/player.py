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
import json
import os
import tempfile
import zlib
from collections import deque
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import ThreadPoolExecutor

import numpy as np
from markupsafe import Markup

from cagetrack import settings
from cagetrack.coords.deform import frame_blocks
from cagetrack.geom.mesh import unique_edges
from cagetrack.io.atomic import atomic_path
from cagetrack.report.datauri import jpeg_data_uri
from cagetrack.report.templates import render
from cagetrack.rig.skin import RegenerationError, skin_weights, skinned_positions
from cagetrack.rig.skin import regeneration_error as skin_error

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
    seen = _Seen(camera)
    seen.add(points)
    return seen.rect(margin)


class _Seen:
    """What a camera sees of a moving subject, its points given a block at a time: the
    depth range of those in front of it and the box of their projections."""

    def __init__(self, camera):
        self.camera = camera
        self.depth = [np.inf, -np.inf]
        self.lo, self.hi = np.full(2, np.inf), np.full(2, -np.inf)

    def add(self, points: np.ndarray) -> None:
        """Add (p, 3) points, scene units."""
        depth = self.camera.depth(points)
        ahead = depth > 0
        if ahead.any():
            self.depth = [min(self.depth[0], float(depth[ahead].min())),
                          max(self.depth[1], float(depth[ahead].max()))]
            uv = self.camera.project(points[ahead])
            self.lo = np.minimum(self.lo, uv.min(axis=0))
            self.hi = np.maximum(self.hi, uv.max(axis=0))

    def near_far(self) -> tuple[float, float]:
        """The clip planes' depths: half the nearest, twice the farthest (0.01 and 100
        when nothing is in front)."""
        if self.depth[0] > self.depth[1]:
            return 0.01, 100.0
        return 0.5 * self.depth[0], 2.0 * self.depth[1]

    def rect(self, margin: float) -> tuple[int, int, int, int]:
        """:func:`subject_rect` of the points added."""
        if not (self.lo <= self.hi).all():
            return 0, 0, 0, 0
        size = np.array([self.camera.width, self.camera.height])
        pad = (self.hi - self.lo) * margin + 1.0
        lo = np.clip(np.floor(self.lo - pad), 0, size).astype(int)
        hi = np.clip(np.ceil(self.hi + pad), 0, size).astype(int)
        return int(lo[0]), int(lo[1]), int(hi[0]), int(hi[1])


def _camera_view(seen: _Seen, frames: Sequence[int],
                 image: Callable[[str, int], np.ndarray] | None, image_width: int,
                 quality: int) -> tuple[dict, Callable[[int], str] | None]:
    """A camera's view for the page and the function that makes a frame's crop.

    The view has ``name``, ``width``, ``height``, ``clip`` (4 x 4 row-major list),
    ``center`` (optical centre, scene units), and with pictures ``full`` (data URI of the
    first frame's picture, ``image_width`` wide), ``crop_at`` (x, y: where the crops go in
    it, its pixels) and, when the subject is nowhere in the picture, ``crops`` = [].
    The crop function gives a frame's data URI of the subject's rectangle at the same
    scale; None without pictures or without a rectangle.
    """
    cam = seen.camera
    near, far = seen.near_far()
    view = {"name": cam.name, "width": cam.width, "height": cam.height,
            "clip": camera_clip_matrix(cam, near, far).tolist(),
            "center": cam.center.tolist()}
    if image is None:
        return view, None
    s = min(1.0, image_width / cam.width)
    full = np.maximum(1, np.rint(np.array([cam.width, cam.height]) * s)).astype(int)
    x0, y0, x1, y1 = seen.rect(0.1)
    # Where the crop goes in the downscaled picture, and its size there: the page pastes
    # each frame's crop into the first frame's picture.
    at = np.minimum(np.rint(np.array([x0, y0]) * s).astype(int), full - 1)
    size = np.clip(np.rint(np.array([x1 - x0, y1 - y0]) * s).astype(int), 1, full - at)
    view["crop_at"] = at.tolist()
    # One extra read of the first frame: holding every frame's full picture would take
    # gigabytes on a real capture.
    view["full"] = jpeg_data_uri(image(cam.name, frames[0]), tuple(full), quality)

    if x1 <= x0 or y1 <= y0:
        view["crops"] = []
        return view, None

    def crop(frame: int) -> str:
        return jpeg_data_uri(image(cam.name, frame)[y0:y1, x0:x1], tuple(size), quality)

    return view, crop


def _in_order(pool: ThreadPoolExecutor, fn: Callable, items: Sequence, ahead: int) -> Iterator:
    """``fn`` of each item, in order, computed on ``pool`` at most ``ahead`` items in
    advance (so that finished results do not pile up)."""
    pending: deque = deque()
    for item in items:
        pending.append(pool.submit(fn, item))
        if len(pending) > ahead:
            yield pending.popleft().result()
    while pending:
        yield pending.popleft().result()


class _Largest:
    """The largest values among many given a block at a time, enough of them for
    ``np.quantile(all, q)`` (its default, linear method) to the last bit.

    Parameters
    ----------
    n : int
        How many values, >= 1.
    q : float
        The quantile, in [0, 1].
    """

    def __init__(self, n: int, q: float):
        self.virtual = (n - 1) * np.float64(q)          # numpy's own operations
        self.below = n - 1 if self.virtual >= n - 1 else int(np.floor(self.virtual))
        self.keep = n - self.below                      # the sorted values below..n-1
        self.values = np.empty(0)

    def add(self, values: np.ndarray) -> None:
        both = np.concatenate([self.values, np.ravel(values)])
        if both.size > self.keep:
            both = np.partition(both, both.size - self.keep)[-self.keep:]
        self.values = both

    def quantile(self) -> float:
        """The quantile, once every value is in."""
        kept = np.sort(self.values)
        if self.keep == 1:                             # q = 1, or a single value
            return float(kept[0])
        a, b = kept[0], kept[1]
        gamma = self.virtual - np.floor(self.virtual)
        diff = b - a
        return float(b - diff * (1 - gamma) if gamma >= 0.5 else a + diff * gamma)


class _Packed:
    """The page's arrays as one gzip-compressed, base64 block, written as they come.

    ``table`` (known from the arrays' dtypes and shapes before any byte) says where each
    array lies in the uncompressed block; :meth:`write` takes the arrays' bytes in the
    table's order, :meth:`close` ends the block. The text written is
    ``base64(gzip.compress(block, 6, mtime=0))`` of the whole block, piece by piece.
    """

    def __init__(self, specs: dict[str, tuple[np.dtype, tuple]], out: Callable[[str], None]):
        self.table, offset = {}, 0
        for name, (dtype, shape) in specs.items():
            dtype = np.dtype(dtype)
            offset += -offset % 8                      # typed arrays need aligned offsets
            size = int(np.prod(shape, dtype=np.int64)) * dtype.itemsize
            self.table[name] = {"dtype": dtype.name, "shape": [int(d) for d in shape],
                                "offset": offset, "bytes": size}
            offset += size
        self.at, self.out = 0, out
        # zlib's default level: much faster than 9 (the player is on the workflow's
        # critical path) for a slightly larger page.
        self.zip = zlib.compressobj(6, zlib.DEFLATED, 31)
        self.rest = b""

    def write(self, name: str, array: np.ndarray) -> None:
        """Array ``name``, or its next rows (C order), after the arrays before it."""
        entry = self.table[name]
        a = np.ascontiguousarray(array)
        data = a.astype(a.dtype.newbyteorder("<"), copy=False).tobytes()
        start = max(self.at, entry["offset"])
        if not (self.at <= entry["offset"] + entry["bytes"] and self.at >= entry["offset"] - 7
                and start + len(data) <= entry["offset"] + entry["bytes"]):
            raise ValueError(f"{name}: {len(data)} bytes at {self.at} do not follow the "
                             f"table ({entry})")
        self._put(b"\0" * (start - self.at) + data)

    def close(self) -> None:
        """End the block (ValueError if an array is short)."""
        end = max((t["offset"] + t["bytes"] for t in self.table.values()), default=0)
        if self.at != end:
            raise ValueError(f"{self.at} bytes of the {end} the table holds")
        self._encode(self.zip.flush(), last=True)

    def _put(self, data: bytes) -> None:
        self.at += len(data)
        self._encode(self.zip.compress(data))

    def _encode(self, data: bytes, last: bool = False) -> None:
        data = self.rest + data
        cut = len(data) if last else len(data) - len(data) % 3
        self.rest = data[cut:]
        if cut:
            self.out(base64.b64encode(data[:cut]).decode("ascii"))


def _script_json(value) -> str:
    """JSON that cannot end the <script> element it sits in."""
    return json.dumps(value, separators=(",", ":")).replace("</", "<\\/")


def write_player(path: str | os.PathLike, animation: dict, *,
                 k: int = settings.block_defaults("player")["weights"],
                 cameras: Sequence = (), image: Callable[[str, int], np.ndarray] | None = None,
                 truth: Callable[[np.ndarray], np.ndarray] | None = None,
                 image_width: int = 400, quality: int = 60, threads: int = 1,
                 progress: Callable[[str], None] | None = None) -> dict:
    """Write the player page of a cage animation, atomically.

    The frames' meshes are regenerated a block of frames at a time
    (:func:`cagetrack.coords.deform.frame_blocks`) and the page is written as it is made,
    so that no more than a block of frames is held in memory: first what the page says
    of the whole motion (its box, the cameras' depth ranges, the errors), then the page
    (the error levels from a scratch file of the per-vertex errors, beside ``path``).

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
        ``image(camera_name, frame)`` -> (h, w, 3) RGB picture at the camera's size; None
        for views without pictures.
    truth : callable or None, keyword-only
        ``truth(frames)`` -> (b, m, 3) float, the input meshes of those b frame numbers
        (consecutive frames of the animation), scene units; colours the mesh by
        per-vertex error.
    image_width : int, keyword-only
        Width of the embedded full pictures, pixels (crops at the same scale).
    quality : int, keyword-only
        JPEG quality of the pictures.
    threads : int, keyword-only
        Pictures read and encoded at once (the decoders release the GIL).
    progress : callable or None, keyword-only
        Called with a line after each camera's pictures.

    Returns
    -------
    dict
        ``k``, ``bytes`` (the page's), ``image_bytes``, ``diagonal`` (scene units) and
        the compression's regeneration error ``rms`` and ``max`` (scene units) against
        the full H.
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
    specs = {name: (a.dtype, a.shape) for name, a in arrays.items()}
    if truth is not None:
        specs["vertex_error"] = (np.dtype(np.uint8), (frames.size, m))
    blocks = frame_blocks(frames.size, m)
    head, middle, tail = _template(f"cagetrack player: {animation.get('capture', '')}")
    written = {"bytes": 0, "image": 0}
    with atomic_path(path) as tmp, open(tmp, "wb") as out, \
            tempfile.TemporaryFile(dir=tmp.parent) as scratch:

        def put(text: str) -> None:
            data = text.encode("utf-8")
            out.write(data)
            written["bytes"] += len(data)

        motion = _motion(H, cages, frames, blocks, (indices, q, scale), cameras, truth,
                         scratch)
        packed = _Packed(specs, put)
        meta = {"format": FORMAT, "format_version": FORMAT_VERSION,
                "capture": animation.get("capture", ""), "fps": float(animation["fps"]),
                "units": animation.get("units", "m"), "up": animation.get("up", "y"),
                "frames": frames.tolist(), "vertices": m, "cage_vertices": n,
                "k": q.shape[1], "scale": scale, "diagonal": diagonal,
                "low": motion["low"], "high": motion["high"], "figure": motion["figure"],
                "compression_error": motion["compression"],
                "vertex_error": motion["vertex_error"], "arrays": packed.table}
        put(head)
        put(_script_json(meta)[:-1] + ',"cameras":[')
        with ThreadPoolExecutor(max(1, threads)) as pool:
            for i, seen in enumerate(motion["seen"]):
                view, crop = _camera_view(seen, frames.tolist(), image, image_width, quality)
                written["image"] += len(view.get("full", ""))
                text = _script_json(view)
                if crop is None:
                    put(("," if i else "") + text)
                    continue
                put(("," if i else "") + text[:-1] + ',"crops":[')
                for j, uri in enumerate(_in_order(pool, crop, frames.tolist(), 2 * threads)):
                    put(("," if j else "") + _script_json(uri))
                    written["image"] += len(uri)
                put("]}")
                if progress is not None:
                    progress(f"camera {seen.camera.name}: {frames.size} pictures ({i + 1} of "
                             f"{len(cameras)} cameras)")
        put("]}" + middle)
        for name, a in arrays.items():
            packed.write(name, a)
        if truth is not None:
            scratch.seek(0)
            top, previous = motion["vertex_error"]["top"], np.zeros(m, dtype=np.int16)
            for block in blocks:
                d = np.fromfile(scratch, dtype=np.float64,
                                count=(block.stop - block.start) * m).reshape(-1, m)
                level = np.rint(np.clip(d / top, 0, 1) * ERROR_LEVELS).astype(np.int16)
                # As differences from the previous frame (mod 256), which compress well.
                packed.write("vertex_error", np.diff(level, axis=0, prepend=previous[None])
                             .astype(np.uint8))
                previous = level[-1]
        packed.close()
        put(tail)
    return {"k": q.shape[1], "bytes": written["bytes"], "image_bytes": written["image"],
            "diagonal": diagonal, **motion["compression"]}


_META, _DATA = "@@cagetrack-player-meta@@", "@@cagetrack-player-data@@"


def _template(title: str) -> tuple[str, str, str]:
    """The page's text before its meta block, between its meta and data blocks, after
    its data block."""
    page = render("player.html", title=title, meta=Markup(_META), data=_DATA)
    head, rest = page.split(_META)
    middle, tail = rest.split(_DATA)
    return head, middle, tail


def _motion(H, cages, frames, blocks, compressed, cameras, truth, scratch) -> dict:
    """What the page says of every frame, gathered a block of frames at a time.

    Returns
    -------
    dict
        ``low``, ``high`` (the box of the whole motion, lists), ``figure`` (the largest
        frame's diagonal), ``compression`` (rms and max of the compressed weights'
        regeneration), ``seen`` (a :class:`_Seen` per camera), ``vertex_error`` (None
        without ``truth``; else ``top``, ``levels``, ``rms``, ``max``, ``frame_rms``),
        the per-vertex errors (b, m) float64 of every block written to ``scratch``.
    """
    m = H.shape[0]
    low, high, figure = np.full(3, np.inf), np.full(3, -np.inf), -np.inf
    compression = RegenerationError(frames.size, m)
    seen = [_Seen(cam) for cam in cameras]
    if truth is not None:
        errors = RegenerationError(frames.size, m)
        # The colour scale tops out at the 99.9th percentile: a few outliers would
        # otherwise wash every other vertex out to the bottom colour.
        largest = _Largest(frames.size * m, 0.999)
        frame_rms: list[float] = []
    for block in blocks:
        full = vertex_positions(H, cages[block])
        compression.add(full, compressed_positions(*compressed, cages[block]))
        low, high = np.minimum(low, full.min(axis=(0, 1))), np.maximum(high,
                                                                       full.max(axis=(0, 1)))
        figure = max(figure, float(np.linalg.norm(full.max(axis=1) - full.min(axis=1),
                                                  axis=1).max()))
        points = full.reshape(-1, 3)
        for camera in seen:
            camera.add(points)
        if truth is not None:
            expected = np.asarray(truth(frames[block]), dtype=np.float64)
            if expected.shape != full.shape:
                raise ValueError(f"truth of frames {frames[block][0]}-{frames[block][-1]} "
                                 f"must be {full.shape}, got {expected.shape}")
            d = errors.add(expected, full)
            largest.add(d)
            frame_rms += np.sqrt(np.mean(d ** 2, axis=1)).tolist()
            d.tofile(scratch)
    vertex_error = None
    if truth is not None:
        vertex_error = {"top": largest.quantile() or 1.0, "levels": ERROR_LEVELS,
                        **errors.result(), "frame_rms": frame_rms}
    return {"low": low.tolist(), "high": high.tolist(), "figure": figure,
            "compression": compression.result(), "seen": seen, "vertex_error": vertex_error}
