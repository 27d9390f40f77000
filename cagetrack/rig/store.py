"""The rig and its file, rig.h5: write and read it (schemas/rig.yaml)."""

from __future__ import annotations

import os
from dataclasses import dataclass, field

import numpy as np
import scipy.sparse as sp

from cagetrack.io import h5store

FORMAT = "rig"
FORMAT_VERSION = 1


@dataclass
class Rig:
    """Everything the fit needs, as arrays.

    Attributes
    ----------
    weights : (m, n) float64
        H: row i gives template vertex i as a combination of the n cage vertices.
    cage_vertices : (n, 3) float64, scene units
        The rest cage.
    cage_faces : (k, 3) int64
    template_vertices : (m, 3) float64, scene units
    template_faces : (f, 3) int64
    laplacian : (n, n) scipy.sparse.csr_matrix
        Cotangent Laplacian of the rest cage.
    delta : (n, 3) float64, scene units
        Differential coordinates ``laplacian @ cage_vertices``.
    parameters : dict
        How the rig was built.
    checks : dict
        Measured properties of H (see :func:`cagetrack.rig.build.rig_checks`).
    tet_weights : (p, n) float64 or None
        Harmonic coordinates: the coordinates at the p vertices of the tet mesh
        (``cage/tetmesh.h5``) that H interpolates; any other point inside the cage gets
        its row the same way (:mod:`cagetrack.rig.rebind`). None for mean value
        coordinates.
    """

    weights: np.ndarray
    cage_vertices: np.ndarray
    cage_faces: np.ndarray
    template_vertices: np.ndarray
    template_faces: np.ndarray
    laplacian: sp.csr_matrix
    delta: np.ndarray
    parameters: dict = field(default_factory=dict)
    checks: dict = field(default_factory=dict)
    tet_weights: np.ndarray | None = None


def write_rig(path: str | os.PathLike, rig: Rig) -> None:
    """Write a rig file (layout: ``schemas/rig.yaml``), atomically."""
    m, n = rig.weights.shape
    with h5store.create(path, FORMAT, FORMAT_VERSION) as f:
        # Row chunks: a regenerate job reads H whole, a partial reader by vertex ranges.
        f.create_dataset("H", data=rig.weights, chunks=(min(m, 4096), n))
        f["cage/vertices"] = rig.cage_vertices
        f["cage/faces"] = rig.cage_faces
        f["cage/delta"] = rig.delta
        lap = rig.laplacian.tocsr()
        f["cage/laplacian/data"] = lap.data
        f["cage/laplacian/indices"] = lap.indices.astype(np.int64)
        f["cage/laplacian/indptr"] = lap.indptr.astype(np.int64)
        f["template/vertices"] = rig.template_vertices
        f["template/faces"] = rig.template_faces
        if rig.tet_weights is not None:
            f.create_dataset("tets/weights", data=rig.tet_weights,
                             chunks=(min(rig.tet_weights.shape[0], 4096), n))
        h5store.put_json(f, "parameters", rig.parameters)
        h5store.put_json(f, "checks", rig.checks)


def read_rig(path: str | os.PathLike, *, tet_weights: bool = False) -> Rig:
    """Read a rig file written by :func:`write_rig`; its ``tet_weights`` (p, n) only if
    asked (None if the file has none)."""
    with h5store.open_checked(path, FORMAT) as f:
        n = f["cage/vertices"].shape[0]
        lap = sp.csr_matrix((f["cage/laplacian/data"][:], f["cage/laplacian/indices"][:],
                             f["cage/laplacian/indptr"][:]), shape=(n, n))
        return Rig(weights=f["H"][:], cage_vertices=f["cage/vertices"][:],
                   cage_faces=f["cage/faces"][:], template_vertices=f["template/vertices"][:],
                   template_faces=f["template/faces"][:], laplacian=lap,
                   delta=f["cage/delta"][:], parameters=h5store.get_json(f, "parameters"),
                   checks=h5store.get_json(f, "checks"),
                   tet_weights=f["tets/weights"][:] if tet_weights and "tets/weights" in f
                   else None)

