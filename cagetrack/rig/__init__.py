"""The rig: the cage, the template and their coordinates H (m x n), with the checks
that H is a partition of unity with linear precision; rig.h5; skin weights (k per
vertex, for the rig exports and the player); another mesh's coordinates in the rig.

May import: cagetrack.errors, io, geom, capture, coords, cage.
"""
