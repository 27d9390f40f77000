import numpy as np
import scipy.sparse as sp

from cagetrack.coords.harmonic import harmonic_weights_on_tets, stiffness_matrix
from cagetrack.rig.store import read_rig, write_rig

# Local edges of a tet and, for each, its opposite edge.
_EDGES = [(0, 1), (0, 2), (0, 3), (1, 2), (1, 3), (2, 3)]
_OPPOSITE = [(2, 3), (1, 3), (1, 2), (0, 3), (0, 2), (0, 1)]


def cotangent_laplacian_3d(vertices, tets):
    """The tet mesh's cotangent Laplacian, (p, p) dense: L_ij = -1/6 sum over the tets at
    edge ij of |e_kl| cot(theta_kl), the opposite edge's length and dihedral angle; rows
    sum to zero. Written from the geometry, not from gradients (as stiffness_matrix is).
    Returns a scipy.sparse csr matrix."""
    p = vertices[tets]
    rows, cols, values = [], [], []
    for (i, j), (k, q) in zip(_EDGES, _OPPOSITE):
        edge = p[:, q] - p[:, k]
        unit = edge / np.linalg.norm(edge, axis=1, keepdims=True)

        def across(q):
            d = q - p[:, k]
            return d - np.einsum("td,td->t", d, unit)[:, None] * unit

        u, w = across(p[:, i]), across(p[:, j])
        cot = np.einsum("td,td->t", u, w) / np.linalg.norm(np.cross(u, w), axis=1)
        value = -np.linalg.norm(edge, axis=1) * cot / 6.0
        rows += [tets[:, i], tets[:, j]]
        cols += [tets[:, j], tets[:, i]]
        values += [value, value]
    n = len(vertices)
    off = sp.coo_matrix((np.concatenate(values), (np.concatenate(rows),
                                                  np.concatenate(cols))), shape=(n, n))
    return (off - sp.diags(np.asarray(off.sum(axis=1)).ravel())).tocsr()


def linear_on_faces(points, cage_vertices, cage_faces):
    """The cage's piecewise-linear hat functions at points on the cage, (q, n): each point's
    barycentric coordinates in a cage face that holds it (found by its plane and sides)."""
    out = np.full((len(points), len(cage_vertices)), np.nan)
    for face in cage_faces:
        a, b, c = cage_vertices[face]
        basis = np.column_stack([a - c, b - c])
        lam, *_ = np.linalg.lstsq(basis, (points - c).T, rcond=None)
        lam = np.vstack([lam, 1.0 - lam.sum(axis=0)]).T              # (q, 3)
        gap = np.linalg.norm(lam @ np.array([a, b, c]) - points, axis=1)
        inside = (gap < 1e-12) & (lam.min(axis=1) > -1e-12) & np.isnan(out[:, 0])
        out[inside] = 0.0
        out[np.ix_(inside, face)] = lam[inside]
    assert not np.isnan(out).any(), "a boundary point on no cage face"
    return out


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


def test_solvers_agree(small_rig, small_tetmesh):
    n = small_rig.cage_vertices.shape[0]
    lu = harmonic_weights_on_tets(small_tetmesh, small_rig.cage_faces, n, solver="superlu")
    chol = harmonic_weights_on_tets(small_tetmesh, small_rig.cage_faces, n, solver="cholespy")
    np.testing.assert_allclose(chol, lu, atol=1e-10)


def test_weights_on_the_tets_are_harmonic(small_rig, small_tetmesh):
    """Zero cotangent Laplacian at every interior node, the cage's linear-on-faces values
    at every boundary node."""
    mesh, cv, cf = small_tetmesh, small_rig.cage_vertices, small_rig.cage_faces
    weights = harmonic_weights_on_tets(mesh, cf, cv.shape[0])
    lap = cotangent_laplacian_3d(mesh.vertices, mesh.tets)
    # The FEM stiffness matrix the solver uses is this Laplacian (rounding only).
    scale = np.abs(lap.diagonal()).max()
    assert abs(stiffness_matrix(mesh.vertices, mesh.tets) - lap).max() < 1e-12 * scale
    interior = np.setdiff1d(np.arange(len(mesh.vertices)), mesh.boundary)
    assert interior.size > 0.3 * len(mesh.vertices)
    # A direct solve in double precision: residuals at rounding level of the diagonal
    # times the weights (at most 1).
    residual = lap[interior] @ weights
    assert np.abs(residual).max() < 1e-11 * scale
    np.testing.assert_allclose(weights[mesh.boundary],
                               linear_on_faces(mesh.vertices[mesh.boundary], cv, cf),
                               atol=1e-12)
