"""The capture folder: manifest validation and the one-line errors of bad input."""

import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml

from cagetrack.capture.folder import load_capture, missing_files
from cagetrack.capture.validate import check_corresponding
from cagetrack.errors import InputError
from cagetrack.io.meshio import read_mesh
from cagetrack.io.manifest import load_manifest, verify
from cagetrack.synth.capture import default_capture

REPO = Path(__file__).resolve().parent.parent


@pytest.fixture(scope="module")
def capture_dir(tmp_path_factory):
    out = tmp_path_factory.mktemp("capture")
    default_capture(out)
    return out


@pytest.fixture
def copy(capture_dir, tmp_path):
    dst = tmp_path / "capture"
    shutil.copytree(capture_dir, dst)
    return dst


def edit_manifest(folder, **changes):
    path = folder / "capture.yaml"
    doc = yaml.safe_load(path.read_text())
    doc.update(changes)
    path.write_text(yaml.safe_dump(doc))


def test_default_capture_loads_and_is_complete(capture_dir):
    cap = load_capture(capture_dir)
    assert cap.name == "synthetic" and cap.frames == list(range(6))
    cams = cap.load_cameras()
    assert len(cams) == 4
    assert missing_files(cap, [c.name for c in cams]) == []
    v = cap.read_frame(3, expect_vertices=818)
    assert v.shape == (818, 3) and np.isfinite(v).all()


def test_default_capture_matches_data_manifest(capture_dir):
    entry = load_manifest(REPO / "data_manifest.yaml")["synthetic"]
    assert verify(capture_dir, entry) == []


def test_missing_manifest(tmp_path):
    with pytest.raises(InputError, match=r"capture\.yaml: not found"):
        load_capture(tmp_path)


def test_schema_violation_names_file_and_place(copy):
    edit_manifest(copy, frames={"first": 0})
    with pytest.raises(InputError, match=r"capture\.yaml: at frames: 'last' is a required"):
        load_capture(copy)


def test_bad_pattern(copy):
    edit_manifest(copy, meshes="meshes/mesh_{frm:04d}.obj")
    with pytest.raises(InputError, match="meshes: pattern .* does not format"):
        load_capture(copy)


def test_vertex_count_mismatch(copy):
    path = copy / "meshes" / "mesh_0002.obj"
    lines = path.read_text().splitlines()
    path.write_text("\n".join(line for line in lines if not line.startswith("f")) + "\nv 0 0 0\n")
    with pytest.raises(InputError, match=r"mesh_0002\.obj: has 819 vertices, the template has 818"):
        load_capture(copy).read_frame(2, expect_vertices=818)


@pytest.mark.parametrize("threads", [1, 2, 3])
def test_mesh_checks_in_parallel_report_the_first_bad_frame(copy, threads):
    # Frames 2 (a vertex too many) and 4 (other triangles) are broken: however many
    # processes check them, frame 2's error is the one reported, in its own words.
    cap = load_capture(copy)
    template, faces = read_mesh(cap.template_path)
    paths = [cap.mesh_path(f) for f in cap.frames]
    lines = []
    check_corresponding(paths, template.shape[0], faces, threads=threads,
                        progress=lines.append)
    assert lines[-1] == f"meshes: {len(paths)}/{len(paths)} checked"
    with open(paths[2], "a") as fh:
        fh.write("v 0 0 0\n")
    text = paths[4].read_text().replace("\nf 1 ", "\nf 2 ", 1)
    paths[4].write_text(text)
    with pytest.raises(InputError, match=r"mesh_0002\.obj: has 819 vertices, the template "
                                         "has 818: frames must be in full correspondence"):
        check_corresponding(paths, template.shape[0], faces, threads=threads)
    with pytest.raises(InputError, match=r"mesh_0004\.obj: its triangles differ"):
        check_corresponding(paths[3:], template.shape[0], faces, threads=threads)


def run_check(folder, tmp_path):
    return subprocess.run([sys.executable, str(REPO / "stages" / "check_capture.py"),
                           "--capture", str(folder), "--out", str(tmp_path / "c.json")],
                          capture_output=True, text=True)


def test_check_stage_reports_missing_frames_in_one_line(copy, tmp_path):
    (copy / "meshes" / "mesh_0004.obj").unlink()
    proc = run_check(copy, tmp_path)
    assert proc.returncode == 2
    last = proc.stderr.strip().splitlines()[-1]
    assert last.startswith("error: ") and "1 files are missing: meshes/mesh_0004.obj" in last
    assert not (tmp_path / "c.json").exists()


def test_check_stage_reports_wrong_image_size(copy, tmp_path):
    from cagetrack.io.images import write_image

    write_image(copy / "cam0" / "silhouette_0000.png", np.zeros((10, 10), bool))
    proc = run_check(copy, tmp_path)
    assert proc.returncode == 2
    assert "silhouette_0000.png" in proc.stderr and "expected 160x120" in proc.stderr


def test_check_stage_reports_malformed_calibration(copy, tmp_path):
    (copy / "cameras.yaml").write_text("format_version: 1\ncameras:\n  - name: a\n")
    proc = run_check(copy, tmp_path)
    assert proc.returncode == 2 and "cameras.yaml" in proc.stderr.splitlines()[-1]


def test_inputs_are_never_modified(copy, tmp_path):
    before = {p: p.stat().st_mtime_ns for p in copy.rglob("*")}
    assert run_check(copy, tmp_path).returncode == 0
    assert {p: p.stat().st_mtime_ns for p in copy.rglob("*")} == before


@pytest.fixture(scope="module")
def mit_dir(tmp_path_factory):
    """A small capture in the MIT dataset's layout: projection matrices, numbered cameras."""
    from cagetrack.synth.capture import ring_rig, write_capture
    from cagetrack.synth.figures import bend, capsule

    vertices, faces = capsule()
    seq = bend(vertices, np.radians([0.0, 30.0, 60.0]))
    cams = ring_rig(seq, cameras=3, width=160, height=120)
    out = tmp_path_factory.mktemp("mit") / "capture"
    write_capture(out, name="mit", frames=[0, 1, 2], sequence=seq, faces=faces,
                  cameras=cams, mit_layout=True)
    return out, cams, seq


@pytest.fixture
def mit_copy(mit_dir, tmp_path):
    dst = tmp_path / "capture"
    shutil.copytree(mit_dir[0], dst)
    return dst


def test_mit_layout_loads_its_projection_matrices(mit_dir, tmp_path):
    folder, cams, seq = mit_dir
    cap = load_capture(folder)
    assert (folder / "calibration" / "Camera1.Pmat.cal").is_file()
    loaded = cap.load_cameras()
    assert [c.name for c in loaded] == ["1", "2", "3"]
    assert cap.image_path("silhouettes", "2", 1) == folder / "silhouettes" / "Silhouette2_0001.png"
    for want, got in zip(cams, loaded):
        # The matrices are written with 12 significant digits: sub-micropixel agreement.
        np.testing.assert_allclose(got.project(seq[2]), want.project(seq[2]), atol=1e-6)
        assert (got.width, got.height) == (160, 120)
    assert missing_files(cap, [c.name for c in loaded]) == []
    proc = run_check(folder, tmp_path)
    assert proc.returncode == 0, proc.stderr[-2000:]


def test_mit_layout_camera_errors_name_the_file_that_holds_the_value(mit_copy, tmp_path):
    pmat = mit_copy / "calibration" / "Camera2.Pmat.cal"
    P = np.loadtxt(pmat)
    # Depth negated, the same picture: the camera looks away from the subject.
    K = load_capture(mit_copy).load_cameras()[1].K
    flip = K @ np.diag([-1.0, 1.0, -1.0]) @ np.linalg.inv(K)
    pmat.write_text("\n".join(" ".join(f"{x:.12g}" for x in row) for row in flip @ P) + "\n")
    proc = run_check(mit_copy, tmp_path)
    assert proc.returncode == 2
    assert proc.stderr.strip().splitlines()[-1] == (
        f"error: {pmat}: camera '2' has 818 of 818 points behind it (depth <= 0): it looks "
        "away from the subject")
    # The names are the manifest's: an unsafe one is refused there (by its schema), before
    # any file of that name is looked for.
    doc = yaml.safe_load((mit_copy / "capture.yaml").read_text())
    doc["cameras"]["names"][0] = "../1"
    (mit_copy / "capture.yaml").write_text(yaml.safe_dump(doc, sort_keys=False))
    proc = run_check(mit_copy, tmp_path)
    assert proc.returncode == 2
    last = proc.stderr.strip().splitlines()[-1]
    assert last.startswith(f"error: {mit_copy / 'capture.yaml'}: at cameras: ") and \
        "'../1'" in last


def test_check_stage_warns_of_zero_length_edges_in_one_line(copy, tmp_path):
    # Vertex 2 doubled, with a sliver face on the copy (real meshes have them), in the
    # even frames (the template is frame 0); moved off it in the odd ones. Allowed: one
    # warning line.
    for path in sorted((copy / "meshes").glob("mesh_*.obj")):
        lines = path.read_text().splitlines()
        points = [line for line in lines if line.startswith("v ")]
        x, y, z = map(float, points[1].split()[1:4])
        x += 0.01 * (int(path.stem[-4:]) % 2)
        path.write_text("\n".join(lines + [f"v {x!r} {y!r} {z!r}",
                                           f"f 2 {len(points) + 1} 3"]) + "\n")
    proc = run_check(copy, tmp_path)
    assert proc.returncode == 0, proc.stderr[-2000:]
    warnings = [line for line in proc.stderr.splitlines() if "zero-length" in line]
    assert len(warnings) == 1 and warnings[0].endswith(
        "zero-length edges: the template has 1, 3 of 6 meshes have some (up to 1); the "
        "scores leave them out of the edge-length variation"), proc.stderr
