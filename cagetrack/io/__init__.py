"""Files: atomic writes, JSON, meshes (OBJ/PLY), images, HDF5 with checked layouts,
CSV tables with schema sidecars, dataset manifests.

May import: cagetrack.errors only.
"""
