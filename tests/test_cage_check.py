"""Tests for cagetrack.cage.check and geom.distance: each cage defect is caught and
named; the geometric queries agree with closed-form answers on an axis-aligned box."""

import numpy as np
import pytest

from cagetrack.cage.check import check_cage
from cagetrack.errors import InputError
from cagetrack.geom.distance import signed_distance, surface_distance, winding_number

PATH = "cages/cage.obj"


def box(lo=(0.0, 0.0, 0.0), hi=(1.0, 1.0, 1.0), k=1):
    """Closed, outward-oriented box with a k x k grid of split quads on each side.

    Returns (n, 3) float64 vertices and (12 k^2, 3) int64 faces.
    """
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    s = np.linspace(0.0, 1.0, k + 1)
    u, v = (g.ravel() for g in np.meshgrid(s, s, indexing="ij"))
    ij = np.arange((k + 1) ** 2).reshape(k + 1, k + 1)
    a, b, c, d = ij[:-1, :-1].ravel(), ij[1:, :-1].ravel(), ij[1:, 1:].ravel(), ij[:-1, 1:].ravel()
    quads = np.concatenate([np.stack([a, b, c], 1), np.stack([a, c, d], 1)])  # CCW in (u, v)
    points, tris = [], []
    for axis in range(3):
        p, q = (axis + 1) % 3, (axis + 2) % 3  # (p, q, axis) is right-handed
        for side, flip in ((0.0, True), (1.0, False)):
            grid = np.zeros(((k + 1) ** 2, 3))
            grid[:, p], grid[:, q], grid[:, axis] = u, v, side
            t = quads[:, ::-1] if flip else quads  # CCW seen from outside
            tris.append(t + sum(len(x) for x in points))
            points.append(grid)
    unit, index = np.unique(np.round(np.concatenate(points), 9), axis=0, return_inverse=True)
    return lo + unit * (hi - lo), index.ravel()[np.concatenate(tris)]


def torus(n_major=12, n_minor=8, major=2.0, minor=0.5):
    """Closed, outward-oriented torus around the z axis: (n, 3) vertices, (f, 3) faces."""
    u, v = np.meshgrid(np.linspace(0, 2 * np.pi, n_major, endpoint=False),
                       np.linspace(0, 2 * np.pi, n_minor, endpoint=False), indexing="ij")
    ring = major + minor * np.cos(v)
    vertices = np.stack([ring * np.cos(u), ring * np.sin(u), minor * np.sin(v)], -1).reshape(-1, 3)
    i, j = np.meshgrid(np.arange(n_major), np.arange(n_minor), indexing="ij")
    a = (i * n_minor + j).ravel()
    b = (((i + 1) % n_major) * n_minor + j).ravel()
    c = (((i + 1) % n_major) * n_minor + (j + 1) % n_minor).ravel()
    d = (i * n_minor + (j + 1) % n_minor).ravel()
    return vertices, np.concatenate([np.stack([a, b, c], 1), np.stack([a, c, d], 1)])


def test_valid_box_report():
    v, f = box(k=2)
    report = check_cage(v, f, path=PATH)
    assert report["vertices"] == len(v) == 26
    assert report["faces"] == 48 and report["edges"] == 72
    assert report["components"] == 1 and report["genus"] == 0
    assert report["volume"] == pytest.approx(1.0)
    assert report["min_clearance"] is None


def test_torus_has_genus_one():
    report = check_cage(*torus(32, 16))
    assert report["genus"] == 1 and report["components"] == 1
    # Polygonal tube: a little under the smooth torus volume 2 pi^2 R r^2.
    assert report["volume"] == pytest.approx(2 * np.pi**2 * 2.0 * 0.5**2, rel=0.05)


def test_two_disjoint_boxes_are_two_components():
    v1, f1 = box()
    v2, f2 = box((3, 0, 0), (5, 1, 1))
    report = check_cage(np.vstack([v1, v2]), np.vstack([f1, f2 + len(v1)]))
    assert report["components"] == 2 and report["genus"] == 0
    assert report["volume"] == pytest.approx(3.0)


def test_min_clearance_matches_box():
    v, f = box(k=2)
    model = np.array([[0.5, 0.5, 0.5], [0.2, 0.5, 0.5], [0.5, 0.93, 0.6]])
    report = check_cage(v, f, model_vertices=model, path=PATH)
    assert report["min_clearance"] == pytest.approx(0.07)


def test_flipped_face_is_inconsistent():
    v, f = box()
    f[3] = f[3, ::-1]
    with pytest.raises(InputError,
                       match=r"^cages/cage\.obj: cage is inconsistently oriented: 3 edges"):
        check_cage(v, f, path=PATH)


def test_missing_face_is_open():
    v, f = box()
    with pytest.raises(InputError, match=r"^cages/cage\.obj: cage is not closed: 3 boundary edges"):
        check_cage(v, f[1:], path=PATH)


def test_duplicated_face_is_non_manifold():
    v, f = box()
    with pytest.raises(InputError, match=r"cage\.obj: cage is not 2-manifold: 3 edges are shared"):
        check_cage(v, np.vstack([f, f[:1]]), path=PATH)


def test_boxes_sharing_a_corner_are_non_manifold():
    v1, f1 = box()
    v2, f2 = box((1, 1, 1), (2, 2, 2))
    corner = np.flatnonzero((v2 == 1).all(axis=1))[0]
    # Weld the second box's corner onto the first's (1, 1, 1): a pinched "bowtie" vertex.
    index = np.arange(len(v2)) + len(v1) - (np.arange(len(v2)) > corner)
    index[corner] = np.flatnonzero((v1 == 1).all(axis=1))[0]
    v = np.vstack([v1, np.delete(v2, corner, axis=0)])
    with pytest.raises(InputError,
                       match=r"cage\.obj: cage is not 2-manifold: 1 vertices whose faces"):
        check_cage(v, np.vstack([f1, index[f2]]), path=PATH)


def test_all_flipped_is_inside_out():
    v, f = box()
    with pytest.raises(InputError, match=r"^cages/cage\.obj: cage is inside out"):
        check_cage(v, f[:, ::-1], path=PATH)


def test_repeated_index_is_degenerate():
    v, f = box()
    f[5] = [f[5, 0], f[5, 0], f[5, 1]]
    with pytest.raises(InputError, match=r"cage\.obj: 1 degenerate faces .*first: face 5"):
        check_cage(v, f, path=PATH)


def test_collinear_face_is_degenerate():
    v, f = box()
    v = np.vstack([v, (v[f[0, 0]] + v[f[0, 1]]) / 2])
    f = np.vstack([f, [f[0, 0], f[0, 1], len(v) - 1]])
    with pytest.raises(InputError, match=r"cage\.obj: 1 degenerate faces \(zero area"):
        check_cage(v, f, path=PATH)


def test_unused_vertex():
    v, f = box()
    with pytest.raises(InputError, match=r"cage\.obj: 1 cage vertices are not used"):
        check_cage(np.vstack([v, [5.0, 5.0, 5.0]]), f, path=PATH)


def test_overlapping_boxes_self_intersect():
    v1, f1 = box()
    v2, f2 = box((0.5, 0.5, 0.5), (1.5, 1.5, 1.5))
    with pytest.raises(InputError, match=r"^cages/cage\.obj: cage self-intersects: \d+ faces"):
        check_cage(np.vstack([v1, v2]), np.vstack([f1, f2 + len(v1)]), path=PATH)


def test_vertex_pushed_through_opposite_side_self_intersects():
    v, f = box(k=4)
    top_centre = np.flatnonzero(np.all(v == [0.5, 0.5, 1.0], axis=1))[0]
    v[top_centre, 2] = -0.5
    with pytest.raises(InputError, match=r"cage\.obj: cage self-intersects"):
        check_cage(v, f, path=PATH)


def test_model_vertex_outside_is_located():
    v, f = box(k=2)
    model = np.array([[0.5, 0.5, 0.5], [1.25, 0.5, 0.5], [0.3, 0.3, 0.3], [1.0, 0.5, 1.5]])
    with pytest.raises(InputError, match=r"cage\.obj: 2 of 4 model vertices are outside the cage "
                                         r"\(x \[1, 1\.25\], y \[0\.5, 0\.5\], z \[0\.5, 1\.5\]; "
                                         r"worst: vertex 3 at \(1, 0\.5, 1\.5\), 0\.5 outside\)"):
        check_cage(v, f, model_vertices=model, path=PATH)


def test_bad_indices_and_shapes():
    v, f = box()
    with pytest.raises(InputError, match=r"cage\.obj: faces index vertices outside 0\.\.7"):
        check_cage(v, f + 1, path=PATH)
    with pytest.raises(ValueError, match=r"vertices must be \(n, 3\), got \(8, 2\)"):
        check_cage(v[:, :2], f)
    with pytest.raises(ValueError, match=r"faces must be \(f, 3\), got \(12, 4\)"):
        check_cage(v, np.hstack([f, f[:, :1]]))
    with pytest.raises(ValueError, match=r"model_vertices must be \(n, 3\), got \(3,\)"):
        check_cage(v, f, model_vertices=[0.5, 0.5, 0.5])


def test_winding_number_is_one_inside_zero_outside():
    rng = np.random.default_rng(7)
    v, f = box((-1, -2, 0), (1, 2, 3), k=3)
    points = rng.uniform(-2, 4, size=(3000, 3))
    inside = np.all((points > [-1, -2, 0]) & (points < [1, 2, 3]), axis=1)
    assert 100 < inside.sum() < 2900
    w = winding_number(points, v, f)
    np.testing.assert_allclose(w, inside.astype(float), atol=1e-9)
    # Reversed orientation negates the winding number.
    np.testing.assert_allclose(winding_number(points, v, f[:, ::-1]), -w, atol=1e-12)


def test_signed_distance_matches_box_and_the_winding_number():
    rng = np.random.default_rng(5)
    lo, hi = np.array([-1.0, -2.0, 0.0]), np.array([1.0, 2.0, 3.0])
    v, f = box(lo, hi, k=2)
    points = rng.uniform(-3, 5, size=(2000, 3))
    inside = np.all((points > lo) & (points < hi), axis=1)
    signed, _, _ = signed_distance(points, v, f)
    np.testing.assert_allclose(np.abs(signed), surface_distance(points, v, f)[0], atol=0)
    np.testing.assert_array_equal(signed > 0, inside)
    # Spikes on the box: next to their sharp ridges and tips the nearest point is on an
    # edge or a vertex, where one face's normal gives the wrong side (27 of these points
    # here) and the pseudo-normals decide.
    v, f = box(lo=(-1.0, -1.0, -1.0), hi=(1.0, 1.0, 1.0), k=2)
    centres = np.flatnonzero((np.abs(v) < 1e-9).sum(axis=1) == 2)
    v[centres] *= 5.0
    points = (np.repeat(0.9 * v[centres], 400, axis=0)
              + rng.normal(scale=0.3, size=(400 * centres.size, 3)))
    signed, _, weights = signed_distance(points, v, f)
    assert (weights <= 1e-12).any(axis=1).sum() > 500
    np.testing.assert_array_equal(signed > 0, winding_number(points, v, f) > 0.5)


def test_surface_distance_matches_box():
    rng = np.random.default_rng(3)
    lo, hi = np.array([-1.0, -2.0, 0.0]), np.array([1.0, 2.0, 3.0])
    v, f = box(lo, hi, k=2)
    points = rng.uniform(-3, 5, size=(2000, 3))
    outside = np.linalg.norm(np.maximum(np.maximum(lo - points, points - hi), 0), axis=1)
    inside = np.minimum(points - lo, hi - points).min(axis=1)
    expected = np.where(np.all((points > lo) & (points < hi), axis=1), inside, outside)
    dist, face, weights = surface_distance(points, v, f)
    np.testing.assert_allclose(dist, expected, atol=1e-12)
    nearest = np.einsum("mk,mkj->mj", weights, v[f[face]])
    np.testing.assert_allclose(np.linalg.norm(points - nearest, axis=1), dist, atol=1e-12)
    assert weights.min() > -1e-12
    np.testing.assert_allclose(weights.sum(axis=1), 1.0)
