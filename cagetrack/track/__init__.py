"""Tracking without correspondences: every frame's cage from the observations.

May import: cagetrack.errors, io, geom, capture, coords, cage, rig, fit, score.
"""
