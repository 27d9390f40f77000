"""The cage animation as a glTF 2.0 skin: one joint node per cage vertex, translated.

A binary glTF (``.glb``; notes in ``schemas/gltf_rig.yaml``): a root node named after
the capture with, as children, one joint node per cage vertex (``cage_000``, ...;
translation the rest cage's position); beside it the ``Mesh`` node (the template at the
rest cage, skinned with ``k`` weights per vertex as ``ceil(k / 4)`` ``JOINTS_n``/
``WEIGHTS_n`` sets) and the ``Cage`` node (each cage vertex bound to its joint with
weight one); one
animation of the joints' translations, a key per frame at ``frame / fps`` seconds,
linear in between. glTF is in metres with +Y up: positions are converted from the
capture's units and up axis. The asset's ``extras`` carry the capture's name, frame rate,
frame numbers, units, up axis and skin weights per vertex.
"""

from __future__ import annotations

import json
import os
import struct

import numpy as np

from cagetrack import __version__
from cagetrack.export.usd import CAGE_COLOR, CAGE_OPACITY, MESH_COLOR, meters_per_unit
from cagetrack.export.usd_rig import checked_rig, joint_names
from cagetrack.io.atomic import atomic_path

FORMAT = "cagetrack_gltf_rig"
FORMAT_VERSION = 1
_MAGIC, _JSON, _BIN = 0x46546C67, 0x4E4F534A, 0x004E4942
_FLOAT, _UBYTE, _USHORT, _UINT = 5126, 5121, 5123, 5125
_ARRAY_BUFFER, _ELEMENT_ARRAY_BUFFER = 34962, 34963
_WIDTH = {"SCALAR": 1, "VEC3": 3, "VEC4": 4, "MAT4": 16}
_KEY_BLOCK = 256  # frames of keys converted at once
# Capture axes to glTF's (+Y up), as rows: a capture point p is R @ p in glTF.
_TO_Y_UP = {"y": np.eye(3),
            "z": np.array([[1.0, 0, 0], [0, 0, 1], [0, -1, 0]]),     # -90 degrees about X
            "x": np.array([[0.0, -1, 0], [1, 0, 0], [0, 0, 1]])}     # +90 degrees about Z


def to_gltf(points: np.ndarray, *, up: str, units: str) -> np.ndarray:
    """Points (..., 3) in a capture's units and axes as glTF's: metres, +Y up."""
    return np.asarray(points, dtype=np.float64) @ (_TO_Y_UP[up].T * meters_per_unit(units))


def from_gltf(points: np.ndarray, *, up: str, units: str) -> np.ndarray:
    """Inverse of :func:`to_gltf`: glTF points (..., 3) in the capture's units and axes."""
    return np.asarray(points, dtype=np.float64) @ (_TO_Y_UP[up] / meters_per_unit(units))


def write_glb(path: str | os.PathLike, *, name: str, frames: np.ndarray, fps: float,
              rest_cage: np.ndarray, cages: np.ndarray, cage_faces: np.ndarray,
              indices: np.ndarray, skin: np.ndarray, mesh_faces: np.ndarray,
              up: str = "y", units: str = "m") -> None:
    """Write the rig as a binary glTF file atomically.

    Parameters as for :func:`cagetrack.export.usd_rig.write_usd_rig`; the positions are
    in the capture's ``units`` with ``up`` its up axis, and are written in metres, +Y up.

    Raises
    ------
    ValueError
        As :func:`cagetrack.export.usd_rig.checked_rig`.
    """
    frames, rest_cage, cages, cage_faces, indices, skin, bind, mesh_faces = checked_rig(
        frames, fps, up, units, rest_cage, cages, cage_faces, indices, skin, mesh_faces)
    n = rest_cage.shape[0]
    rest = to_gltf(rest_cage, up=up, units=units)
    doc = _Document()
    mesh = doc.primitive(to_gltf(bind[0], up=up, units=units), mesh_faces, indices, skin, n,
                         doc.material("mesh", MESH_COLOR))
    cage = doc.primitive(rest, cage_faces, np.arange(n)[:, None], np.ones((n, 1)), n,
                         doc.material("cage", CAGE_COLOR, opacity=CAGE_OPACITY))
    names = joint_names(n)
    joints = list(range(1, n + 1))
    nodes = [{"name": name, "children": joints}]
    nodes += [{"name": names[j], "translation": rest[j].tolist()} for j in range(n)]
    nodes += [{"name": "Mesh", "mesh": 0, "skin": 0}, {"name": "Cage", "mesh": 1, "skin": 0}]
    inverse_bind = np.tile(np.eye(4), (n, 1, 1))
    inverse_bind[:, 3, :3] = -rest           # column-major: the translation is last
    times = doc.accessor(np.asarray(frames, dtype=np.float32) / np.float32(fps), "SCALAR",
                         bounds=True)
    # One block of every joint's keys, (n, F, 3), and an accessor per joint into it;
    # converted a block of frames at a time (each frame's keys are the same).
    moving = np.empty((n, frames.size, 3), dtype=np.float32)
    for s in range(0, frames.size, _KEY_BLOCK):
        moving[:, s:s + _KEY_BLOCK] = to_gltf(cages[s:s + _KEY_BLOCK], up=up,
                                              units=units).transpose(1, 0, 2)
    keys = doc.view(moving)
    del moving
    per_joint = frames.size * 12
    samplers = [{"input": times, "output": doc.accessor_in(keys, j * per_joint, frames.size,
                                                           _FLOAT, "VEC3"),
                 "interpolation": "LINEAR"} for j in range(n)]
    doc.json.update({
        "asset": {"version": "2.0", "generator": f"cagetrack {__version__}",
                  "extras": {"format": FORMAT, "format_version": FORMAT_VERSION,
                             "capture": name, "fps": float(fps),
                             "frames": [int(f) for f in frames], "units": units, "up": up,
                             "weights": int(indices.shape[1])}},
        # Skinned meshes are roots: glTF ignores their parents' transforms.
        "scene": 0, "scenes": [{"name": name, "nodes": [0, n + 1, n + 2]}], "nodes": nodes,
        "meshes": [{"name": "Mesh", "primitives": [mesh]},
                   {"name": "Cage", "primitives": [cage]}],
        "skins": [{"name": "cage", "joints": joints, "skeleton": 0,
                   "inverseBindMatrices": doc.accessor(inverse_bind.astype(np.float32),
                                                       "MAT4")}],
        "animations": [{"name": name, "samplers": samplers,
                        "channels": [{"sampler": j, "target": {"node": j + 1,
                                                               "path": "translation"}}
                                     for j in range(n)]}]})
    with atomic_path(path) as tmp:
        with open(tmp, "wb") as fh:
            doc.write(fh)


def read_glb(path: str | os.PathLike) -> tuple[dict, bytes]:
    """The JSON and binary chunks of a ``.glb`` file.

    Raises
    ------
    ValueError
        If the file is not a glTF 2.0 binary with a JSON and a BIN chunk.
    """
    data = open(path, "rb").read()
    if len(data) < 20:
        raise ValueError(f"{path}: too short for a glTF binary")
    magic, version, length = struct.unpack_from("<III", data)
    if magic != _MAGIC or version != 2 or length != len(data):
        raise ValueError(f"{path}: not a glTF 2.0 binary of {len(data)} bytes")
    size, kind = struct.unpack_from("<II", data, 12)
    if kind != _JSON:
        raise ValueError(f"{path}: the first chunk is not JSON")
    doc = json.loads(data[20:20 + size])
    at = 20 + size
    blob = b""
    if at + 8 <= len(data):
        size, kind = struct.unpack_from("<II", data, at)
        if kind == _BIN:
            blob = data[at + 8:at + 8 + size]
    return doc, blob


def read_glb_rig(path: str | os.PathLike) -> dict:
    """A rig written by :func:`write_glb`, skinned back at every key.

    Each vertex at key f is ``sum_j w_j T_j(f) B_j^-1 v`` with the joints' world
    transforms T (the root's identity times the key's translation), the inverse bind
    matrices B^-1 and the bind positions v, as any glTF client skins it.

    Returns
    -------
    dict
        ``frames`` (F,) int64, ``fps`` and ``weights`` (per vertex) from the extras,
        ``times`` (F,) float32 seconds, ``mesh`` (F, m, 3) and ``cage`` (F, n, 3)
        float64 in the capture's units and axes, ``extras`` (dict).
    """
    rig = GlbRig(path)
    return {**rig.info, **rig.skinned(slice(None))}


class GlbRig:
    """A rig written by :func:`write_glb`, read once and skinned a block of keys at a
    time (:func:`read_glb_rig` skins them all).

    Attributes
    ----------
    info : dict
        ``frames``, ``fps``, ``weights``, ``times`` and ``extras``, as
        :func:`read_glb_rig` gives them.
    held_per_vertex : int
        The most joints a vertex of the mesh or the cage has (its weight sets times 4):
        the skinning of b keys holds (b, m, held_per_vertex, 3) float64 arrays.
    """

    def __init__(self, path: str | os.PathLike):
        doc, blob = read_glb(path)
        extras = doc["asset"]["extras"]
        self._axes = {"up": extras["up"], "units": extras["units"]}
        skin = doc["skins"][0]
        joints = skin["joints"]
        inverse_bind = _read(doc, blob, skin["inverseBindMatrices"]).reshape(-1, 4, 4)
        node_of = {node: j for j, node in enumerate(joints)}
        animation = doc["animations"][0]
        translations = [None] * len(joints)
        times = None
        for channel in animation["channels"]:
            sampler = animation["samplers"][channel["sampler"]]
            times = _read(doc, blob, sampler["input"])
            translations[node_of[channel["target"]["node"]]] = _read(doc, blob,
                                                                     sampler["output"])
        self._translations = np.stack(translations, axis=1)          # (F, n, 3) float32
        # Column-major 4x4: the linear part of B^-1 is its transpose's top-left block.
        linear = inverse_bind[:, :3, :3].transpose(0, 2, 1).astype(np.float64)
        offset = inverse_bind[:, 3, :3].astype(np.float64)
        self.info = {"frames": np.asarray(extras["frames"], dtype=np.int64),
                     "fps": extras["fps"], "weights": extras["weights"], "times": times,
                     "extras": extras}
        self._parts = {}
        for node in (node for node in doc["nodes"] if "skin" in node):
            primitive = doc["meshes"][node["mesh"]]["primitives"][0]
            attributes = primitive["attributes"]
            bind = _read(doc, blob, attributes["POSITION"]).astype(np.float64)
            sets = sorted(key for key in attributes if key.startswith("JOINTS_"))
            ids = np.concatenate([_read(doc, blob, attributes[s]) for s in sets], axis=1)
            w = np.concatenate([_read(doc, blob, attributes["WEIGHTS_" + s[7:]])
                                for s in sets], axis=1).astype(np.float64)
            ids = ids.astype(np.int64)
            # B_j^-1 v for every influence, moved by each key's translation of joint j.
            local = np.einsum("vkab,vb->vka", linear[ids], bind) + offset[ids]  # (m, k, 3)
            self._parts[node["name"].lower()] = (ids, w, local)
        self.held_per_vertex = max(ids.shape[1] for ids, _, _ in self._parts.values())

    def skinned(self, keys: slice) -> dict:
        """``mesh`` (b, m, 3) and ``cage`` (b, n, 3) float64 at the keys ``keys``, in the
        capture's units and axes; each key's figures are those of all keys at once."""
        translations = self._translations[keys].astype(np.float64)
        out = {}
        for name, (ids, w, local) in self._parts.items():
            moved = local[None] + translations[:, ids]                     # (b, m, k, 3)
            points = np.einsum("vk,fvka->fva", w, moved)
            out[name] = from_gltf(points, **self._axes)
        return out


def _read(doc: dict, blob: bytes, index: int) -> np.ndarray:
    """Accessor ``index`` of a glTF document as an array (count, width), tightly packed
    or strided."""
    accessor = doc["accessors"][index]
    view = doc["bufferViews"][accessor["bufferView"]]
    dtype = {_FLOAT: "<f4", _UBYTE: "u1", _USHORT: "<u2", _UINT: "<u4"}[
        accessor["componentType"]]
    width = _WIDTH[accessor["type"]]
    count = accessor["count"]
    start = view.get("byteOffset", 0) + accessor.get("byteOffset", 0)
    item = np.dtype(dtype).itemsize * width
    stride = view.get("byteStride", item)
    raw = np.frombuffer(blob, dtype=np.uint8, count=(count - 1) * stride + item,
                        offset=start)
    rows = np.lib.stride_tricks.as_strided(raw, shape=(count, item), strides=(stride, 1))
    return np.ascontiguousarray(rows).view(dtype).reshape(count, width)


class _Document:
    """A glTF document being built: its JSON and one binary buffer."""

    def __init__(self):
        self.json: dict = {"accessors": [], "bufferViews": [], "materials": []}
        self.blob = bytearray()

    def view(self, array: np.ndarray, target: int | None = None) -> int:
        """A buffer view holding ``array``'s bytes (little-endian), 4-byte aligned."""
        self.blob += b"\0" * (-len(self.blob) % 4)
        data = np.ascontiguousarray(array)
        view = {"buffer": 0, "byteOffset": len(self.blob), "byteLength": data.nbytes}
        if target is not None:
            view["target"] = target
        self.blob += memoryview(np.ascontiguousarray(
            data.astype(data.dtype.newbyteorder("<"), copy=False))).cast("B")
        self.json["bufferViews"].append(view)
        return len(self.json["bufferViews"]) - 1

    def accessor_in(self, view: int, offset: int, count: int, component: int, kind: str,
                    bounds: np.ndarray | None = None) -> int:
        accessor = {"bufferView": view, "byteOffset": offset, "componentType": component,
                    "count": int(count), "type": kind}
        if bounds is not None:
            accessor["min"] = bounds.min(axis=0).tolist()
            accessor["max"] = bounds.max(axis=0).tolist()
        self.json["accessors"].append(accessor)
        return len(self.json["accessors"]) - 1

    def accessor(self, array: np.ndarray, kind: str, *, target: int | None = None,
                 bounds: bool = False) -> int:
        """An accessor of its own view over ``array`` (float32, uint8/16/32)."""
        component = {np.dtype(np.float32): _FLOAT, np.dtype(np.uint8): _UBYTE,
                     np.dtype(np.uint16): _USHORT, np.dtype(np.uint32): _UINT}[array.dtype]
        rows = array.reshape(len(array), -1)
        return self.accessor_in(self.view(array, target), 0, len(array), component, kind,
                                rows if bounds else None)

    def material(self, name: str, color, *, opacity: float = 1.0) -> int:
        material = {"name": name, "doubleSided": opacity < 1.0,
                    "pbrMetallicRoughness": {"baseColorFactor": [*color, opacity],
                                             "metallicFactor": 0.0, "roughnessFactor": 0.8}}
        if opacity < 1.0:
            material["alphaMode"] = "BLEND"
        self.json["materials"].append(material)
        return len(self.json["materials"]) - 1

    def primitive(self, points, faces, indices, skin, joints: int, material: int) -> dict:
        """A skinned triangle primitive: positions (glTF axes), triangles, and the skin as
        sets of four joints and weights (zero weights pad the last set)."""
        m, k = indices.shape
        sets = -(-k // 4)
        ids = np.zeros((m, 4 * sets), dtype=np.uint8 if joints <= 256 else np.uint16)
        w = np.zeros((m, 4 * sets), dtype=np.float32)
        ids[:, :k] = np.where(skin > 0, indices, 0)     # joint 0 for a zero weight, as glTF asks
        w[:, :k] = skin
        # Sums of one in float32 (glTF asks for normalized weights): what rounding left
        # goes to each vertex's largest weight.
        big = w.argmax(axis=1)
        w[np.arange(m), big] += np.float32(1.0) - w.sum(axis=1, dtype=np.float32)
        vertex_type = np.uint16 if points.shape[0] <= 65535 else np.uint32
        attributes = {"POSITION": self.accessor(points.astype(np.float32), "VEC3",
                                                target=_ARRAY_BUFFER, bounds=True)}
        for s in range(sets):
            attributes[f"JOINTS_{s}"] = self.accessor(
                np.ascontiguousarray(ids[:, 4 * s:4 * s + 4]), "VEC4", target=_ARRAY_BUFFER)
            attributes[f"WEIGHTS_{s}"] = self.accessor(
                np.ascontiguousarray(w[:, 4 * s:4 * s + 4]), "VEC4", target=_ARRAY_BUFFER)
        triangles = self.accessor(faces.reshape(-1).astype(vertex_type), "SCALAR",
                                  target=_ELEMENT_ARRAY_BUFFER)
        return {"attributes": attributes, "indices": triangles, "material": material,
                "mode": 4}

    def write(self, fh) -> None:
        """Write the document to the binary file ``fh`` as a glTF binary: header, JSON
        chunk, BIN chunk (the buffer written as it is, not copied)."""
        self.blob += b"\0" * (-len(self.blob) % 4)
        self.json["buffers"] = [{"byteLength": len(self.blob)}]
        text = json.dumps(self.json, separators=(",", ":")).encode("utf-8")
        text += b" " * (-len(text) % 4)
        total = 12 + 8 + len(text) + 8 + len(self.blob)
        for part in (struct.pack("<III", _MAGIC, 2, total),
                     struct.pack("<II", len(text), _JSON), text,
                     struct.pack("<II", len(self.blob), _BIN), self.blob):
            fh.write(part)
