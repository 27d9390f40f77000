"""Synthetic captures: procedural figures, camera rings, rendered silhouettes and images.

May import: cagetrack.errors, io, geom, settings, resources, capture, coords, fit,
score, cage, rig.
"""

from cagetrack import _public_names

__all__, __getattr__, __dir__ = _public_names(__name__, {
    "cameras": ["ring_cameras"],
    "capture": ["TRACK_SOURCES", "default_capture", "ring_rig", "write_capture"],
    "figures": ["bend", "capsule", "capsule_union"],
    "hull": ["hull_points", "in_silhouettes"],
    "points": ["PointCloudOptions", "point_cloud", "sample_surface"],
    "ragged": ["ragged_silhouette"],
    "reconstruction": ["DEFAULTS", "KINDS", "reconstruct"],
    "stereo": ["stereo_points"],
})
