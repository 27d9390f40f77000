"""Metrics tables, the run summary and the report page."""

import json
import re

import jsonschema
import numpy as np
import pytest

from cagetrack.errors import InputError
from cagetrack.io.images import write_image
from cagetrack.io.tables import columns, read_table, sidecar_path, write_table
from cagetrack.report.page import SECTIONS, render_figures, render_report
from cagetrack.report.plots import view_grid, view_heatmap
from cagetrack.report.summary import benchmark_stats, summarize, validate_summary, worst_views
from cagetrack.score.overlays import overlay_name

CAMERAS = ["1", "2", "3"]
FRAMES = [0, 1, 2, 3, 4, 5]


def frame_rows():
    return [{"frame": f, "rms_error": 0.01 * f, "max_error": 0.03 * f,
             "edge_length_variation": 0.02 * f, "volume_variation": -0.01 * f,
             "silhouette_overlap_error": 0.01 * f, "silhouette_overlap_error_max": 0.02 * f,
             "tracking_misfit": None}
            for f in FRAMES]


def camera_rows():
    # View error 0.01 * (frame + camera index); camera "3" is worst in every frame.
    return [{"frame": f, "camera": c, "silhouette_overlap_error": 0.01 * (f + i),
             "observed_pixels": 1000, "rendered_pixels": 1000 + 10 * (f + i),
             "missing_pixels": 0, "extra_pixels": 10 * (f + i)}
            for f in FRAMES for i, c in enumerate(CAMERAS)]


CAPTURE = {"name": "toy", "root": "/data/toy", "units": "m", "fps": 30.0,
           "model_vertices": 1000, "model_faces": 1996, "template_diagonal": 2.0,
           "cameras": CAMERAS, "bytes_mesh_sequence": 600_000}
STAT = {"jobs": 1, "seconds": 2.0, "longest_seconds": 2.0, "max_rss_mb": 100.0}


def make_summary(**changes):
    args = dict(capture=CAPTURE, cage={"source": "generated", "genus": 0, "volume": 1.0},
                rig_parameters={"coordinates": "harmonic"}, rig_checks={"min_weight": 0.0},
                cage_vertices=100,
                fit={"constraint_fraction": 0.05, "laplacian_weight": 0.1, "seed": 0,
                     "weight_effective": 0.003},
                frame_rows=frame_rows(), camera_rows=camera_rows(),
                timings={s: STAT for s in ("prepare_cage", "rig", "fit", "regenerate",
                                           "score", "report")},
                storage={"animation": 30_000, "cages": 7_200, "usd": 80_000}, worst_count=2)
    return summarize(**{**args, **changes})


def test_table_round_trip_with_sidecar(tmp_path):
    path = tmp_path / "metrics.csv"
    rows = frame_rows()
    rows[1]["rms_error"] = 0.1 + 0.2                       # 0.30000000000000004 survives
    write_table(path, "frame_metrics", rows)
    assert path.read_text().splitlines()[0] == ",".join(columns("frame_metrics"))
    meta = json.loads(sidecar_path(path).read_text())
    assert sidecar_path(path).name == "metrics.csv.json"
    assert (meta["format"], meta["format_version"], meta["rows"]) == ("frame_metrics", 3, 6)
    assert read_table(path, "frame_metrics") == rows
    cams = tmp_path / "cameras.csv"
    write_table(cams, "camera_metrics", camera_rows())
    got = read_table(cams, "camera_metrics")
    assert got == camera_rows() and isinstance(got[0]["camera"], str)


def test_table_checks_on_writing(tmp_path):
    rows = frame_rows()
    with pytest.raises(ValueError, match=r"row 0: rms_error must be >= 0, got -1\.0"):
        write_table(tmp_path / "t.csv", "frame_metrics", [{**rows[0], "rms_error": -1.0}])
    with pytest.raises(ValueError, match="must be finite"):
        write_table(tmp_path / "t.csv", "frame_metrics", [{**rows[0], "max_error": np.nan}])
    with pytest.raises(ValueError, match="columns must be"):
        write_table(tmp_path / "t.csv", "frame_metrics", [{"frame": 0}])
    with pytest.raises(ValueError, match="unknown table format 'other'"):
        write_table(tmp_path / "t.csv", "other", rows)
    assert not list(tmp_path.iterdir())


@pytest.mark.parametrize("damage, message", [
    (lambda p: sidecar_path(p).unlink(), "cannot read the table's sidecar"),
    (lambda p: sidecar_path(p).write_text('{"format": "frame_metrics", "format_version": 1}'),
     "version 1, expected 'frame_metrics' version 3"),
    (lambda p: p.write_text("\n".join(p.read_text().splitlines()[:-1]) + "\n"),
     "has 5 rows, its sidecar says 6"),
    (lambda p: p.write_text(p.read_text().replace("frame,rms_error", "frame,rms")),
     "header must be frame,rms_error"),
    (lambda p: p.write_text(p.read_text().replace("\n3,", "\nthree,")),
     "line 5: invalid literal for int"),
])
def test_table_checks_on_reading(tmp_path, damage, message):
    path = tmp_path / "metrics.csv"
    write_table(path, "frame_metrics", frame_rows())
    damage(path)
    with pytest.raises(InputError, match=re.escape(message)):
        read_table(path, "frame_metrics")


def test_table_reading_names_the_camera_table(tmp_path):
    path = tmp_path / "cameras.csv"
    write_table(path, "camera_metrics", camera_rows())
    with pytest.raises(InputError, match="is format 'camera_metrics'"):
        read_table(path, "frame_metrics")


def test_worst_views_one_per_frame():
    rows = camera_rows()
    assert worst_views(rows, count=3) == [
        {"frame": 5, "camera": "3", "silhouette_overlap_error": 0.07},
        {"frame": 4, "camera": "3", "silhouette_overlap_error": 0.06},
        {"frame": 3, "camera": "3", "silhouette_overlap_error": 0.05}]
    assert worst_views(rows, count=0) == [] and len(worst_views(rows, count=99)) == 6
    with pytest.raises(ValueError, match="count must be >= 0"):
        worst_views(rows, count=-1)


def test_benchmark_stats(tmp_path):
    header = "s\th:m:s\tmax_rss\tmax_vms\tmax_uss\tmax_pss\tio_in\tio_out\tmean_load\tcpu_time\n"
    (tmp_path / "a.tsv").write_text(header + "2.5\t0:00:02\t120.5\t1\t1\t1\t0\t0\t50\t1\n")
    (tmp_path / "b.tsv").write_text(header + "4.0\t0:00:04\tNA\t1\t1\t1\t0\t0\t50\t1\n"
                                    + "1.0\t0:00:01\t300.0\t1\t1\t1\t0\t0\t50\t1\n")
    assert benchmark_stats([tmp_path / "a.tsv", tmp_path / "b.tsv"]) == {
        "jobs": 2, "seconds": 7.5, "longest_seconds": 4.0, "max_rss_mb": 300.0}
    (tmp_path / "c.tsv").write_text(header + "0.5\t0:00:00\tNA\t1\t1\t1\t0\t0\t50\t1\n")
    assert benchmark_stats([tmp_path / "c.tsv"])["max_rss_mb"] is None


def test_summary_known_values_and_schema():
    s = make_summary()
    validate_summary(s)
    rms = 0.01 * np.array(FRAMES)
    assert s["rms_error"] == pytest.approx(np.sqrt(np.mean(rms ** 2)))
    assert s["rms_error_pct_diag"] == pytest.approx(100 * s["rms_error"] / 2.0)
    assert s["max_error"] == pytest.approx(0.15)
    assert s["edge_length_variation"] == pytest.approx(0.05)
    assert s["edge_length_variation_max"] == pytest.approx(0.10)
    assert s["volume_variation"] == pytest.approx(np.sqrt(np.mean(rms ** 2)))
    assert s["volume_variation_max"] == pytest.approx(0.05)
    # Mean over the 18 views of 0.01 (f + i): 0.01 (2.5 + 1).
    assert s["silhouette_overlap_error"] == pytest.approx(0.035)
    assert s["silhouette_overlap_error_max"] == pytest.approx(0.07)
    assert s["silhouette_overlap_error_per_camera"] == pytest.approx(
        {"1": 0.025, "2": 0.035, "3": 0.045})
    assert [v["frame"] for v in s["worst_views"]] == [5, 4]
    assert (s["bytes_cage_sequence"], s["bytes_cages"], s["bytes_rig"]) == (30_000, 7_200, 22_800)
    assert s["bytes_mesh_positions_float32"] == 6 * 1000 * 12
    assert s["seconds"]["score"] == 2.0 and s["jobs"]["score"]["max_rss_mb"] == 100.0
    assert (s["first_frame"], s["last_frame"], s["cameras"]) == (0, 5, 3)


@pytest.mark.parametrize("change, path", [
    (lambda s: s.pop("silhouette_overlap_error"), "$"),
    (lambda s: s["seconds"].pop("score"), "$.seconds"),
    (lambda s: s.update(unknown_key=1), "$"),
    (lambda s: s.update(volume_variation=-0.1), "$.volume_variation"),
])
def test_summary_schema_rejects(change, path):
    s = make_summary()
    change(s)
    with pytest.raises(jsonschema.ValidationError) as info:
        validate_summary(s)
    assert info.value.json_path == path


def test_summary_needs_scores():
    with pytest.raises(ValueError, match="need scores of at least one frame"):
        make_summary(camera_rows=[])


def grid_files(tmp_path, frames):
    grid = {}
    for f in frames:
        for c in CAMERAS:
            for kind in ("wireframe", "overlap"):
                path = tmp_path / overlay_name(f, c, kind)
                write_image(path, np.full((500, 200, 3), 40 * CAMERAS.index(c), np.uint8))
                grid.setdefault((f, c), {})[kind] = path
    return grid


def test_report_page_has_every_section_and_only_inline_images(tmp_path):
    s = make_summary()
    picture = np.zeros((900, 300, 3), np.uint8)
    picture[:, :, 1] = 255
    worst = [(v, {"cage": picture, "wireframe": picture, "overlap": picture})
             for v in s["worst_views"]]
    figures = render_figures(frame_rows(), camera_rows(), units="m", camera_names=CAMERAS,
                             worst=worst, grid=grid_files(tmp_path, [0, 2, 5]))
    page = render_report(s, CAPTURE, frame_rows(), figures)
    for key, title in SECTIONS:
        assert f'<section id="{key}"><h2>{title}</h2>' in page
    sources = re.findall(r'<img src="([^"]*)"', page)
    # 2 plots, 2 worst views x 3 pictures, 3 frames x 3 cameras x 2 kinds.
    assert len(sources) == 2 + 6 + 18
    assert all(src.startswith(("data:image/png;base64,", "data:image/jpeg;base64,"))
               for src in sources)
    assert not re.search(r'(href|src)="(?!data:|#)', page)   # nothing outside the page
    # Thumbnails keep their aspect: 900 x 300 shown 560 high, 500 x 200 shown 240 high.
    assert 'width="187" height="560"' in page and 'width="96" height="240"' in page
    assert "frame 5, camera 3: 7.00%" in page
    assert "/data/toy" in page and "3n = 300 against 3m = 3000" in page


def test_report_grid_shows_evenly_spaced_frames(tmp_path):
    figures = render_figures(frame_rows(), camera_rows(), units="m", camera_names=CAMERAS,
                             worst=[], grid=grid_files(tmp_path, FRAMES), max_grid_frames=3)
    page = render_report(make_summary(), CAPTURE, frame_rows(), figures)
    shown = re.findall(r'<th rowspan="2">frame (\d+)</th>', page)
    assert shown == ["0", "2", "5"]
    assert "3 of the 6 overlay frames are shown" in page
    assert "No worst views were requested" in page


def test_report_names_an_unreadable_overlay(tmp_path):
    grid = grid_files(tmp_path, [0])
    grid[0, "1"]["overlap"].write_bytes(b"not a png")
    with pytest.raises(InputError, match="cam1_frame0000_overlap.png: cannot read overlay"):
        render_figures(frame_rows(), camera_rows(), units="m", camera_names=CAMERAS,
                       worst=[], grid=grid)


@pytest.mark.parametrize("choice, text", [("loo", "chosen by leave-one-out"),
                                          ("heldout", "chosen on the unconstrained vertices")])
def test_report_states_the_fit_settings_used(choice, text):
    s = make_summary(fit={"constraint_fraction": 0.05, "laplacian_weight": 0.0316, "seed": 3,
                          "weight_effective": 0.001, "weight_choice": choice,
                          "strategy": "even",
                          "options": {"rotations": True, "loss": "huber",
                                      "huber_threshold": 4.0, "iterations": 2,
                                      "temporal_weight": 0.5}})
    assert (s["weight_choice"], s["constraint_strategy"]) == (choice, "even")
    page = render_report(s, CAPTURE, frame_rows(), render_figures(
        frame_rows(), camera_rows(), units="m", camera_names=CAMERAS, worst=[], grid={}))
    assert "5% of the vertices, even, seed 3" in page
    assert f"0.0316 {text} (scale-free; 0.001 effective)" in page
    assert ("rotation-aware, huber loss at 4 sigma, 2 refinement passes, temporal weight 0.5"
            in page)


def test_vertex_errors_may_be_empty_and_read_back_as_none(tmp_path):
    """A tracked capture without ground truth has no vertex errors: empty cells, None."""
    row = {"frame": 3, "rms_error": None, "max_error": None, "edge_length_variation": 0.01,
           "volume_variation": -0.002, "silhouette_overlap_error": 0.03,
           "silhouette_overlap_error_max": 0.05, "tracking_misfit": None}
    path = tmp_path / "frames.csv"
    write_table(path, "frame_metrics", [row])
    assert path.read_text().splitlines()[1].startswith("3,,,0.01,")
    assert read_table(path, "frame_metrics") == [row]
    with pytest.raises(ValueError, match="edge_length_variation"):
        write_table(path, "frame_metrics", [{**row, "edge_length_variation": None}])


def test_a_view_left_unscored_is_a_hole_in_the_grid():
    rows = [{"frame": f, "camera": c, "silhouette_overlap_error": 0.01 * f + (c == "b")}
            for f in (4, 5, 6) for c in ("a", "b") if (f, c) != (5, "b")]
    frames, cameras, errors = view_grid(rows)
    np.testing.assert_array_equal(frames, [4, 5, 6])
    assert cameras == ["a", "b"]
    np.testing.assert_allclose(errors, [[0.04, 0.05, 0.06], [1.04, np.nan, 1.06]])
    assert view_heatmap(rows).startswith(b"\x89PNG")


def test_report_escapes_what_it_is_given(tmp_path):
    # A capture and camera name with markup in them reach the page as text.
    s = make_summary()
    s["capture"] = "<b>toy</b> & co"
    s["camera_names"] = ['1"><script>x</script>', "2"]
    page = render_report(s, CAPTURE, frame_rows(), render_figures(
        frame_rows(), camera_rows(), units="m", camera_names=CAMERAS, worst=[], grid={}))
    assert "<b>toy</b>" not in page and "&lt;b&gt;toy&lt;/b&gt; &amp; co" in page
    assert "<script>x</script>" not in page and "&lt;script&gt;x&lt;/script&gt;" in page


def test_one_jpeg_encoder_keeps_rgb_order_and_size():
    import base64

    import cv2

    from cagetrack.report.datauri import data_uri, jpeg_data_uri

    assert data_uri(b"\x00\xff", "image/png") == "data:image/png;base64,AP8="
    rgb = np.zeros((40, 60, 3), np.uint8)
    rgb[..., 0] = 200                                          # red
    for image, size in [(rgb, None), (rgb / 255.0, (30, 20))]:
        uri = jpeg_data_uri(image, size, quality=95)
        assert uri.startswith("data:image/jpeg;base64,")
        raw = np.frombuffer(base64.b64decode(uri.split(",", 1)[1]), np.uint8)
        back = cv2.cvtColor(cv2.imdecode(raw, cv2.IMREAD_COLOR), cv2.COLOR_BGR2RGB)
        assert back.shape == ((40, 60, 3) if size is None else (20, 30, 3))
        # A flat colour survives JPEG within a few levels.
        np.testing.assert_allclose(back.reshape(-1, 3).mean(axis=0), [200, 0, 0], atol=3)
