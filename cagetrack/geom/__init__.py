"""Geometry: mesh measures, point location in tets, distances to surfaces, the cotangent
Laplacian, nearest rotations, triangle rasterization.

May import: cagetrack.errors only (numpy, scipy).
"""
