"""Exports of the cage animation: cage_animation.h5, time-sampled USD, mesh sequences.

May import: cagetrack.errors, io, geom, settings, resources, capture, coords, fit,
score, cage, rig.
"""

from cagetrack import _public_names

__all__, __getattr__, __dir__ = _public_names(__name__, {
    "animation": [
        "SEQUENCE_FORMATS", "read_animation", "regenerate_frame", "storage_bytes",
        "write_animation", "write_sequence",
    ],
    "usd": ["meters_per_unit", "write_usd"],
})
