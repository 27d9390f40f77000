"""Scoring: 3-D errors against the input frames, silhouette overlap in every camera,
overlays of the views.

May import: cagetrack.errors, io, geom, capture, coords, cage, rig, fit.
"""
