"""Tet mesh files (``schemas/tetmesh.yaml``): the prepare-cage stage's product."""

from __future__ import annotations

import os

from cagetrack.coords.tetmesh import TetMesh
from cagetrack.io import h5store

FORMAT = "tetmesh"
FORMAT_VERSION = 1


def write_tetmesh(path: str | os.PathLike, mesh: TetMesh, parameters: dict) -> None:
    """Write a tet mesh with its boundary-to-cage map, atomically."""
    with h5store.create(path, FORMAT, FORMAT_VERSION) as f:
        for name in ("vertices", "tets", "boundary", "boundary_face", "boundary_bary"):
            f[name] = getattr(mesh, name)
        f.attrs["max_snap"] = mesh.max_snap
        h5store.put_json(f, "parameters", parameters)


def read_tetmesh(path: str | os.PathLike) -> TetMesh:
    """Read a file written by :func:`write_tetmesh`."""
    with h5store.open_checked(path, FORMAT) as f:
        return TetMesh(vertices=f["vertices"][:], tets=f["tets"][:], boundary=f["boundary"][:],
                       boundary_face=f["boundary_face"][:],
                       boundary_bary=f["boundary_bary"][:], max_snap=float(f.attrs["max_snap"]))
