"""A cage animation in every form the export writes: the HDF5 cage animation, the USD
point cache, and the rig as UsdSkel and glTF skins."""

from __future__ import annotations

import os
from collections.abc import Callable
from pathlib import Path

import numpy as np

from cagetrack.cage.store import read_cages
from cagetrack.capture.folder import MANIFEST, load_capture
from cagetrack.coords.deform import deform, frame_blocks
from cagetrack.errors import InputError
from cagetrack.io.h5store import open_checked
from cagetrack.export.animation import write_animation
from cagetrack.export.gltf import GlbRig, write_glb
from cagetrack.export.usd import meters_per_unit, point_cache
from cagetrack.export.usd_rig import UsdRig, write_usd_rig
from cagetrack.rig.skin import RegenerationError, skin_weights, skinned_positions
from cagetrack.rig.store import Rig


# Bytes of one block of frames' (b, m, 3) float64 meshes (a few copies are held): small
# enough that a long sequence's blocks are no larger than a short one's whole.
MESH_BLOCK_BYTES = 1 << 22


def capture_scene(root: str | os.PathLike) -> tuple[str, str]:
    """The length unit and up axis of the capture at ``root`` (defaults m and y).

    Raises
    ------
    InputError
        Naming capture.yaml, for a unit with no known length in metres.
    """
    manifest = load_capture(root).manifest
    units, up = manifest.get("units", "m"), manifest.get("up", "y")
    try:
        meters_per_unit(units)
    except ValueError as exc:
        raise InputError(Path(root) / MANIFEST, f"units: {exc}") from None
    return units, up


def read_cage_chunks(paths: list[str | os.PathLike]) -> tuple[np.ndarray, np.ndarray]:
    """The cages of every chunk's cages file (:func:`cagetrack.cage.read_cages`), in
    frame order: frames (F,) and cages (F, n, 3) float64, scene units.

    The files' frames are read first, then each file's cages into their place: the
    sequence is held once, never as its chunks beside it.
    """
    counts = []
    for path in paths:
        with open_checked(path, "cages") as f:
            counts.append(f["frames"].shape[0])
    cages, frames, at = None, np.empty(sum(counts), dtype=np.int64), 0
    for path, count in zip(paths, counts):
        chunk_frames, chunk_cages = read_cages(path)
        if cages is None:
            cages = np.empty((frames.size, *chunk_cages.shape[1:]))
        frames[at:at + count] = chunk_frames
        cages[at:at + count] = chunk_cages
        at += count
    order = np.argsort(frames)
    if (order != np.arange(order.size)).any():     # chunks out of order: sorted in place
        cages[:] = cages[order]
    return frames[order], cages


def write_bundle(rig: Rig, frames: np.ndarray, cages: np.ndarray, *,
                 animation: str | os.PathLike, usd: str | os.PathLike,
                 usd_rig: str | os.PathLike, glb: str | os.PathLike, weights: int,
                 fps: float, name: str, units: str, up: str,
                 on_meshes: Callable[[np.ndarray, np.ndarray], None] | None = None) -> dict:
    """Write a rig's animation as cage_animation.h5, USD point cache, USD and glTF rigs.

    The frames' meshes are made a block of frames at a time
    (:func:`cagetrack.coords.deform.frame_blocks` of :data:`MESH_BLOCK_BYTES`), never
    all at once.

    Parameters
    ----------
    rig : Rig
        H (m, n) of the mesh (the template, or a rebound mesh), the rest cage and both
        connectivities.
    frames : (F,) int
        Frame numbers, increasing.
    cages : (F, n, 3) float, scene units
        The cage of every frame.
    animation, usd, usd_rig, glb : path, keyword-only
        The files to write (:mod:`cagetrack.export.animation`, :mod:`.usd`,
        :mod:`.usd_rig`, :mod:`.gltf`).
    weights : int, keyword-only
        Skin weights per vertex in the rigs (:func:`cagetrack.rig.skin.skin_weights`,
        fitted to the rest cage and every frame).
    fps, name, units, up : keyword-only
        Frame rate, capture name, length unit and up axis.
    on_meshes : callable(frames (b,), meshes (b, m, 3) float64), keyword-only, optional
        Receives every block of frames' ``H @ cages[f]`` in order (e.g. to write them).

    Returns
    -------
    dict
        ``weights`` (the skin's weights per vertex) and the skin's regeneration error
        against ``H @ cages[f]``, ``rms`` and ``max`` in scene units.
    """
    frames = np.asarray(frames)
    cages = np.asarray(cages, dtype=np.float64)
    write_animation(animation, rig, frames, cages, fps=fps, name=name, units=units, up=up)
    indices, skin = skin_weights(rig.weights, weights, [rig.cage_vertices[None], cages])
    m = rig.weights.shape[0]
    error = RegenerationError(frames.size, m)
    with point_cache(usd, name=name, frames=frames, fps=fps, mesh_faces=rig.template_faces,
                     cage_points=cages, cage_faces=rig.cage_faces, up=up,
                     units=units) as add_meshes:
        for block in frame_blocks(frames.size, m, budget=MESH_BLOCK_BYTES):
            meshes = deform(rig.weights, cages[block])
            add_meshes(meshes)
            error.add(meshes, skinned_positions(indices, skin, cages[block]))
            if on_meshes is not None:
                on_meshes(frames[block], meshes)
    scene = dict(name=name, frames=frames, fps=fps, rest_cage=rig.cage_vertices, cages=cages,
                 cage_faces=rig.cage_faces, indices=indices, skin=skin,
                 mesh_faces=rig.template_faces, up=up, units=units)
    write_usd_rig(usd_rig, **scene)
    write_glb(glb, **scene)
    return {"weights": indices.shape[1], **error.result()}


# Bytes of one (b, m, k, 3) float64 array of a block of frames a rig file is skinned at
# (glTF holds a few of them): rig_file_errors' memory does not grow with the frames.
SKIN_BLOCK_BYTES = 1 << 22


def rig_file_errors(animation: dict, files: dict[str, str | os.PathLike]) -> dict:
    """How closely each rig file replays a cage animation, read back as a client would.

    The UsdSkel rig is skinned by USD's own UsdSkel, the glTF rig by the glTF skinning
    formula from its accessors (:class:`cagetrack.export.gltf.GlbRig`); both are compared
    with ``H @ cages[f]`` of every frame of the animation, a block of frames at a time
    (the figures are those of all frames at once, to the last bit).

    Parameters
    ----------
    animation : dict
        :func:`cagetrack.export.animation.read_animation` of export/cage_animation.h5.
    files : dict of path
        Rig files by name, ``.usda``/``.usd``/``.usdc`` or ``.glb``.

    Returns
    -------
    dict
        Per name: ``bytes``, ``weights`` (per vertex), ``rms_error`` and ``max_error``
        (scene units, over every frame and vertex).

    Raises
    ------
    ValueError
        If a file's frames are not the animation's.
    """
    h = animation["H"].astype(np.float64)
    cages = animation["cages"]
    m = h.shape[0]
    out = {}
    for name, path in files.items():
        rig = GlbRig(path) if str(path).endswith(".glb") else UsdRig(path)
        if not np.array_equal(rig.info["frames"], animation["frames"]):
            raise ValueError(f"{path}: frames {rig.info['frames'].tolist()} are not the "
                             f"animation's")
        error = RegenerationError(cages.shape[0], m)
        for block in frame_blocks(cages.shape[0], m * rig.held_per_vertex,
                                  budget=SKIN_BLOCK_BYTES):
            error.add(deform(h, cages[block]), rig.skinned(block)["mesh"])
        result = error.result()
        out[name] = {"bytes": Path(path).stat().st_size, "weights": int(rig.info["weights"]),
                     "rms_error": result["rms"], "max_error": result["max"]}
    return out
