"""Generalized barycentric coordinates: harmonic (on tets) and mean value; the tet mesh
of a cage's interior; eq. 2 (V = H c) and the subspace optimum.

May import: cagetrack.errors, io, geom.
"""
