"""Tracking without correspondences: every frame's cage from the observations.

May import: cagetrack.errors, io, geom, settings, resources, capture, coords, fit,
score, cage, rig.
"""

from cagetrack import _public_names

__all__, __getattr__, __dir__ = _public_names(__name__, {
    "contours": ["Contours", "contour_views", "outline"],
    "correspondences": ["Cloud", "match"],
    "monitor": ["SilhouetteGrid", "misfit"],
    "normals": ["estimate_normals"],
    "options": ["Level", "TrackOptions", "auto_settings"],
    "reconstruction": ["KINDS", "KindDecision", "classify", "prepare_points"],
    "tracker": ["Frame", "FrameResult", "Tracker"],
})
