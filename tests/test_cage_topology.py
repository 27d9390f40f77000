"""Tests for cagetrack.cage.topology: components, Euler characteristic, holes and genus of
meshes whose topology is known."""

import numpy as np
import pymeshlab

from cagetrack.cage.topology import surface_topology
from cagetrack.geom.mesh import is_closed_oriented
from cagetrack.synth.figures import capsule, torus


def sphere():
    ms = pymeshlab.MeshSet()
    ms.create_sphere(radius=1.0, subdiv=2)
    mesh = ms.current_mesh()
    return (np.asarray(mesh.vertex_matrix(), dtype=np.float64),
            np.asarray(mesh.face_matrix(), dtype=np.int64))


def test_closed_surfaces():
    assert surface_topology(*sphere()) == {"components": 1, "euler": 2, "boundaries": 0,
                                           "genus": 0}
    assert surface_topology(*torus()) == {"components": 1, "euler": 0, "boundaries": 0,
                                          "genus": 1}
    # A sphere and a torus side by side: two components, one handle in all.
    sv, sf = sphere()
    tv, tf = torus()
    both = surface_topology(np.vstack([sv + [3.0, 0, 0], tv]), np.vstack([sf + len(tv), tf]))
    assert both == {"components": 2, "euler": 2, "boundaries": 0, "genus": 1}


def test_holes_are_capped():
    v, f = sphere()
    assert surface_topology(v, f[1:]) == {"components": 1, "euler": 1, "boundaries": 1,
                                          "genus": 0}
    # The capsule without its two caps' fans: an open tube, two boundary loops.
    v, f = capsule(around=12)
    tube = f[12:-12]
    assert surface_topology(v, tube) == {"components": 1, "euler": 0, "boundaries": 2,
                                         "genus": 0}


def test_a_split_seam_is_welded():
    # The torus with the vertices of one meridian duplicated: as faces, an open tube with
    # two boundary loops; as a surface, the torus.
    v, f = torus(around=16, tube=8)
    seam = np.arange(8)                               # the first meridian's vertices
    split = np.vstack([v, v[seam]])
    last = f.max(axis=1) >= 15 * 8                    # faces closing the ring onto it
    g = f.copy()
    g[last] = np.where(np.isin(g[last], seam), g[last] + v.shape[0], g[last])
    assert np.unique(g).size == v.shape[0] + 8 and not is_closed_oriented(g)  # open ...
    assert surface_topology(split, g) == surface_topology(v, f)              # ... welded


def test_an_edge_of_three_faces_has_no_genus():
    v, f = sphere()
    extra = np.vstack([v, v[f[0]].mean(axis=0) + [0.0, 0.0, 5.0]])
    fin = np.array([[f[0, 0], f[0, 1], len(v)]])
    top = surface_topology(extra, np.vstack([f, fin]))
    assert top["genus"] is None and top["components"] == 1
