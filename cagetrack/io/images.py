"""Image and mask files through OpenImageIO (PNG, JPEG, TIFF, EXR; 8, 16 bit and float).

Arrays are row-major ``(height, width, channels)`` with channels in file order (RGB),
unlike OpenCV's BGR.
"""

from __future__ import annotations

import os
from pathlib import Path

import functools
import importlib

import numpy as np

from cagetrack.errors import InputError
from cagetrack.io.atomic import atomic_path

_NO_FLOAT = {".png", ".jpg", ".jpeg"}  # formats without float pixels: floats go to 8 bit
_TYPES = {np.dtype(np.uint8): "uint8", np.dtype(np.uint16): "uint16",
          np.dtype(np.float32): "float"}


@functools.cache
def _oiio():
    """OpenImageIO, imported when first needed: checking PNG headers
    (:func:`check_image`) needs none of it."""
    return importlib.import_module("OpenImageIO")


@functools.cache
def _unassociated():
    """The read configuration that keeps colour with alpha as stored (not premultiplied
    by alpha), so that an RGBA PNG's colour channels read back unchanged."""
    spec = _oiio().ImageSpec()
    spec.attribute("oiio:UnassociatedAlpha", 1)
    return spec


def read_image(path: str | os.PathLike, *, expect_size: tuple[int, int] | None = None,
               dtype: type = np.float32) -> np.ndarray:
    """Read an image as floats in [0, 1], or as 8-bit pixels.

    Integer pixels are scaled by their type's maximum (255, 65535); float pixels (EXR,
    float TIFF) are clipped to [0, 1]. Colour images keep their first three channels (alpha
    and extra channels are dropped); grey images (with or without alpha) give one channel.

    Parameters
    ----------
    path : str or os.PathLike
    expect_size : (width, height), optional
        Required image size in pixels.
    dtype : np.float32 or np.uint8, keyword-only
        uint8: the pixels in 0-255 (OpenImageIO's conversion from other types), for
        pictures to show; half the time of floats on an 8-bit PNG.

    Returns
    -------
    (h, w, c) ``dtype``, c = 1 (grey) or 3 (colour).

    Raises
    ------
    InputError
        If the file is missing or unreadable (OpenImageIO's message, first line), or its
        size differs from ``expect_size`` ("image is WxH, expected W'xH'").
    """
    dtype = np.dtype(dtype)
    if dtype not in (np.float32, np.uint8):
        raise ValueError(f"dtype must be float32 or uint8, got {dtype}")
    path = Path(path)
    if not path.is_file():
        raise InputError(path, "image file not found")
    inp = _oiio().ImageInput.open(str(path), _unassociated())
    if inp is None:
        raise InputError(path, f"cannot read image ({_first_line(_oiio().geterror())})")
    try:
        spec = inp.spec()
        if expect_size is not None and (spec.width, spec.height) != tuple(expect_size):
            raise InputError(path, f"image is {spec.width}x{spec.height}, expected "
                                   f"{expect_size[0]}x{expect_size[1]}")
        channels = 3 if spec.nchannels >= 3 else 1
        pixels = inp.read_image(0, 0, 0, channels, _TYPES[dtype])
        if pixels is None:
            raise InputError(path, f"cannot read image ({_first_line(inp.geterror())})")
    finally:
        inp.close()
    pixels = np.asarray(pixels, dtype=dtype).reshape(spec.height, spec.width, channels)
    return pixels if dtype == np.uint8 else np.clip(pixels, 0.0, 1.0)


_PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
_PNG_END = b"\x00\x00\x00\x00IEND\xaeB`\x82"


def check_image(path: str | os.PathLike, *, expect_size: tuple[int, int]) -> None:
    """Check an image file's header, and for PNG that it is complete, without decoding it.

    PNG files are checked by hand (signature, IHDR size, the IEND chunk closing the file:
    a truncated or overwritten file fails); other formats through OpenImageIO's header.
    About 30 us a PNG: the whole capture is checked before any expensive stage.

    Raises
    ------
    InputError
        Missing, unreadable, not an image, truncated, or not ``expect_size`` (w, h) pixels.
    """
    path = Path(path)
    try:
        with open(path, "rb") as fh:
            head = fh.read(24)
            if head[:8] == _PNG_SIGNATURE:
                fh.seek(-12, os.SEEK_END)
                tail = fh.read(12)
                if head[12:16] != b"IHDR" or tail != _PNG_END:
                    raise InputError(path, "PNG file is truncated or damaged")
                size = (int.from_bytes(head[16:20], "big"), int.from_bytes(head[20:24], "big"))
            else:
                size = None
    except FileNotFoundError:
        raise InputError(path, "image file not found") from None
    except OSError as exc:
        raise InputError(path, f"cannot read image ({exc.strerror or exc})") from None
    if size is None:
        inp = _oiio().ImageInput.open(str(path))
        if inp is None:
            raise InputError(path, f"cannot read image ({_first_line(_oiio().geterror())})")
        size = (inp.spec().width, inp.spec().height)
        inp.close()
    if size != tuple(expect_size):
        raise InputError(path, f"image is {size[0]}x{size[1]}, expected "
                               f"{expect_size[0]}x{expect_size[1]}")


def read_mask(path: str | os.PathLike, *, expect_size: tuple[int, int] | None = None,
              threshold: float = 0.5) -> np.ndarray:
    """Read a mask image: its first channel above ``threshold`` (on the [0, 1] scale).

    Returns
    -------
    (h, w) bool

    Raises
    ------
    InputError
        As :func:`read_image`.
    """
    return read_image(path, expect_size=expect_size)[:, :, 0] > threshold


def write_image(path: str | os.PathLike, array: np.ndarray) -> None:
    """Write an image atomically; the format follows the suffix.

    uint8 is written as 8 bit, uint16 as 16 bit, bool as 8 bit 0/255. Floats (nominally in
    [0, 1]) are written as 32-bit float, except to PNG and JPEG, which get 8 bit (clipped,
    rounded). JPEG stores 16-bit input as 8 bit.

    Parameters
    ----------
    path : str or os.PathLike
    array : (h, w) or (h, w, c) array, c in 1..4; bool, uint8, uint16 or float

    Raises
    ------
    ValueError
        For other shapes or dtypes, or a format OpenImageIO has no writer for.
    OSError
        If writing fails.
    """
    path = Path(path)
    array = np.asarray(array)
    if array.ndim == 2:
        array = array[:, :, None]
    if array.ndim != 3 or not 1 <= array.shape[2] <= 4:
        raise ValueError(f"image must be (h, w) or (h, w, c) with c in 1..4, "
                         f"got {array.shape}")
    if array.dtype == bool:
        array = array.astype(np.uint8) * np.uint8(255)
    elif array.dtype.kind == "f":
        array = array.astype(np.float32)
        if path.suffix.lower() in _NO_FLOAT:
            array = np.round(np.clip(array, 0.0, 1.0) * 255.0).astype(np.uint8)
    if array.dtype not in _TYPES:
        raise ValueError(f"image dtype must be bool, uint8, uint16 or float, "
                         f"got {array.dtype}")
    h, w, c = array.shape
    with atomic_path(path) as tmp:
        oiio = _oiio()
        out = oiio.ImageOutput.create(str(tmp))
        if out is None:
            raise ValueError(f"{path}: cannot write image ({_first_line(oiio.geterror())})")
        spec = oiio.ImageSpec(w, h, c, _TYPES[array.dtype])
        spec.attribute("oiio:UnassociatedAlpha", 1)
        # zlib level 3 instead of 6: 2x faster for a 1600x1200 frame, files ~25% larger.
        spec.attribute("png:compressionLevel", 3)
        ok = out.open(str(tmp), spec) and out.write_image(np.ascontiguousarray(array))
        message = _first_line(out.geterror())
        out.close()
        if not ok:
            raise OSError(f"{path}: cannot write image ({message})")


def _first_line(message: str) -> str:
    lines = [line.strip() for line in message.splitlines() if line.strip()]
    return lines[0] if lines else "unknown error"
