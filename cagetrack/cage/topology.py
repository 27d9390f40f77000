"""The topology of a triangle mesh: components, Euler characteristic, holes and genus.

A generated cage must have the template's: a handle the template does not have joins two
of its parts (the cage moves them together), a handle it lacks fills one of its holes.
"""

from __future__ import annotations

import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components


def surface_topology(vertices: np.ndarray, faces: np.ndarray) -> dict:
    """Components, Euler characteristic, boundary loops and genus of a triangle mesh.

    Vertices at the same position are merged first, so a mesh whose file splits it along
    seams counts as the surface it shows. The genus sums the components' (each boundary
    loop counted as capped by a disc): ``(2 components - euler - boundaries) / 2``.

    Parameters
    ----------
    vertices : (m, 3) float array
        Positions, any units.
    faces : (f, 3) int array
        Zero-based triangles.

    Returns
    -------
    dict
        ``components``, ``euler``, ``boundaries`` (int) and ``genus`` (int, or None when
        an edge has more than two faces, where no genus is defined). Vertices on no face
        are not counted.
    """
    vertices = np.asarray(vertices, dtype=np.float64)
    faces = np.asarray(faces, dtype=np.int64)
    _, weld = np.unique(vertices, axis=0, return_inverse=True)
    faces = weld.reshape(-1)[faces]
    used, faces = np.unique(faces, return_inverse=True)
    faces = faces.reshape(-1, 3)
    n = used.size
    half = np.stack([faces, np.roll(faces, -1, axis=1)], axis=2).reshape(-1, 2)
    edges, count = np.unique(np.sort(half, axis=1), axis=0, return_counts=True)
    _, label = connected_components(
        coo_matrix((np.ones(edges.shape[0]), (edges[:, 0], edges[:, 1])), shape=(n, n)),
        directed=False)
    components = int(label.max()) + 1 if n else 0
    euler = n - edges.shape[0] + faces.shape[0]
    rim = edges[count == 1]
    boundaries = 0
    if rim.size:
        # Loops of boundary edges: components of the graph of those edges alone.
        ends, rim = np.unique(rim, return_inverse=True)
        rim = rim.reshape(-1, 2)
        boundaries = connected_components(
            coo_matrix((np.ones(rim.shape[0]), (rim[:, 0], rim[:, 1])),
                       shape=(ends.size,) * 2), directed=False)[0]
    genus = None
    if not (count > 2).any():
        genus = (2 * components - euler - boundaries) // 2
    return {"components": components, "euler": int(euler), "boundaries": int(boundaries),
            "genus": None if genus is None else int(genus)}
