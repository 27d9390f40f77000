"""The cage animation as one self-contained file (``schemas/cage_animation.yaml``).

Holds the rig (H, rest cage, template connectivity) and the per-frame cage positions,
so any frame's mesh is ``H @ cages[k]`` without the capture. H is stored as float32 and
compressed; cage positions as float32 (well under a micrometre at human scale).
"""

from __future__ import annotations

import os

import numpy as np

from cagetrack import h5store
from cagetrack.rig import Rig

FORMAT = "cage_animation"
FORMAT_VERSION = 1


def write_animation(path: str | os.PathLike, rig: Rig, frames: np.ndarray, cages: np.ndarray,
                    *, fps: float, name: str) -> None:
    """Write the cage animation file atomically."""
    with h5store.create(path, FORMAT, FORMAT_VERSION) as f:
        f.attrs["fps"] = fps
        f.attrs["capture"] = name
        f.create_dataset("H", data=rig.weights.astype(np.float32), compression="gzip",
                         shuffle=True, chunks=(min(rig.weights.shape[0], 4096),
                                               rig.weights.shape[1]))
        f["cage/faces"] = rig.cage_faces.astype(np.int32)
        f["cage/rest"] = rig.cage_vertices
        f["template/faces"] = rig.template_faces.astype(np.int32)
        f["frames"] = np.asarray(frames, dtype=np.int64)
        f["cages"] = np.asarray(cages, dtype=np.float32)


def read_animation(path: str | os.PathLike) -> dict:
    """All arrays and attributes of a cage animation file, as a dict."""
    with h5store.open_checked(path, FORMAT) as f:
        out = {name: f[name][:] for name in ("H", "cage/faces", "cage/rest",
                                             "template/faces", "frames", "cages")}
        out["fps"] = float(f.attrs["fps"])
        out["capture"] = str(f.attrs["capture"])
        return out


def regenerate_frame(animation: dict, k: int) -> np.ndarray:
    """Template vertices of the k-th frame of an animation, (m, 3) float64."""
    return animation["H"].astype(np.float64) @ animation["cages"][k].astype(np.float64)
