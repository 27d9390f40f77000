"""The rig: the cage, the template and their coordinates H (m x n), with the checks
that H is a partition of unity with linear precision; rig.h5.

May import: cagetrack.errors, io, geom, settings, resources, capture, coords.
"""

from cagetrack import _public_names

__all__, __getattr__, __dir__ = _public_names(__name__, {
    "build": ["COORDINATES", "build_harmonic_rig", "build_mean_value_rig"],
    "store": ["Rig", "read_rig", "write_rig"],
})
