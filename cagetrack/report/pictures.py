"""The player's camera pictures, made from the capture alone (the player_pictures stage).

Every frame's image of every camera is read once and downscaled once (area
interpolation) to the size the player page shows it (:func:`shown_size`), then stored
losslessly, as PNG, in one HDF5 file (layout ``schemas/player_pictures.yaml``). The
player reads them back (:class:`PictureFile`) and cuts each frame's crop from them, so
that decoding the capture's full-size images is not left to the end of the workflow.
"""

from __future__ import annotations

import os
from collections.abc import Callable, Sequence
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import cv2
import h5py
import numpy as np

from cagetrack.errors import InputError
from cagetrack.io import h5store
from cagetrack.report.player_data import in_order
from cagetrack.report.player_views import IMAGE_WIDTH, downscaled, shown_size

_FORMAT = "player_pictures"
_FORMAT_VERSION = 1

# zlib's fastest level, and one PNG filter (each row less the row above) instead of the
# encoder's choice per row: on crane's 400 x 300 pictures 3.7 ms a picture instead of
# 6.9, for 87 KB instead of 90 (OpenCV before 4.8 has no filter option: its default).
_PNG_OPTIONS = [cv2.IMWRITE_PNG_COMPRESSION, 1] + (
    [cv2.IMWRITE_PNG_FILTER, cv2.IMWRITE_PNG_FILTER_UP]
    if hasattr(cv2, "IMWRITE_PNG_FILTER") else [])


def _png(picture: np.ndarray) -> np.ndarray:
    """PNG bytes of an 8-bit RGB or grey picture, as uint8 (fast, lossless)."""
    bgr = picture
    if picture.ndim == 3 and picture.shape[2] == 3:
        bgr = cv2.cvtColor(picture, cv2.COLOR_RGB2BGR)
    ok, data = cv2.imencode(".png", bgr, _PNG_OPTIONS)
    if not ok:
        raise ValueError(f"cannot encode a {picture.shape} picture as PNG")
    return data.reshape(-1)


def write_pictures(path: str | os.PathLike, cameras: Sequence, frames: Sequence[int],
                   image: Callable[[str, int], np.ndarray], *,
                   image_width: int = IMAGE_WIDTH, threads: int = 1,
                   progress: Callable[[str], None] | None = None) -> dict:
    """Write every frame's picture of every camera at the size shown, atomically.

    Parameters
    ----------
    path : str or os.PathLike
        The file to write (``player_pictures.h5``).
    cameras : list of cagetrack cameras
        With ``name``, ``width``, ``height``.
    frames : list of int
        Frame numbers, F of them.
    image : callable
        ``image(camera_name, frame)`` -> (h, w, c) picture at the camera's size, uint8
        or float in [0, 1], RGB (c = 3) or grey (c = 1).
    image_width : int, keyword-only
        Width the pictures are shown at (:func:`shown_size`).
    threads : int, keyword-only
        Pictures read and downscaled at once (the decoders release the GIL).
    progress : callable or None, keyword-only
        Called with a line after each camera's pictures.

    Returns
    -------
    dict
        ``pictures`` (how many) and ``bytes`` (of their PNG data).
    """
    frames = [int(f) for f in frames]
    stats = {"pictures": 0, "bytes": 0}
    with h5store.create(path, _FORMAT, _FORMAT_VERSION) as f, \
            ThreadPoolExecutor(max(1, threads)) as pool:
        f.attrs["image_width"] = int(image_width)
        f["frames"] = np.asarray(frames, dtype=np.int64)
        f["cameras"] = [c.name for c in cameras]
        f["sizes"] = np.array([shown_size(c.width, c.height, image_width) for c in cameras],
                              dtype=np.int64).reshape(-1, 2)
        png = f.create_dataset("png", shape=(len(cameras), len(frames)),
                               dtype=h5py.vlen_dtype(np.uint8))
        for i, cam in enumerate(cameras):
            size = shown_size(cam.width, cam.height, image_width)

            def encoded(frame: int, cam=cam, size=size) -> np.ndarray:
                return _png(downscaled(image(cam.name, frame), size))

            for j, data in enumerate(in_order(pool, encoded, frames, 2 * max(1, threads))):
                png[i, j] = data
                stats["pictures"] += 1
                stats["bytes"] += data.size
            if progress is not None:
                progress(f"camera {cam.name}: {len(frames)} pictures ({i + 1} of "
                         f"{len(cameras)} cameras)")
    return stats


class PictureFile:
    """The pictures of :func:`write_pictures`, read back one at a time.

    Parameters
    ----------
    path : str or os.PathLike

    Attributes
    ----------
    image_width : int
        The width they were made for.
    frames : list of int
    cameras : list of str

    Raises
    ------
    InputError
        If the file is not a pictures file of this version.
    """

    def __init__(self, path: str | os.PathLike):
        self.path = Path(path)
        self._file = h5store.open_checked(path, _FORMAT)
        self.image_width = int(self._file.attrs["image_width"])
        self.frames = [int(f) for f in self._file["frames"][:]]
        self.cameras = [c.decode() if isinstance(c, bytes) else str(c)
                        for c in self._file["cameras"][:]]
        self._row = {name: i for i, name in enumerate(self.cameras)}
        self._column = {frame: j for j, frame in enumerate(self.frames)}
        self._sizes = self._file["sizes"][:]

    def size(self, camera: str) -> tuple[int, int]:
        """(width, height) of ``camera``'s pictures, pixels."""
        if camera not in self._row:
            raise InputError(self.path, f"has no pictures of camera {camera}")
        w, h = self._sizes[self._row[camera]]
        return int(w), int(h)

    def image(self, camera: str, frame: int) -> np.ndarray:
        """``camera``'s picture of ``frame``: (h, w, c) uint8, RGB (c = 3) or grey."""
        i, j = self._index(camera, frame)
        data = self._file["png"][i, j]
        picture = cv2.imdecode(np.asarray(data, dtype=np.uint8), cv2.IMREAD_UNCHANGED)
        if picture is None:
            raise InputError(self.path, f"camera {camera}, frame {frame}: not a PNG picture")
        if picture.ndim == 2:
            return picture[:, :, None]
        return cv2.cvtColor(picture, cv2.COLOR_BGR2RGB)

    def _index(self, camera: str, frame: int) -> tuple[int, int]:
        if camera not in self._row:
            raise InputError(self.path, f"has no pictures of camera {camera}")
        if int(frame) not in self._column:
            raise InputError(self.path, f"has no pictures of frame {frame}")
        return self._row[camera], self._column[int(frame)]

    def close(self) -> None:
        self._file.close()

    def __enter__(self) -> PictureFile:
        return self

    def __exit__(self, *exc) -> None:
        self.close()
