"""Exports of a fitted capture: the cage animation file and per-frame mesh sequences.

The cage animation (``schemas/cage_animation.yaml``) is the compact, reusable result: the
rig (H, rest cage, template connectivity) and the per-frame cage positions, so any
frame's mesh is ``H @ cages[k]`` without the capture. H is stored as float32 and
compressed; cage positions as float32 (well under a micrometre at human scale).
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from cagetrack.coords.deform import deform
from cagetrack.io import h5store
from cagetrack.io.meshio import write_mesh
from cagetrack.rig.store import Rig

FORMAT = "cage_animation"
FORMAT_VERSION = 2
_DATASETS = ("H", "cage/faces", "cage/rest", "template/faces", "frames", "cages")
SEQUENCE_FORMATS = ("obj", "ply")


def write_animation(path: str | os.PathLike, rig: Rig, frames: np.ndarray, cages: np.ndarray,
                    *, fps: float, name: str, units: str, up: str) -> None:
    """Write the cage animation file atomically.

    Parameters
    ----------
    path : str or os.PathLike
    rig : Rig
        H (m, n), the rest cage and both connectivities.
    frames : (F,) int
        Frame numbers.
    cages : (F, n, 3) float, scene units
        Fitted cage of each frame.
    fps : float, keyword-only
        Frame rate, frames per second.
    name, units, up : str, keyword-only
        Capture name, length unit and world up axis (``x``, ``y`` or ``z``).
    """
    frames = np.asarray(frames, dtype=np.int64)
    cages = np.asarray(cages, dtype=np.float64)
    n = rig.weights.shape[1]
    if frames.ndim != 1 or cages.shape != (frames.size, n, 3):
        raise ValueError(f"cages must be ({frames.size}, {n}, 3) for frames {frames.shape}, "
                         f"got {cages.shape}")
    with h5store.create(path, FORMAT, FORMAT_VERSION) as f:
        f.attrs["fps"] = float(fps)
        f.attrs["capture"] = name
        f.attrs["units"] = units
        f.attrs["up"] = up
        # Row chunks of 4096 vertices: a reader regenerating one frame decompresses H
        # once, in a few large pieces.
        f.create_dataset("H", data=rig.weights.astype(np.float32), compression="gzip",
                         shuffle=True, chunks=(min(rig.weights.shape[0], 4096), n))
        f["cage/faces"] = rig.cage_faces.astype(np.int32)
        f["cage/rest"] = rig.cage_vertices
        f["template/faces"] = rig.template_faces.astype(np.int32)
        f["frames"] = frames
        f["cages"] = cages.astype(np.float32)


def read_animation(path: str | os.PathLike) -> dict:
    """All arrays and attributes of a cage animation file, as a dict.

    Returns
    -------
    dict
        ``H`` (m, n) float32, ``cage/faces`` (k, 3) int32, ``cage/rest`` (n, 3) float64,
        ``template/faces`` (f, 3) int32, ``frames`` (F,) int64, ``cages`` (F, n, 3)
        float32, and ``fps`` (float), ``capture``, ``units``, ``up`` (str).

    Raises
    ------
    InputError
        If the file is not a cage animation of this version or its layout is wrong.
    """
    with h5store.open_checked(path, FORMAT) as f:
        out = {name: f[name][:] for name in _DATASETS}
        out["fps"] = float(f.attrs["fps"])
        for name in ("capture", "units", "up"):
            out[name] = str(f.attrs[name])
        return out


def storage_bytes(path: str | os.PathLike) -> dict:
    """Where the bytes of a cage animation file go.

    Returns
    -------
    dict of int
        ``file`` (its size), ``cages`` (the per-frame cage positions as stored), ``rig``
        (everything else: H, the rest cage, both connectivities, HDF5 overhead).
    """
    size = Path(path).stat().st_size
    with h5store.open_checked(path, FORMAT) as f:
        cages = int(f["cages"].id.get_storage_size())
    return {"file": size, "cages": cages, "rig": size - cages}


def regenerate_frame(animation: dict, k: int) -> np.ndarray:
    """Template vertices of the k-th frame of an animation, (m, 3) float64, scene units."""
    return deform(animation["H"].astype(np.float64), animation["cages"][k])


def write_sequence(folder: str | os.PathLike, frames: np.ndarray, vertices: np.ndarray,
                   faces: np.ndarray, *, stem: str, fmt: str = "obj") -> list[Path]:
    """One mesh file per frame, ``<folder>/<stem>_<NNNN>.<fmt>``, each written atomically.

    Parameters
    ----------
    folder : str or os.PathLike
    frames : (F,) int
        Frame numbers (in the file names).
    vertices : (F, m, 3) float, scene units
    faces : (f, 3) int
    stem : str, keyword-only
        File name prefix, e.g. ``mesh`` or ``cage``.
    fmt : str, keyword-only
        ``obj`` (text, full float64 precision) or ``ply`` (binary, float32).

    Returns
    -------
    list of Path
        The files written, in frame order.
    """
    frames = np.asarray(frames)
    vertices = np.asarray(vertices, dtype=np.float64)
    if fmt not in SEQUENCE_FORMATS:
        raise ValueError(f"fmt must be one of {SEQUENCE_FORMATS}, got {fmt!r}")
    if frames.ndim != 1 or vertices.ndim != 3 or vertices.shape[0] != frames.size:
        raise ValueError(f"vertices must be ({frames.size}, m, 3) for frames {frames.shape}, "
                         f"got {vertices.shape}")
    paths = [Path(folder) / f"{stem}_{int(frame):04d}.{fmt}" for frame in frames]
    for path, positions in zip(paths, vertices):
        write_mesh(path, positions, faces)
    return paths
