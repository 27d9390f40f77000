"""Exports of the cage animation: cage_animation.h5, time-sampled USD, the cage as a
rig in USD (UsdSkel) and glTF, mesh sequences.

May import: cagetrack.errors, io, geom, capture, coords, cage, rig, fit, score, track.
"""
