"""Multi-view scoring (cagetrack.score.scoring) and the overlay pictures of a view
(cagetrack.score.overlays)."""

import cv2
import numpy as np
import pytest

from cagetrack.capture.cameras import Camera
from cagetrack.capture.folder import load_capture
from cagetrack.capture.masks import _read_mask_fast, read_observed
from cagetrack.errors import InputError
from cagetrack.geom.raster import Outline
from cagetrack.io.images import read_image, read_mask, write_image
from cagetrack.io.meshio import read_mesh
from cagetrack.io.tables import columns
from cagetrack.score.overlap import wireframe_overlay
from cagetrack.score.overlays import (
    crop_box,
    find_overlays,
    overlay_name,
    parse_overlay_name,
    view_overlays,
)
from cagetrack.score.scoring import (
    compare_silhouettes,
    draw_view,
    mask_box,
    render_silhouette,
    render_window,
    score_frames,
)
from cagetrack.synth.capture import default_capture

# A camera 5 units in front of the z = 0 plane, 100 px focal length, 100 x 80 pixels:
# x in scene units maps to u = 20 x + 49.5, y to v = 20 y + 39.5.
CAMERA = Camera(name="c", K=[[100.0, 0, 49.5], [0, 100.0, 39.5], [0, 0, 1]], R=np.eye(3),
                t=[0.0, 0.0, 5.0], width=100, height=80)
SQUARE = np.array([[-1.0, -1.0, 0.0], [1.0, -1.0, 0.0], [1.0, 1.0, 0.0], [-1.0, 1.0, 0.0]])
SQUARE_FACES = np.array([[0, 1, 2], [0, 2, 3]])


@pytest.fixture(scope="module")
def capture(tmp_path_factory):
    """The tiny procedural capture: 6 frames, 4 cameras of 160 x 120."""
    return load_capture(default_capture(tmp_path_factory.mktemp("capture")).parent)


def test_square_rasterizes_to_its_known_area():
    # u spans [29.5, 69.5]: pixel centres 30..69; v spans [19.5, 59.5]: 20..59.
    mask = render_silhouette(SQUARE, SQUARE_FACES, CAMERA)
    assert mask.shape == (80, 100) and mask.sum() == 40 * 40
    assert mask[20:60, 30:70].all()


def test_triangles_behind_the_camera_are_left_out():
    behind = np.vstack([SQUARE, [[0.0, 0.0, -6.0]]])   # depth -1
    faces = np.vstack([SQUARE_FACES, [[0, 1, 4]]])
    np.testing.assert_array_equal(render_silhouette(behind, faces, CAMERA),
                                  render_silhouette(SQUARE, SQUARE_FACES, CAMERA))


def test_compare_silhouettes_counts_by_hand():
    observed = np.zeros((4, 5), bool)
    observed[1:3, 1:4] = True                        # 6 pixels
    rendered = np.zeros((4, 5), bool)
    rendered[1:3, 2:5] = True                        # 6 pixels, 4 shared
    got = compare_silhouettes(observed, rendered)
    assert got == {"silhouette_overlap_error": 4 / 6, "observed_pixels": 6,
                   "rendered_pixels": 6, "missing_pixels": 2, "extra_pixels": 2}
    assert set(got) == set(columns("camera_metrics")) - {"frame", "camera"}
    with pytest.raises(ValueError, match="observed silhouette is empty"):
        compare_silhouettes(np.zeros((4, 5), bool), rendered)


@pytest.mark.parametrize("kind", ["grey8", "rgb8", "grey16", "bilevel", "jpeg"])
def test_fast_mask_reading_equals_read_mask(tmp_path, kind):
    rng = np.random.default_rng(7)
    values = rng.integers(0, 256, (30, 40)).astype(np.uint8)
    values[0, :4] = (127, 128, 0, 255)               # both sides of the 0.5 threshold
    path = tmp_path / ("mask.jpg" if kind == "jpeg" else "mask.png")
    if kind == "grey8":
        write_image(path, values)
    elif kind == "rgb8":
        write_image(path, np.stack([values, 255 - values, values // 2], axis=2))
    elif kind == "grey16":
        write_image(path, values.astype(np.uint16) * 257 + 100)
    elif kind == "bilevel":
        cv2.imwrite(str(path), (values > 127).astype(np.uint8) * 255,
                    [cv2.IMWRITE_PNG_BILEVEL, 1])
    else:
        write_image(path, values)
    expected = read_mask(path, expect_size=(40, 30))
    np.testing.assert_array_equal(_read_mask_fast(path, (40, 30)), expected)
    assert expected.any() and not expected.all()


def test_fast_mask_reading_gives_read_masks_errors(tmp_path):
    path = tmp_path / "mask.png"
    write_image(path, np.zeros((30, 40), np.uint8))
    with pytest.raises(InputError, match="image is 40x30, expected 41x30"):
        _read_mask_fast(path, (41, 30))
    with pytest.raises(InputError, match="image file not found"):
        _read_mask_fast(tmp_path / "missing.png", (40, 30))


def test_a_view_with_an_empty_silhouette_is_left_out_of_the_scores(capture, tmp_path):
    # The subject out of one camera's view in one frame: that view gets no row and is not
    # in the frame's means; a frame out of every view cannot be scored.
    cameras = capture.load_cameras()
    copy = load_capture(default_capture(tmp_path / "c").parent)
    blank = np.zeros((cameras[0].height, cameras[0].width), np.uint8)
    write_image(copy.image_path("silhouettes", cameras[1].name, 3), blank)
    assert not read_observed(copy, cameras[1], 3).any()
    frames = [0, 3]
    truth, faces = zip(*(read_mesh(capture.mesh_path(f)) for f in frames))
    shifted = np.stack(truth) + np.array([0.05, 0.0, 0.0])
    full_frames, full_views = score_frames(capture, cameras, frames, shifted,
                                           np.stack(truth), faces[0])
    frame_rows, camera_rows = score_frames(copy, cameras, frames, shifted, np.stack(truth),
                                           faces[0])
    assert [(r["frame"], r["camera"]) for r in camera_rows] == [
        (r["frame"], r["camera"]) for r in full_views
        if (r["frame"], r["camera"]) != (3, cameras[1].name)]
    kept = [r["silhouette_overlap_error"] for r in camera_rows if r["frame"] == 3]
    assert frame_rows[1]["silhouette_overlap_error"] == pytest.approx(np.mean(kept))
    assert frame_rows[0] == full_frames[0]
    for cam in cameras:
        write_image(copy.image_path("silhouettes", cam.name, 3), blank)
    with pytest.raises(InputError, match=r"capture\.yaml: frame 3: every camera's "
                                         "silhouette is empty"):
        score_frames(copy, cameras, frames, shifted, np.stack(truth), faces[0])


def test_score_frames_is_zero_on_the_input_and_grows_with_an_offset(capture):
    cameras = capture.load_cameras()
    frames = [0, 3]
    truth, faces = zip(*(read_mesh(capture.mesh_path(f)) for f in frames))
    truth = np.stack(truth)
    drawn = {}
    frame_rows, camera_rows = score_frames(
        capture, cameras, frames, truth, truth, faces[0], overlay_views={(3, cameras[1].name)},
        on_overlays=lambda f, c, pictures: drawn.setdefault((f, c), pictures))
    assert [list(r) for r in frame_rows] == [columns("frame_metrics")] * 2
    assert [list(r) for r in camera_rows] == [columns("camera_metrics")] * 8
    assert all(r["silhouette_overlap_error"] == 0.0 for r in camera_rows)
    assert all(r["rms_error"] == 0.0 for r in frame_rows)
    assert set(drawn) == {(3, cameras[1].name)}
    assert set(drawn[3, cameras[1].name]) == {"wireframe", "overlap"}

    shifted = truth + np.array([0.05, 0.0, 0.0])
    frame_rows, camera_rows = score_frames(capture, cameras, frames, shifted, truth, faces[0])
    np.testing.assert_allclose([r["rms_error"] for r in frame_rows], 0.05)
    errors = np.array([r["silhouette_overlap_error"] for r in camera_rows]).reshape(2, 4)
    assert (errors.max(axis=1) > 0.05).all()
    np.testing.assert_allclose([r["silhouette_overlap_error"] for r in frame_rows],
                               errors.mean(axis=1))
    np.testing.assert_allclose([r["silhouette_overlap_error_max"] for r in frame_rows],
                               errors.max(axis=1))
    for r in camera_rows:
        assert r["missing_pixels"] + r["extra_pixels"] == pytest.approx(
            r["silhouette_overlap_error"] * r["observed_pixels"])


def test_scores_and_overlays_in_the_window_are_the_whole_images(capture):
    # Scoring in the silhouettes' window gives the whole image's counts and pictures: a
    # mesh moved off its silhouette, partly out of the picture, and one out of it.
    cameras = capture.load_cameras()
    frames = [1, 4]
    truth, faces = zip(*(read_mesh(capture.mesh_path(f)) for f in frames))
    faces = faces[0]
    moved = np.stack(truth) + np.array([[0.05, -0.02, 0.01], [1.0, 0.5, 0.0]])[:, None]
    views = {(f, c.name) for f in frames for c in cameras}
    drawn = {}
    frame_rows, camera_rows = score_frames(
        capture, cameras, frames, moved, np.stack(truth), faces, overlay_views=views,
        on_overlays=lambda f, c, pictures: drawn.setdefault((f, c), pictures))
    expected, cut = [], 0        # cut: views where the mesh leaves the picture
    for k, frame in enumerate(frames):
        for cam in cameras:
            observed = read_observed(capture, cam, frame)
            rendered = render_silhouette(moved[k], faces, cam)
            cut += bool(rendered[0].any() or rendered[-1].any() or rendered[:, 0].any()
                        or rendered[:, -1].any())
            expected.append({"frame": frame, "camera": cam.name,
                             **compare_silhouettes(observed, rendered)})
            # Drawn on the image as floats: the same pictures as on its 8-bit pixels.
            image = read_image(capture.image_path("images", cam.name, frame))
            assert image.dtype == np.float32
            whole = view_overlays(cam, moved[k], faces, observed, rendered, image=image)
            assert drawn[frame, cam.name].keys() == whole.keys()
            for kind, picture in whole.items():
                np.testing.assert_array_equal(drawn[frame, cam.name][kind], picture)
    assert camera_rows == expected
    assert cut and any(r["silhouette_overlap_error"] > 0.5 for r in camera_rows)


def test_mask_box_and_render_window():
    mask = np.zeros((6, 9), bool)
    assert mask_box(mask) is None
    mask[2, 3] = mask[4, 7] = True
    assert mask_box(mask) == (3, 2, 8, 5)
    # The square covers pixel centres 30..69 x 20..59; the window also holds the box.
    window, rendered = render_window(SQUARE, SQUARE_FACES, CAMERA, (80, 5, 90, 10))
    assert window == (30, 5, 90, 60) and rendered.shape == (55, 60)
    np.testing.assert_array_equal(rendered, render_silhouette(SQUARE, SQUARE_FACES,
                                                              CAMERA)[5:60, 30:90])
    behind = SQUARE + [0.0, 0.0, -10.0]
    assert render_window(behind, SQUARE_FACES, CAMERA, None)[0] is None
    assert render_window(behind, SQUARE_FACES, CAMERA, (1, 2, 3, 4))[0] == (1, 2, 3, 4)
    # A closed mesh drawn from its outline, and triangle by triangle where a vertex is
    # behind the camera: the same window and pixels as without the outline.
    cube = np.array([[x, y, z] for x in (-0.8, 0.8) for y in (-0.6, 0.6) for z in (-4.2, -3.7)])
    faces = np.array([[0, 1, 3], [0, 3, 2], [4, 6, 7], [4, 7, 5], [0, 4, 5], [0, 5, 1],
                      [2, 3, 7], [2, 7, 6], [0, 2, 6], [0, 6, 4], [1, 5, 7], [1, 7, 3]])
    outline = Outline(faces)
    rng = np.random.default_rng(4)
    for shift in [(0, 0, 0), (0.3, -0.2, 0.5), (0, 0, 4.0), (0.1, 0, -1.0)] + list(
            rng.normal(size=(5, 3))):
        vertices = cube + shift
        plain = render_window(vertices, faces, CAMERA, (40, 30, 45, 33))
        window, rendered = render_window(vertices, faces, CAMERA, (40, 30, 45, 33),
                                         outline=outline)
        assert window == plain[0]
        np.testing.assert_array_equal(rendered, plain[1])


def test_zero_length_edges_of_the_truth_are_scored_and_logged(capture, caplog):
    # A real sequence's frames may hold a vertex twice: the scores stay finite and the
    # log says how many edges were left out.
    cameras = capture.load_cameras()
    truth, faces = read_mesh(capture.mesh_path(2))
    n = len(truth)
    truth = np.vstack([truth, truth[:1]])[None]
    faces = np.vstack([faces, [[0, n, faces[0, 1]]]])
    with caplog.at_level("WARNING", logger="cagetrack"):
        frame_rows, _ = score_frames(capture, cameras, [2], 1.01 * truth, truth, faces)
    assert frame_rows[0]["edge_length_variation"] == pytest.approx(0.01)
    # tracking_misfit is None: a fit has no tracker's misfit.
    assert np.isfinite([v for v in frame_rows[0].values() if v is not None]).all()
    assert [r.getMessage() for r in caplog.records] == [
        "1 of 1 frames have zero-length edges in the reference mesh (up to 1 a frame): left "
        "out of their edge-length variation"]


def test_score_frames_checks_its_arguments(capture):
    cameras = capture.load_cameras()
    vertices, faces = read_mesh(capture.mesh_path(0))
    with pytest.raises(ValueError, match=r"must be \(2, m, 3\), got \(1, 818, 3\)"):
        score_frames(capture, cameras, [0, 1], vertices[None], vertices[None], faces)
    with pytest.raises(ValueError, match="on_overlays is required"):
        score_frames(capture, cameras, [0], vertices[None], vertices[None], faces,
                     overlay_views={(0, cameras[0].name)})


def test_crop_box_known_values():
    mask = np.zeros((100, 200), bool)
    mask[40:60, 50:90] = True                        # 40 wide, 20 high
    assert crop_box(mask, margin=0.1, min_margin=2) == (46, 36, 94, 64)
    assert crop_box(mask, margin=0.0, min_margin=16) == (34, 24, 106, 76)
    # Points widen the box; non-finite ones are ignored; the image clips it.
    points = np.array([[10.2, 95.5], [np.nan, 0.0]])
    assert crop_box(mask, points=points, margin=0.0, min_margin=8) == (2, 32, 98, 100)
    assert crop_box(np.zeros((10, 20), bool)) == (0, 0, 20, 10)
    with pytest.raises(ValueError, match=r"points must be \(n, 2\), got \(3,\)"):
        crop_box(mask, points=np.zeros(3))


def test_view_overlays_are_cropped_alike_and_coloured():
    observed = render_silhouette(SQUARE, SQUARE_FACES, CAMERA)
    rendered = render_silhouette(SQUARE + [0.5, 0.0, 0.0], SQUARE_FACES, CAMERA)  # 10 px right
    image = np.full((80, 100, 3), 0.5, np.float32)
    cage = (SQUARE * 1.3 + [0.0, 0.0, 0.2], SQUARE_FACES)
    out = view_overlays(CAMERA, SQUARE + [0.5, 0.0, 0.0], SQUARE_FACES, observed, rendered,
                        image=image, cage=cage)
    assert set(out) == {"wireframe", "overlap", "cage"}
    shapes = {v.shape for v in out.values()}
    assert len(shapes) == 1 and all(v.dtype == np.uint8 for v in out.values())
    # Columns: the cage (u in [24.5, 74.5] at depth 5.2) and the silhouettes (30..79) span
    # 24..79, widened by 16 px: 8..95. Rows: 14..64 widened, clipped to the image.
    x0, y0 = 8, 0
    assert shapes.pop() == (80, 96 - x0, 3)
    overlap = out["overlap"]
    assert tuple(overlap[40 - y0, 35 - x0]) == (255, 40, 40)     # observed only: red
    assert tuple(overlap[40 - y0, 75 - x0]) == (40, 90, 255)     # rendered only: blue
    assert tuple(overlap[40 - y0, 50 - x0]) == (200, 255, 200)   # both: pale green
    wire = out["wireframe"]
    top_edge = wire[19 - y0:21 - y0, 55 - x0]                 # v = 19.5, anti-aliased
    assert top_edge[:, 1].max() > 180 and top_edge[:, 0].max() <= 128
    cage_picture = out["cage"]
    assert cage_picture[2 - y0, 2 - x0].tolist() == [235, 235, 235]            # background
    # Without an image the wireframe is drawn over the observed silhouette in grey.
    bare = view_overlays(CAMERA, SQUARE, SQUARE_FACES, observed, observed)
    assert set(bare) == {"wireframe", "overlap"}
    assert bare["wireframe"][2, 2].tolist() == [32, 32, 32]       # crop (14, 4): outside
    assert bare["wireframe"][45 - 4, 35 - 14].tolist() == [96, 96, 96]   # inside, off edges
    with pytest.raises(ValueError, match=r"silhouettes must be \(80, 100\)"):
        view_overlays(CAMERA, SQUARE, SQUARE_FACES, observed[:-1], rendered)


def test_wireframe_opacity_and_thickness():
    image = np.full((20, 30, 3), 100, np.uint8)
    uv = np.array([[2.0, 10.0], [27.0, 10.0], [14.0, 18.0]])   # top edge along row 10
    faces = np.array([[0, 1, 2]])
    solid = wireframe_overlay(image, uv, faces, color=(0, 200, 0))
    half = wireframe_overlay(image, uv, faces, color=(0, 200, 0), opacity=0.5)
    assert solid[10, 8, 1] > 180 and solid[10, 8, 0] < 20         # anti-aliased green
    # Half opacity: the mean of the solid drawing and the image, pixel by pixel.
    np.testing.assert_allclose(half, (solid.astype(float) + image) / 2, atol=0.51)
    assert (half[:9] == 100).all()                                 # untouched above
    thick = wireframe_overlay(image, uv, faces, color=(0, 200, 0), thickness=3)
    assert (thick[9:12, 8] != 100).any(axis=1).all() and (solid[8, 8] == 100).all()
    with pytest.raises(ValueError, match="opacity must be in"):
        wireframe_overlay(image, uv, faces, opacity=0.0)
    with pytest.raises(ValueError, match="thickness must be an integer >= 1"):
        wireframe_overlay(image, uv, faces, thickness=0)


def test_draw_view_from_the_capture(capture):
    cam = capture.load_cameras()[2]
    vertices, faces = read_mesh(capture.mesh_path(4))
    cage = (vertices[:8] * 1.1, np.array([[0, 1, 2], [2, 3, 4]]))
    out = draw_view(capture, cam, 4, vertices, faces, cage=cage)
    assert set(out) == {"wireframe", "overlap", "cage"}
    # The input mesh itself: no red or blue in the overlap picture.
    colours, counts = np.unique(out["overlap"].reshape(-1, 3), axis=0, return_counts=True)
    found = dict(zip(map(tuple, colours), counts))
    assert (255, 40, 40) not in found and (40, 90, 255) not in found
    assert found[200, 255, 200] == read_observed(capture, cam, 4).sum()


def test_overlay_names_round_trip_and_are_found(tmp_path):
    name = overlay_name(17, "cam_2", "overlap")
    assert name == "camcam_2_frame0017_overlap.png"
    assert parse_overlay_name(name) == (17, "cam_2", "overlap")
    assert parse_overlay_name("camx_frame0001_other.png") is None
    assert parse_overlay_name("notes.txt") is None
    with pytest.raises(ValueError, match="kind must be one of"):
        overlay_name(1, "1", "other")
    for folder, frame in (("a", 3), ("b", 30)):
        for kind in ("wireframe", "overlap"):
            write_image(tmp_path / folder / overlay_name(frame, "1", kind), np.zeros((2, 2)))
    (tmp_path / "a" / "readme.png").write_bytes(b"")
    found = find_overlays([tmp_path / "a", tmp_path / "b", tmp_path / "missing"])
    assert set(found) == {(3, "1"), (30, "1")}
    assert found[30, "1"]["overlap"] == tmp_path / "b" / "cam1_frame0030_overlap.png"
