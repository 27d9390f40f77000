"""Generalized barycentric coordinates: harmonic (on tets) and mean value; the tet mesh
of a cage's interior; eq. 2 (V = H c) and the subspace optimum.

May import: cagetrack.errors, io, geom, settings, resources.
"""

from cagetrack import _public_names

__all__, __getattr__, __dir__ = _public_names(__name__, {
    "deform": ["deform", "frame_blocks", "frames_product"],
    "harmonic": ["SOLVERS", "harmonic_weights_on_tets", "interpolate_on_tets", "stiffness_matrix"],
    "mean_value": ["mean_value_coordinates"],
    "subspace": ["subspace_projection"],
    "tetmesh": ["TetMesh", "boundary_faces", "refine_tets", "tetrahedralize_cage"],
    "tetstore": ["read_tetmesh", "write_tetmesh"],
})
