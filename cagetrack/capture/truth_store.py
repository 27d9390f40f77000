"""A track capture's ground truth, checked, as one file (``schemas/ground_truth.yaml``).

The check_truth stage writes it while it checks each mesh, so the stages that read every
frame's ground truth (the player) read one array instead of parsing every mesh again.
"""

from __future__ import annotations

import os
from collections.abc import Iterable

import numpy as np

from cagetrack.errors import InputError
from cagetrack.io import h5store

FORMAT = "ground_truth"
FORMAT_VERSION = 1


def write_truth(path: str | os.PathLike, frames: list[int], meshes: Iterable[np.ndarray],
                vertices: int) -> None:
    """Write the ground truth of ``frames`` atomically, one frame at a time.

    Parameters
    ----------
    path : str or os.PathLike
    frames : list of int
        Frame numbers, F of them.
    meshes : iterable of (m, 3) float arrays, scene units
        Each frame's positions, in ``frames`` order (e.g. a generator: a long sequence is
        never whole in memory).
    vertices : int
        ``m``, the template's vertex count.
    """
    with h5store.create(path, FORMAT, FORMAT_VERSION) as f:
        f["frames"] = np.asarray(frames, dtype=np.int64)
        data = f.create_dataset("vertices", shape=(len(frames), vertices, 3),
                                dtype=np.float64, chunks=(1, vertices, 3))
        count = 0
        for k, mesh in enumerate(meshes):
            data[k] = mesh
            count = k + 1
        if count != len(frames):
            raise ValueError(f"{count} meshes for {len(frames)} frames")


def read_truth(path: str | os.PathLike, frames: Iterable[int] | None = None) -> np.ndarray:
    """The ground truth of ``frames`` (all by default): (F, m, 3) float64, scene units."""
    with h5store.open_checked(path, FORMAT) as f:
        if frames is None:
            return f["vertices"][:]
        have = {int(frame): k for k, frame in enumerate(f["frames"][:])}
        wanted = [int(frame) for frame in frames]
        missing = [frame for frame in wanted if frame not in have]
        if missing:
            raise InputError(path, f"has no frame {missing[0]}")
        rows = np.array([have[frame] for frame in wanted], dtype=np.int64)
        unique = np.unique(rows)              # h5py reads increasing indices only
        return f["vertices"][unique][np.searchsorted(unique, rows)]
