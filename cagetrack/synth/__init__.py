"""Synthetic captures: procedural figures, camera rings, rendered silhouettes and images.

May import: cagetrack.errors, io, geom, capture.
"""
