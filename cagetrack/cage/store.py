"""Fitted cage sequences (``schemas/cages.yaml``): one file per chunk of frames."""

from __future__ import annotations

import os

import numpy as np

from cagetrack.io import h5store

FORMAT = "cages"
FORMAT_VERSION = 1


def write_cages(path: str | os.PathLike, frames: list[int], cages: np.ndarray,
                parameters: dict) -> None:
    """Write fitted cages, (F, n, 3) float64 scene units, for ``frames``, atomically."""
    cages = np.asarray(cages, dtype=np.float64)
    if cages.ndim != 3 or cages.shape[0] != len(frames) or cages.shape[2] != 3:
        raise ValueError(f"cages must be ({len(frames)}, n, 3), got {cages.shape}")
    with h5store.create(path, FORMAT, FORMAT_VERSION) as f:
        f["frames"] = np.asarray(frames, dtype=np.int64)
        f["cages"] = cages
        h5store.put_json(f, "parameters", parameters)


def read_cages(path: str | os.PathLike) -> tuple[np.ndarray, np.ndarray]:
    """``(frames (F,) int64, cages (F, n, 3) float64)`` from a file of :func:`write_cages`."""
    with h5store.open_checked(path, FORMAT) as f:
        return f["frames"][:], f["cages"][:]


def read_cage_parameters(path: str | os.PathLike) -> dict:
    """The ``parameters`` a file of :func:`write_cages` was written with."""
    with h5store.open_checked(path, FORMAT) as f:
        return h5store.get_json(f, "parameters")
