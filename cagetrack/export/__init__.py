"""Exports of the cage animation: cage_animation.h5, time-sampled USD, the cage as a
rig in USD (UsdSkel) and glTF, mesh sequences.

May import: cagetrack.errors, io, geom, settings, resources, capture, coords, fit,
score, cage, rig.
"""

from cagetrack import _public_names

__all__, __getattr__, __dir__ = _public_names(__name__, {
    "animation": [
        "SEQUENCE_FORMATS", "read_animation", "regenerate_frame", "storage_bytes",
        "write_animation", "write_sequence",
    ],
    "bundle": ["capture_scene", "read_cage_chunks", "rig_file_errors", "write_bundle"],
    "gltf": ["GlbRig", "from_gltf", "read_glb", "read_glb_rig", "to_gltf", "write_glb"],
    "usd": ["meters_per_unit", "write_usd"],
    "usd_rig": ["UsdRig", "checked_rig", "joint_names", "read_usd_rig", "write_usd_rig"],
})
