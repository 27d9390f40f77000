"""Geometry: mesh measures, point location in tets, distances to surfaces, the cotangent
Laplacian, nearest rotations, triangle rasterization.

May import: cagetrack.errors only (numpy, scipy, pykdtree).
"""

from cagetrack import _public_names

__all__, __getattr__, __dir__ = _public_names(__name__, {
    "curvature": ["max_principal_curvature"],
    "distance": [
        "closest_weights", "self_intersecting_faces", "signed_distance", "surface_distance",
        "winding_number",
    ],
    "kdtree": ["KDTree"],
    "laplacian": ["cotangent_laplacian"],
    "mesh": [
        "bbox_diagonal", "degenerate_edges", "edge_lengths", "is_closed_oriented", "locate_in_tets",
        "mesh_volume",
        "tet_signed_volumes", "unique_edges", "vertex_normals",
    ],
    "raster": ["Outline", "covered_box", "rasterize_silhouette", "render_shaded"],
    "rotations": ["OneRings", "nearest_rotations"],
})
