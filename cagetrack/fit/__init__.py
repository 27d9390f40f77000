"""The fit of the paper's eq. 3: the constrained vertices S, the cage Laplacian prior
(rotation-aware), the weight, robust and temporal variants; fit/solver.h5.

May import: cagetrack.errors, io, geom, capture, coords, cage, rig.
"""
