import numpy as np

from cagetrack.coords.harmonic import stiffness_matrix
from cagetrack.rig.store import read_rig, write_rig


def test_single_tet_stiffness_hand_values():
    # Unit right tetrahedron: gradients (-1,-1,-1), e_x, e_y, e_z; volume 1/6.
    v = np.array([[0.0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]])
    k = stiffness_matrix(v, np.array([[0, 1, 2, 3]])).toarray()
    expected = np.array([[3, -1, -1, -1], [-1, 1, 0, 0], [-1, 0, 1, 0], [-1, 0, 0, 1]]) / 6
    np.testing.assert_allclose(k, expected, atol=1e-15)


def test_partition_of_unity_and_linear_precision(small_rig):
    h = small_rig.weights
    assert h.shape == (small_rig.template_vertices.shape[0], small_rig.cage_vertices.shape[0])
    assert np.abs(h.sum(axis=1) - 1).max() < 1e-9
    err = np.abs(h @ small_rig.cage_vertices - small_rig.template_vertices).max()
    assert err < 1e-9
    assert small_rig.checks["max_row_sum_error"] < 1e-9
    assert small_rig.checks["linear_precision_error_pct_diag"] < 0.05


def test_interpolation_at_cage_vertices_and_positivity(small_rig):
    assert small_rig.checks["cage_interpolation_error"] < 1e-9
    assert small_rig.checks["template_vertices_outside_tets"] == 0
    # Harmonic coordinates are non-negative in the continuum; P1 FEM on a coarse mesh
    # may dip slightly below zero.
    assert small_rig.weights.min() > -0.05


def test_affine_invariance(small_rig):
    # Any affine map of the cage moves the template by the same map (linear precision).
    rng = np.random.default_rng(3)
    a, b = rng.normal(size=(3, 3)), rng.normal(size=3)
    moved = small_rig.weights @ (small_rig.cage_vertices @ a.T + b)
    np.testing.assert_allclose(moved, small_rig.template_vertices @ a.T + b, atol=1e-9)


def test_rig_file_round_trip(tmp_path, small_rig):
    write_rig(tmp_path / "rig.h5", small_rig)
    back = read_rig(tmp_path / "rig.h5")
    np.testing.assert_array_equal(back.weights, small_rig.weights)
    np.testing.assert_array_equal(back.laplacian.toarray(), small_rig.laplacian.toarray())
    assert back.checks == small_rig.checks


def test_solvers_agree(small_rig):
    from cagetrack.coords.harmonic import harmonic_weights_on_tets
    from cagetrack.coords.tetmesh import tetrahedralize_cage

    mesh = tetrahedralize_cage(small_rig.cage_vertices, small_rig.cage_faces, edge_length=0.1)
    n = small_rig.cage_vertices.shape[0]
    lu = harmonic_weights_on_tets(mesh, small_rig.cage_faces, n, solver="superlu")
    chol = harmonic_weights_on_tets(mesh, small_rig.cage_faces, n, solver="cholespy")
    np.testing.assert_allclose(chol, lu, atol=1e-10)
