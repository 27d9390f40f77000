"""The rig: the cage, the template and their coordinates H (m x n), with the checks
that H is a partition of unity with linear precision; rig.h5; skin weights (k per
vertex, for the rig exports and the player); another mesh's coordinates in the rig.

May import: cagetrack.errors, io, geom, settings, resources, capture, coords.
"""

from cagetrack import _public_names

__all__, __getattr__, __dir__ = _public_names(__name__, {
    "build": ["COORDINATES", "build_harmonic_rig", "build_mean_value_rig"],
    "rebind": ["OutsideCage", "rebind_weights", "rebound_rig"],
    "skin": ["regeneration_error", "skin_weights", "skinned_positions"],
    "store": ["Rig", "read_rig", "write_rig"],
})
