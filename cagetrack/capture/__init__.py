"""A capture folder: capture.yaml, cameras, the frames and their files, silhouettes.

May import: cagetrack.errors, io, geom.
"""
