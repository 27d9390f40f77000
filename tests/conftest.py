"""Shared fixtures: a small cage and template, and a rig built on them once per session."""

import numpy as np
import pytest

from cagetrack.coords.tetmesh import tetrahedralize_cage
from cagetrack.rig.build import build_harmonic_rig
from cagetrack.synth.figures import capsule


def box_cage(lo, hi):
    """A closed, outward-oriented box (8 vertices, 12 triangles)."""
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    v = np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1])
                  for z in (lo[2], hi[2])])
    f = np.array([[0, 1, 3], [0, 3, 2], [4, 6, 7], [4, 7, 5], [0, 4, 5], [0, 5, 1],
                  [2, 3, 7], [2, 7, 6], [0, 2, 6], [0, 6, 4], [1, 5, 7], [1, 7, 3]])
    return v, f


@pytest.fixture(scope="session")
def small_rig():
    """Harmonic rig of a coarse capsule (~200 vertices) in a subdivided box cage."""
    import pymeshlab

    tv, tf = capsule(length=0.6, radius=0.15, around=12, along=8, cap_rings=4)
    cv, cf = box_cage([-0.55, -0.25, -0.25], [0.55, 0.25, 0.25])
    ms = pymeshlab.MeshSet()
    ms.add_mesh(pymeshlab.Mesh(cv, cf))
    ms.meshing_surface_subdivision_midpoint(iterations=1)
    cv, cf = ms.current_mesh().vertex_matrix(), ms.current_mesh().face_matrix()
    mesh = tetrahedralize_cage(cv, cf, edge_length=0.08)
    return build_harmonic_rig(mesh, cv, cf, tv, tf)
