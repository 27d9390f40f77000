import cv2
import numpy as np
import pytest

import cagetrack.geom.raster as raster
import cagetrack.geom.scanline as scanline
from cagetrack.geom.raster import Outline, rasterize_silhouette, render_shaded

W, H = 64, 48
TWO = np.array([[[5.3, 4.1], [50.7, 10.2], [20.2, 40.9]],    # overlapping triangles
                [[10.6, 35.3], [60.1, 30.8], [30.4, 2.2]]])


def centres_inside(tris, width=W, height=H):
    """(t, h, w) bool: pixel centres inside each closed triangle, by edge-function signs."""
    tris = np.asarray(tris, dtype=np.float64)[:, None, None]         # (t, 1, 1, 3, 2)
    y, x = np.mgrid[0:height, 0:width].astype(np.float64)
    a, b, c = tris[..., 0, :], tris[..., 1, :], tris[..., 2, :]

    def side(p, q):
        (px, py), (qx, qy) = np.moveaxis(p, -1, 0), np.moveaxis(q, -1, 0)
        return (qx - px) * (y - py) - (qy - py) * (x - px)

    d = np.stack([side(a, b), side(b, c), side(c, a)])
    return (d >= 0).all(axis=0) | (d <= 0).all(axis=0)


def as_mesh(tris):
    tris = np.array(tris, dtype=np.float64)  # a copy: callers may edit uv
    return tris.reshape(-1, 2), np.arange(tris.shape[0] * 3).reshape(-1, 3)


def icosphere(subdivisions):
    p = (1 + 5 ** 0.5) / 2
    v = np.array([[-1, p, 0], [1, p, 0], [-1, -p, 0], [1, -p, 0], [0, -1, p], [0, 1, p],
                  [0, -1, -p], [0, 1, -p], [p, 0, -1], [p, 0, 1], [-p, 0, -1], [-p, 0, 1]],
                 dtype=np.float64)
    f = np.array([[0, 11, 5], [0, 5, 1], [0, 1, 7], [0, 7, 10], [0, 10, 11], [1, 5, 9],
                  [5, 11, 4], [11, 10, 2], [10, 7, 6], [7, 1, 8], [3, 9, 4], [3, 4, 2],
                  [3, 2, 6], [3, 6, 8], [3, 8, 9], [4, 9, 5], [2, 4, 11], [6, 2, 10],
                  [8, 6, 7], [9, 8, 1]])
    for _ in range(subdivisions):
        edges = np.sort(f[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2), axis=1)
        unique, inverse = np.unique(edges, axis=0, return_inverse=True)
        mid = len(v) + inverse.reshape(-1, 3)  # indices of the midpoints of ab, bc, ca
        v = np.vstack([v, v[unique].mean(axis=1)])
        a, b, c = f.T
        ab, bc, ca = mid.T
        f = np.concatenate([np.stack(s, 1) for s in
                            ((a, ab, ca), (b, bc, ab), (c, ca, bc), (ab, bc, ca))])
    return v / np.linalg.norm(v, axis=1, keepdims=True), f


def test_two_overlapping_triangles_give_their_union():
    inside = centres_inside(TWO)
    assert (inside[0] & inside[1]).sum() > 300  # a real overlap
    got = rasterize_silhouette(*as_mesh(TWO), width=W, height=H)
    np.testing.assert_array_equal(got, inside.any(axis=0))


def test_naive_fillpoly_punches_holes_where_we_do_not():
    union = centres_inside(TWO).any(axis=0)
    naive = np.zeros((H, W), np.uint8)
    cv2.fillPoly(naive, list(np.round(TWO * 16).astype(np.int32)), 1, cv2.LINE_8, 4)
    assert (union & (naive == 0)).sum() > 300  # even-odd rule: the overlap is lost
    np.testing.assert_array_equal(rasterize_silhouette(*as_mesh(TWO), width=W, height=H),
                                  union)


def test_random_triangles_partly_off_screen():
    rng = np.random.default_rng(0)
    tris = rng.uniform([-30, -30], [W + 30, H + 30], size=(150, 3, 2))
    tris = tris[:, :1] + (tris - tris[:, :1]) * rng.uniform(0.05, 0.4, size=(150, 1, 1))
    expected = centres_inside(tris).any(axis=0)
    got = rasterize_silhouette(*as_mesh(tris), width=W, height=H)
    np.testing.assert_array_equal(got, expected)
    assert 0 < expected.sum() < W * H


def test_batches_give_the_same_result(monkeypatch):
    rng = np.random.default_rng(0)
    uv, faces = as_mesh(rng.uniform([-10, -10], [W + 10, H + 10], size=(60, 3, 2)))
    whole = rasterize_silhouette(uv, faces, width=W, height=H)
    monkeypatch.setattr(scanline, "_BATCH_PIXELS", 50)
    np.testing.assert_array_equal(rasterize_silhouette(uv, faces, width=W, height=H), whole)


def test_a_window_is_the_whole_images_pixels_there():
    # Random triangles partly off-screen, among them tiny ones and a closed sphere seen
    # from outside; every window, at the image's borders or inside, on or off the
    # triangles, holds exactly the whole image's pixels.
    rng = np.random.default_rng(3)
    tris = rng.uniform([-30, -30], [W + 30, H + 30], size=(80, 3, 2))
    tris = tris[:, :1] + (tris - tris[:, :1]) * rng.uniform(0.01, 0.5, size=(80, 1, 1))
    uv, faces = as_mesh(tris)
    v, f = icosphere(2)
    sphere = perspective(v, 0.4, 0.2)
    for uv, faces, closed in [(uv, faces, False), (sphere, f, True)]:
        whole = rasterize_silhouette(uv, faces, width=W, height=H, closed=closed)
        assert whole.any()
        x0, y0, x1, y1 = raster.covered_box(uv, faces, width=W, height=H)
        outside = whole.copy()
        outside[y0:y1, x0:x1] = False
        assert not outside.any()
        windows = [(0, 0, W, H), (x0, y0, x1, y1), (0, 0, 1, 1), (W - 1, H - 1, W, H),
                   (5, 7, 40, 11), (20, 0, 21, H)]
        for _ in range(20):
            (wx0, wx1), (wy0, wy1) = (np.sort(rng.choice(n + 1, 2, replace=False))
                                      for n in (W, H))
            windows.append((int(wx0), int(wy0), int(wx1), int(wy1)))
        for wx0, wy0, wx1, wy1 in windows:
            got = rasterize_silhouette(uv, faces, width=W, height=H, closed=closed,
                                       window=(wx0, wy0, wx1, wy1))
            np.testing.assert_array_equal(got, whole[wy0:wy1, wx0:wx1])


def test_covered_box_known_values_and_bad_windows():
    # u spans [5.3, 50.7] -> pixel centres 6..50; v spans [4.1, 40.9] -> 5..40.
    uv, faces = as_mesh(TWO[:1])
    assert raster.covered_box(uv, faces, width=W, height=H) == (6, 5, 51, 41)
    assert raster.covered_box(uv, faces, width=30, height=20) == (6, 5, 30, 20)
    assert raster.covered_box(uv - 100, faces, width=W, height=H) is None
    assert raster.covered_box(uv, faces[:0], width=W, height=H) is None
    for window in [(0, 0, W + 1, H), (3, 0, 3, H), (-1, 0, 5, 5), (0.5, 0, 5, 5)]:
        with pytest.raises(ValueError, match="window must be integers"):
            rasterize_silhouette(uv, faces, width=W, height=H, window=window)


def test_tiling_has_no_cracks_where_centres_lie_on_shared_edges():
    # Quads 14 x 6 px split along alternating diagonals: each diagonal (slope 7/3, not
    # exact in binary) passes through a pixel centre at its midpoint.
    gx, gy = np.meshgrid(np.arange(4, 61, 14), np.arange(3, 46, 6))   # 8 rows of 5
    uv = np.stack([gx.ravel(), gy.ravel()], 1).astype(np.float64)
    i = (np.arange(7)[:, None] * 5 + np.arange(4)).ravel()          # top-left of each quad
    a, b, c, d = i, i + 1, i + 6, i + 5                               # clockwise on screen
    flip = (i // 5 + i % 5) % 2 == 1
    faces = np.concatenate([np.where(flip[:, None], np.stack([a, b, d], 1),
                                     np.stack([a, b, c], 1)),
                            np.where(flip[:, None], np.stack([b, c, d], 1),
                                     np.stack([a, c, d], 1))])
    got = rasterize_silhouette(uv, faces, width=W, height=H)
    expected = np.zeros((H, W), bool)
    expected[3:46, 4:61] = True
    np.testing.assert_array_equal(got, expected)


def test_cube_seen_face_on_is_a_square():
    corners = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)], float)
    faces = np.array([[0, 1, 3], [0, 3, 2], [4, 6, 7], [4, 7, 5], [0, 4, 5], [0, 5, 1],
                      [2, 3, 7], [2, 7, 6], [0, 2, 6], [0, 6, 4], [1, 5, 7], [1, 7, 3]])
    uv = corners[:, :2] * 20 + [31.7, 23.3]  # orthographic along z: x in [11.7, 51.7]
    got = rasterize_silhouette(uv, faces, width=W, height=H)
    expected = np.zeros((H, W), bool)
    expected[4:44, 12:52] = True
    np.testing.assert_array_equal(got, expected)


def test_sphere_projects_to_a_disc():
    v, f = icosphere(3)  # 1280 faces; many overlap in projection (front and back)
    radius, centre = 20.0, np.array([31.2, 23.7])
    uv = v[:, :2] * radius + centre
    got = rasterize_silhouette(uv, f, width=W, height=H)
    y, x = np.mgrid[0:H, 0:W]
    dist = np.hypot(x - centre[0], y - centre[1])
    assert got[dist < radius - 0.5].all()      # the inscribed polygon is within 0.5 px
    assert not got[dist > radius].any()
    assert got.sum() == pytest.approx(np.pi * radius ** 2, rel=0.03)


def perspective(vertices, yaw, pitch, distance=6.0, focal=90.0):
    """Pixels of points (n, 3) seen from ``distance`` along a rotated axis, all in front."""
    cy, sy, cp, sp = np.cos(yaw), np.sin(yaw), np.cos(pitch), np.sin(pitch)
    rotation = np.array([[cy, 0, sy], [0, 1, 0], [-sy, 0, cy]]) @ \
        np.array([[1, 0, 0], [0, cp, -sp], [0, sp, cp]])
    x = vertices @ rotation.T + [0.0, 0.0, distance]
    assert (x[:, 2] > 0).all()
    return focal * x[:, :2] / x[:, 2:] + [W / 2, H / 2]


@pytest.mark.parametrize("yaw, pitch", [(0.0, 0.0), (0.7, 0.3), (2.1, -1.0), (4.0, 1.3)])
def test_a_closed_surface_needs_one_orientation_of_its_triangles(yaw, pitch):
    """Half the triangles draw the same silhouette of a closed surface: a bumpy sphere
    (folds overlap in projection) and a second one through it (the two intersect)."""
    v, f = icosphere(3)
    bumpy = v * (1.0 + 0.35 * np.sin(3 * v[:, :1]) * np.cos(2 * v[:, 1:2]))
    vertices = np.vstack([bumpy, 0.6 * v + [0.9, 0.2, 0.0]])
    faces = np.vstack([f, f + len(v)])
    uv = perspective(vertices, yaw, pitch)
    every = rasterize_silhouette(uv, faces, width=W, height=H)
    assert every.sum() > 300
    np.testing.assert_array_equal(
        rasterize_silhouette(uv, faces, width=W, height=H, closed=True), every)
    np.testing.assert_array_equal(
        rasterize_silhouette(uv, faces[:, ::-1], width=W, height=H, closed=True), every)
    # An open surface (a cap of the bumpy sphere) is not drawn whole by one orientation:
    # the flag is the caller's promise.
    cap = f[bumpy[f].mean(axis=1)[:, 2] > 0.3]
    whole = rasterize_silhouette(uv, cap, width=W, height=H)
    assert any(not np.array_equal(
        rasterize_silhouette(uv, side, width=W, height=H, closed=True), whole)
        for side in (cap, cap[:, ::-1]))


def test_an_outline_draws_what_one_orientation_of_the_triangles_draws():
    # A bumpy sphere through another one, seen from 60 random places, near and far, at
    # the image's borders and off them, whole and in windows: the same pixels, also
    # where a vertex sits on a pixel row or a triangle is seen edge-on (drawn triangle by
    # triangle).
    v, f = icosphere(3)
    bumpy = v * (1.0 + 0.35 * np.sin(3 * v[:, :1]) * np.cos(2 * v[:, 1:2]))
    vertices = np.vstack([bumpy, 0.6 * v + [0.9, 0.2, 0.0]])
    faces = np.vstack([f, f + len(v)])
    outline = Outline(faces)
    rng = np.random.default_rng(8)
    for i in range(60):
        uv = perspective(vertices, rng.uniform(0, 7), rng.uniform(-1.5, 1.5),
                         distance=rng.uniform(2.5, 8), focal=rng.uniform(20, 300))
        uv += rng.uniform(-30, 30, 2)
        if i % 10 == 1:
            uv[5, 1] = np.round(uv[5, 1])              # a vertex on a pixel row
        if i % 10 == 2:
            uv[faces[7, 2]] = (uv[faces[7, 0]] + uv[faces[7, 1]]) / 2   # edge-on
        whole = rasterize_silhouette(uv, faces, width=W, height=H, closed=True)
        np.testing.assert_array_equal(outline.rasterize(uv, width=W, height=H), whole)
        assert outline.box(uv, width=W, height=H) == raster.covered_box(uv, faces, width=W,
                                                                         height=H)
        (x0, x1), (y0, y1) = (np.sort(rng.choice(n + 1, 2, replace=False)) for n in (W, H))
        np.testing.assert_array_equal(
            outline.rasterize(uv, width=W, height=H, window=(x0, y0, x1, y1)),
            whole[y0:y1, x0:x1])
    with pytest.raises(ValueError, match="closed, consistently oriented"):
        Outline(faces[1:])
    # Vertices no triangle uses count for no box.
    spare = Outline(faces + 1)
    uv = np.vstack([[[-1e3, 2e3]], perspective(vertices, 1.0, 0.3)])
    assert spare.box(uv, width=W, height=H) == raster.covered_box(uv, faces + 1, width=W,
                                                                   height=H)
    # uv checked against the triangles as rasterize_silhouette checks it.
    uv[0] = np.nan                                    # a vertex no triangle uses
    spare.rasterize(uv, width=W, height=H)
    for bad, match in [(uv[:-1], "faces index vertices outside"),
                       (np.where(np.arange(len(uv))[:, None] == 7, np.inf, uv), "non-finite"),
                       (uv[:, :1], r"uv must be \(n, 2\)")]:
        for draw in (spare.box, spare.rasterize):
            with pytest.raises(ValueError, match=match):
                draw(bad, width=W, height=H)


def test_off_screen_and_huge_triangles():
    far = [[[-500.0, -500.0], [-400.0, -500.0], [-450.0, -400.0]]]
    assert not rasterize_silhouette(*as_mesh(far), width=W, height=H).any()
    huge = [[[-1e12, -1e12], [1e12, -1e12], [0.0, 1e12]]]
    assert rasterize_silhouette(*as_mesh(huge), width=W, height=H).all()
    empty = rasterize_silhouette(np.zeros((0, 2)), np.zeros((0, 3), int), width=W, height=H)
    assert empty.shape == (H, W) and not empty.any()


def test_bad_input_is_rejected():
    uv, faces = as_mesh([[[0, 0], [5, 0], [0, 5]]])
    with pytest.raises(ValueError, match=r"uv must be \(n, 2\), got \(3, 3\)"):
        rasterize_silhouette(np.zeros((3, 3)), faces, width=W, height=H)
    with pytest.raises(ValueError, match="outside 0..2"):
        rasterize_silhouette(uv, faces + 1, width=W, height=H)
    with pytest.raises(ValueError, match="non-finite"):
        rasterize_silhouette(np.where(uv == 5, np.inf, uv), faces, width=W, height=H)
    with pytest.raises(ValueError, match="integers"):
        rasterize_silhouette(uv, faces.astype(float), width=W, height=H)


def test_render_shaded_covers_the_silhouette_and_paints_near_over_far():
    uv, faces = as_mesh(TWO)
    depth = np.array([5.0, 5, 5, 2, 2, 2])  # second triangle nearer
    normals = np.array([[0.0, 0.0, -1.0], [0.0, 3.0, 0.0]])  # lit head-on / edge-on
    background = np.random.default_rng(0).integers(0, 256, (H, W, 3), dtype=np.uint8)
    img = render_shaded(uv, depth, normals, faces, width=W, height=H, background=background,
                        color=(200, 100, 40))
    inside = centres_inside(TWO)
    np.testing.assert_array_equal(img[~inside.any(axis=0)], background[~inside.any(axis=0)])
    np.testing.assert_array_equal(img[inside[0] & ~inside[1]], [[200, 100, 40]] * int(
        (inside[0] & ~inside[1]).sum()))
    np.testing.assert_array_equal(img[inside[1]], [[50, 25, 10]] * int(inside[1].sum()))
    # triangles reaching behind the camera are skipped; default background is mid grey
    img = render_shaded(uv, depth - 3.0, None, faces, width=W, height=H)
    np.testing.assert_array_equal(img[~inside[0]], 128)
    np.testing.assert_array_equal(img[inside[0]], [[220, 190, 170]] * int(inside[0].sum()))


def test_render_shaded_skips_triangles_through_the_camera_plane():
    uv, faces = as_mesh(TWO)
    uv[4] = np.inf  # a vertex of the second triangle at depth 0 projects to infinity
    depth = np.array([5.0, 5, 5, 2, 0, 2])
    img = render_shaded(uv, depth, None, faces, width=W, height=H)
    inside = centres_inside(TWO)[0]
    assert (img[inside] == [220, 190, 170]).all() and (img[~inside] == 128).all()
    with pytest.raises(ValueError, match="non-finite"):
        rasterize_silhouette(uv, faces, width=W, height=H)
