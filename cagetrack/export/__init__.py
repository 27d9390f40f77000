"""Exports of the cage animation: cage_animation.h5, time-sampled USD, mesh sequences.

May import: cagetrack.errors, io, geom, capture, coords, cage, rig, fit, score, track.
"""
