"""Frame lists: evenly spaced picks, chunks of a sequence, and their text form.

One implementation for every place that picks or names frames: the calibration frames of
the automatic weight, the frames the cage is built from, the overlay frames, and the
chunks the workflow splits a capture into.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np


def evenly_spaced_indices(length: int, count: int) -> np.ndarray:
    """Indices of ``count`` items spread evenly over ``length`` (all of them if fewer).

    Parameters
    ----------
    length : int
        Number of items, >= 1.
    count : int
        Number wanted, >= 1.

    Returns
    -------
    (k,) int64 array, increasing, k = min(count, length); first and last index included
    when ``count`` >= 2.
    """
    if count < 1 or length < 1:
        raise ValueError(f"need count >= 1 and length >= 1, got count={count}, length={length}")
    return np.unique(np.round(np.linspace(0, length - 1, min(count, length))).astype(np.int64))


def evenly_spaced(frames: Sequence[int], count: int) -> list[int]:
    """``count`` frame numbers spread evenly over ``frames`` (see evenly_spaced_indices)."""
    frames = list(frames)
    return [frames[i] for i in evenly_spaced_indices(len(frames), count)]


def chunked(frames: Sequence[int], size: int) -> list[list[int]]:
    """Consecutive runs of at most ``size`` frames of ``frames``, in order."""
    if size < 1:
        raise ValueError(f"chunk size must be >= 1, got {size}")
    frames = list(frames)
    return [frames[i : i + size] for i in range(0, len(frames), size)]


def format_frames(frames: Sequence[int]) -> str:
    """The shortest text :func:`parse_frames` reads back: ``[0, 1, 2, 5]`` -> ``"0-2,5"``."""
    parts: list[str] = []
    frames = list(frames)
    i = 0
    while i < len(frames):
        j = i
        while j + 1 < len(frames) and frames[j + 1] == frames[j] + 1:
            j += 1
        parts.append(str(frames[i]) if i == j else f"{frames[i]}-{frames[j]}")
        i = j + 1
    return ",".join(parts)


def parse_frames(text: str) -> list[int]:
    """``"0-24"`` -> [0, ..., 24]; ``"3"`` -> [3]; ``"1,4-5"`` -> [1, 4, 5]."""
    frames: list[int] = []
    for part in text.split(","):
        lo, _, hi = part.partition("-")
        frames += list(range(int(lo), int(hi or lo) + 1))
    return frames
