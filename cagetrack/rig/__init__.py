"""The rig: the cage, the template and their coordinates H (m x n), with the checks
that H is a partition of unity with linear precision; rig.h5.

May import: cagetrack.errors, io, geom, capture, coords, cage.
"""
