"""Shared fixtures: a small cage and template, and a rig built on them once per session."""

import numpy as np
import pytest

from scipy.spatial.transform import Rotation

from cagetrack.coords.tetmesh import tetrahedralize_cage
from cagetrack.geom.distance import surface_distance
from cagetrack.geom.mesh import bbox_diagonal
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


def rigid_cages(rig, frames):
    """The rest cage turning 3 degrees and moving 1 % of the diagonal a frame.

    About an axis across the capsule's: its turns about its own axis are invisible.
    """
    diag = bbox_diagonal(rig.template_vertices)
    centre = rig.cage_vertices.mean(axis=0)
    cages = []
    for f in range(frames):
        r = Rotation.from_rotvec(np.radians(3.0 * f) * np.array([0.0, 0.96, 0.28]))
        cages.append((rig.cage_vertices - centre) @ r.as_matrix().T + centre
                     + f * 0.01 * diag * np.array([1.0, 0.5, 0.0]))
    return np.stack(cages)


def surface_rms(rig, cage, truth):
    """RMS distance of a cage's mesh vertices to the true surface, fraction of the diagonal."""
    dist = surface_distance(rig.weights @ cage, truth, rig.template_faces)[0]
    return np.sqrt(np.mean(dist ** 2)) / bbox_diagonal(rig.template_vertices)
