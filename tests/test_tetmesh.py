"""Tests for cagetrack.coords.tetmesh.refine_tets: red refinement of a tet mesh."""

import numpy as np
import pytest
from scipy.spatial import Delaunay

from cagetrack.coords.tetmesh import boundary_faces, refine_tets
from cagetrack.geom.mesh import tet_signed_volumes


def random_mesh(seed=1, points=40):
    rng = np.random.default_rng(seed)
    v = rng.uniform(0, 1, size=(points, 3))
    t = Delaunay(v).simplices.astype(np.int64)
    neg = tet_signed_volumes(v, t) < 0
    t[neg] = t[neg][:, [0, 2, 1, 3]]
    return v, t


def test_refinement_splits_each_tet_in_eight_conformingly():
    v, t = random_mesh()
    edges = np.unique(np.sort(t[:, [[0, 1], [0, 2], [0, 3], [1, 2], [1, 3], [2, 3]]],
                              axis=2).reshape(-1, 2), axis=0)
    rv, rt = refine_tets(v, t)
    assert rt.shape == (8 * t.shape[0], 4)
    assert rv.shape[0] == v.shape[0] + edges.shape[0]           # one vertex per edge
    np.testing.assert_array_equal(rv[:v.shape[0]], v)
    vol = tet_signed_volumes(rv, rt)
    assert vol.min() > 0                                         # orientation kept
    np.testing.assert_allclose(vol.sum(), tet_signed_volumes(v, t).sum(), rtol=1e-12)
    # Conforming: every boundary triangle splits in four, no interior face is left alone.
    assert boundary_faces(rt).shape[0] == 4 * boundary_faces(t).shape[0]
    # Each child lies in its parent: a child's centroid has positive barycentrics there.
    parent = np.tile(np.arange(t.shape[0]), 8)
    corners = v[t[parent]]
    lam = np.linalg.solve(np.swapaxes(corners[:, 1:] - corners[:, :1], 1, 2),
                          (rv[rt].mean(axis=1) - corners[:, 0])[..., None])[..., 0]
    assert lam.min() > 0 and lam.sum(axis=1).max() < 1


def test_refinement_uses_the_shortest_octahedron_diagonal():
    # m02 - m13 = (v1 + v3 - v0 - v2) / 2 is short here, the other two diagonals long.
    v = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [1.0, 0.3, 1.0], [0.0, 0.0, 1.0]])
    rv, rt = refine_tets(v, np.array([[0, 1, 2, 3]]))
    at = {tuple(np.round(p, 9)): i for i, p in enumerate(rv)}
    m02, m13 = at[(0.5, 0.15, 0.5)], at[(0.5, 0.0, 0.5)]
    inner = [tet for tet in rt if not set(tet) & {0, 1, 2, 3}]
    assert len(inner) == 4
    assert all(m02 in tet and m13 in tet for tet in inner)


def test_a_mesh_that_cannot_be_snapped_is_redone_then_named(monkeypatch):
    """fTetWild varies run to run: a failed snap is retried (last 30 % finer), and when
    every attempt fails the error names the setting to change."""
    import cagetrack.coords.tetmesh as tetmesh
    from cagetrack.errors import InputError

    calls = []

    def flaky(cv, cf, edge_length, *rest):
        calls.append(edge_length)
        if len(calls) < 3:
            raise tetmesh._SnapError("inverted 3 tets")
        return "mesh"

    monkeypatch.setattr(tetmesh, "_tetrahedralize_once", flaky)
    cube = np.zeros((8, 3)), np.zeros((12, 3), dtype=int)
    assert tetmesh.tetrahedralize_cage(*cube, edge_length=0.02) == "mesh"
    assert calls == pytest.approx([0.02, 0.02, 0.014])

    def broken(*args):
        raise tetmesh._SnapError("inverted 1 tets")

    monkeypatch.setattr(tetmesh, "_tetrahedralize_once", broken)
    with pytest.raises(InputError, match=r"^setting tets.edge_length: no tet mesh .* smaller "
                                         r"value than 0\.02$"):
        tetmesh.tetrahedralize_cage(*cube, edge_length=0.02)


def test_vertices_whose_move_would_invert_a_tet_stop_short():
    """A flat tet just under a cage face: projecting its four vertices onto the face would
    flatten it, so they go half way; a tet elsewhere moves all the way."""
    import cagetrack.coords.tetmesh as tetmesh

    flat = np.array([[0, 0, 0.9], [0.2, 0, 0.9], [0, 0.2, 0.9], [0.05, 0.05, 0.95]])
    other = flat + [1.0, 0.0, -0.5]
    vertices, tets = np.vstack([flat, other]), np.array([[0, 1, 2, 3], [4, 5, 6, 7]])
    assert tet_signed_volumes(vertices, tets).min() > 0
    target = vertices.copy()
    target[:4, 2] = 1.0                                 # onto the face z = 1
    target[4:] += [0.0, 0.0, 0.01]
    moved = tetmesh.stop_short(vertices, tets, np.arange(8), target)
    assert tet_signed_volumes(moved, tets).min() > 0
    np.testing.assert_allclose(moved[:4], 0.5 * (vertices[:4] + target[:4]))
    np.testing.assert_array_equal(moved[4:], target[4:])
    with pytest.raises(tetmesh._SnapError, match="inverted 1 tets"):
        tetmesh.stop_short(vertices, tets, np.arange(8), target, rounds=0)


def test_ftetwild_meshes_the_small_cage_with_its_boundary_on_it():
    """The one run of fTetWild in the suite (the shared fixtures use a structured grid):
    positive tets filling the cage, every boundary vertex on it (but the rare ones whose
    move would invert a tet, short of it by ``short``), and harmonic weights with
    partition of unity and linear precision on them (to within ``short``)."""
    from conftest import small_cage

    from cagetrack.coords.harmonic import harmonic_weights_on_tets
    from cagetrack.coords.tetmesh import tetrahedralize_cage
    from cagetrack.geom.distance import surface_distance
    from cagetrack.geom.mesh import mesh_volume

    cv, cf = small_cage()
    mesh = tetrahedralize_cage(cv, cf, edge_length=0.1)
    assert tet_signed_volumes(mesh.vertices, mesh.tets).min() > 0
    np.testing.assert_array_equal(np.unique(boundary_faces(mesh.tets)), mesh.boundary)
    # fTetWild is not reproducible: in most runs every boundary vertex lands on the cage
    # (short is rounding); in a few, one that would invert a tet stops short of it.
    short = surface_distance(mesh.vertices[mesh.boundary], cv, cf)[0].max() + 1e-9
    assert short < 0.01                                      # a tenth of the tets' edge
    # The tets fill the box (convex: they lie inside it) but for thin chamfers along its
    # edges, where a boundary triangle joins two faces without a vertex on the edge, and
    # the room left by a vertex short of the cage.
    tri = cv[cf]
    area = 0.5 * np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]),
                                axis=1).sum()
    volume = mesh_volume(cv[None], cf)[0]
    filled = tet_signed_volumes(mesh.vertices, mesh.tets).sum()
    assert volume * (1 - 1e-4) - short * area <= filled <= volume * (1 + 1e-9)
    weights = harmonic_weights_on_tets(mesh, cf, cv.shape[0])
    np.testing.assert_allclose(weights.sum(axis=1), 1.0, atol=1e-9)
    np.testing.assert_allclose(weights @ cv, mesh.vertices, atol=short)
