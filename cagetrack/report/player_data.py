"""The player's data, made a block of frames at a time: the figures of the whole motion
(box, depth ranges, errors and their colour scale) and the packed arrays of the page."""

from __future__ import annotations

import base64
import json
import zlib
from collections import deque
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import ThreadPoolExecutor

import numpy as np

from cagetrack.report.player_views import Seen
from cagetrack.report.player_weights import compressed_positions, vertex_positions
from cagetrack.rig.skin import RegenerationError

ERROR_LEVELS = 31  # colours of the per-vertex error (0 .. 31)


def in_order(pool: ThreadPoolExecutor, fn: Callable, items: Sequence, ahead: int) -> Iterator:
    """``fn`` of each item, in order, computed on ``pool`` at most ``ahead`` items in
    advance (so that finished results do not pile up)."""
    pending: deque = deque()
    for item in items:
        pending.append(pool.submit(fn, item))
        if len(pending) > ahead:
            yield pending.popleft().result()
    while pending:
        yield pending.popleft().result()


class Largest:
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


class Packed:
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

    # Larger arrays are compressed this many bytes of rows at a time: their bytes, the
    # compressed bytes and their text are never whole in memory.
    PIECE = 1 << 20

    def write(self, name: str, array: np.ndarray) -> None:
        """Array ``name``, or its next rows (C order), after the arrays before it."""
        entry = self.table[name]
        a = np.ascontiguousarray(array)
        rows = max(1, self.PIECE // max(1, a[:1].nbytes)) if a.ndim else 1
        if a.ndim and a.shape[0] > rows:
            for s in range(0, a.shape[0], rows):
                self.write(name, a[s:s + rows])
            return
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


def script_json(value) -> str:
    """JSON that cannot end the <script> element it sits in."""
    return json.dumps(value, separators=(",", ":")).replace("</", "<\\/")


def motion_figures(H, cages, frames, blocks, compressed, cameras, truth, scratch) -> dict:
    """What the page says of every frame, gathered a block of frames at a time.

    Returns
    -------
    dict
        ``low``, ``high`` (the box of the whole motion, lists), ``figure`` (the largest
        frame's diagonal), ``compression`` (rms and max of the compressed weights'
        regeneration), ``seen`` (a :class:`Seen` per camera), ``vertex_error`` (None
        without ``truth``; else ``top``, ``levels``, ``rms``, ``max``, ``frame_rms``),
        the per-vertex errors (b, m) float64 of every block written to ``scratch``.
    """
    motion = Motion(frames.size, H.shape[0], cameras, truth is not None, scratch)
    for block in blocks:
        # A block's arrays are a function's locals: freed before the next block's are
        # made, so that one block is held at a time.
        _add_block(motion, H, cages[block], frames[block], compressed, truth)
    return motion.result()


def _add_block(motion: Motion, H, cages, frames, compressed, truth) -> None:
    full = vertex_positions(H, cages)
    motion.add_regeneration(full, compressed_positions(*compressed, cages))
    if truth is not None:
        expected = np.asarray(truth(frames), dtype=np.float64)
        if expected.shape != full.shape:
            raise ValueError(f"truth of frames {frames[0]}-{frames[-1]} must be "
                             f"{full.shape}, got {expected.shape}")
        motion.add_error(expected, full)


class Motion:
    """The figures of :func:`motion_figures`, given a block of frames at a time.

    Parameters
    ----------
    frames, vertices : int
        F and m, the size of the whole motion.
    cameras : list of cagetrack cameras
    errors : bool
        Whether the per-vertex errors against the input meshes are measured
        (:meth:`add_error` after each block's :meth:`add_regeneration`).
    scratch : binary file
        Where each block's per-vertex errors (b, m) float64 are written, in order.
    """

    def __init__(self, frames: int, vertices: int, cameras: Sequence, errors: bool, scratch):
        self.low, self.high, self.figure = np.full(3, np.inf), np.full(3, -np.inf), -np.inf
        self.compression = RegenerationError(frames, vertices)
        self.seen = [Seen(cam) for cam in cameras]
        self.scratch = scratch
        self.errors = RegenerationError(frames, vertices) if errors else None
        # The colour scale tops out at the 99.9th percentile: a few outliers would
        # otherwise wash every other vertex out to the bottom colour.
        self.largest = Largest(frames * vertices, 0.999) if errors else None
        self.frame_rms: list[float] = []

    def add_regeneration(self, full: np.ndarray, compressed: np.ndarray) -> None:
        """The next frames' full and compressed regenerations, (b, m, 3) each."""
        self.compression.add(full, compressed)
        self.low = np.minimum(self.low, full.min(axis=(0, 1)))
        self.high = np.maximum(self.high, full.max(axis=(0, 1)))
        self.figure = max(self.figure, float(np.linalg.norm(
            full.max(axis=1) - full.min(axis=1), axis=1).max()))
        points = full.reshape(-1, 3)
        for camera in self.seen:
            camera.add(points)

    def add_error(self, expected: np.ndarray, full: np.ndarray) -> None:
        """The same frames' input meshes and full regeneration, (b, m, 3) each."""
        d = self.errors.add(expected, full)
        self.largest.add(d)
        self.frame_rms += np.sqrt(np.mean(d ** 2, axis=1)).tolist()
        d.tofile(self.scratch)

    def result(self) -> dict:
        """The figures of :func:`motion_figures`, once every frame is in."""
        vertex_error = None
        if self.errors is not None:
            vertex_error = {"top": self.largest.quantile() or 1.0, "levels": ERROR_LEVELS,
                            **self.errors.result(), "frame_rms": self.frame_rms}
        return {"low": self.low.tolist(), "high": self.high.tolist(), "figure": self.figure,
                "compression": self.compression.result(), "seen": self.seen,
                "vertex_error": vertex_error}
