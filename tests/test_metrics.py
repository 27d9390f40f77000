import numpy as np
import pytest

from cagetrack.coords.subspace import subspace_projection
from cagetrack.geom.mesh import edge_lengths
from cagetrack.score.metrics import shape_errors
from cagetrack.synth.figures import capsule


def test_uniform_scaling_known_values():
    v, f = capsule(around=10, along=6, cap_rings=3)
    scale = 1.1
    truth = np.stack([v, v])
    regen = np.stack([v, scale * v])
    e = shape_errors(regen, truth, f)
    np.testing.assert_allclose(e["rms_error"], [0, (scale - 1) * np.sqrt((v ** 2).sum(1).mean())])
    np.testing.assert_allclose(e["max_error"], [0, (scale - 1) * np.linalg.norm(v, axis=1).max()])
    np.testing.assert_allclose(e["edge_length_variation"], [0, scale - 1], atol=1e-12)
    np.testing.assert_allclose(e["volume_variation"], [0, scale ** 3 - 1], atol=1e-12)


def test_rigid_motion_changes_positions_not_shape():
    v, f = capsule(around=10, along=6, cap_rings=3)
    c, s = np.cos(0.4), np.sin(0.4)
    rot = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])
    e = shape_errors((v @ rot.T)[None], v[None], f)
    assert e["rms_error"][0] > 0.01
    assert e["edge_length_variation"][0] < 1e-12 and abs(e["volume_variation"][0]) < 1e-12


def test_edge_lengths_are_numpys_norms_to_the_last_bit():
    rng = np.random.default_rng(6)
    v = rng.normal(size=(5, 300, 3)) * rng.lognormal(0.0, 3.0, size=(5, 300, 3))
    edges = rng.integers(0, 300, size=(700, 2))
    np.testing.assert_array_equal(edge_lengths(v, edges),
                                  np.linalg.norm(v[:, edges[:, 0]] - v[:, edges[:, 1]],
                                                 axis=2))
    np.testing.assert_array_equal(edge_lengths(v[2], edges),
                                  np.linalg.norm(v[2, edges[:, 0]] - v[2, edges[:, 1]],
                                                 axis=1))


def test_shape_mismatch():
    v, f = capsule(around=10, along=6, cap_rings=3)
    with pytest.raises(ValueError, match="must both be"):
        shape_errors(v[None], v[None, :-1], f)


def test_subspace_projection_recovers_the_span_and_leaves_orthogonal_residuals():
    rng = np.random.default_rng(9)
    h = rng.uniform(size=(200, 12))
    h /= h.sum(axis=1, keepdims=True)
    inside = np.einsum("mn,tnd->tmd", h, rng.normal(size=(4, 12, 3)))
    np.testing.assert_allclose(subspace_projection(h, inside), inside, atol=1e-12)
    frames = rng.normal(size=(4, 200, 3))
    residual = frames - subspace_projection(h, frames)
    np.testing.assert_allclose(np.einsum("mn,tmd->tnd", h, residual), 0.0, atol=1e-12)
    assert np.abs(residual).max() > 0.1
    with pytest.raises(ValueError, match="need"):
        subspace_projection(h, frames[:, :100])


def with_a_zero_length_edge(v, f):
    """The mesh with vertex 0 doubled and a sliver face on the copy: edge (0, copy) has
    length 0, and the sliver has no area."""
    n = len(v)
    return np.vstack([v, v[:1]]), np.vstack([f, [[0, n, f[0, 1]]]])


def test_zero_length_edges_are_left_out_and_counted():
    v, f = capsule(around=10, along=6, cap_rings=3)
    v, f = with_a_zero_length_edge(v, f)
    scale = 1.1
    e = shape_errors(np.stack([v, scale * v]), np.stack([v, v]), f)
    # The other edges scale by exactly 1.1; the degenerate one adds nothing (not inf/nan).
    np.testing.assert_allclose(e["edge_length_variation"], [0, scale - 1], atol=1e-12)
    np.testing.assert_array_equal(e["degenerate_edges"], [1, 1])
    np.testing.assert_allclose(e["volume_variation"], [0, scale ** 3 - 1], atol=1e-12)
    # Degenerate in the truth only: the regenerated edge has a length, still left out; the
    # copy's other edge (to f[0, 1]) counts like any.
    edges = len(np.unique(np.sort(np.vstack([f[:, [0, 1]], f[:, [1, 2]], f[:, [2, 0]]]),
                                  axis=1), axis=0))
    moved = v.copy()
    moved[-1] += 0.01
    other = np.linalg.norm(moved[-1] - v[f[0, 1]]), np.linalg.norm(v[0] - v[f[0, 1]])
    e = shape_errors(moved[None], v[None], f)
    assert e["degenerate_edges"][0] == 1
    assert e["edge_length_variation"][0] == pytest.approx(
        abs(other[0] - other[1]) / other[1] / (edges - 1), rel=1e-12)
    # Degenerate in the regenerated mesh only: an edge like any other (|0 - l*| / l* = 1).
    e = shape_errors(v[None], moved[None], f)
    assert e["degenerate_edges"][0] == 0
    assert e["edge_length_variation"][0] == pytest.approx(
        (1.0 + abs(other[1] - other[0]) / other[0]) / edges, rel=1e-12)
