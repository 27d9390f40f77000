import numpy as np
import pytest
import yaml

from cagetrack.capture.camera_files import read_cameras_file, read_pmat, write_cameras_file
from cagetrack.capture.cameras import Camera, check_in_front
from cagetrack.errors import InputError
from cagetrack.synth.cameras import ring_cameras

K = np.array([[100.0, 0.0, 50.0], [0.0, 200.0, 40.0], [0.0, 0.0, 1.0]])
# 90 degrees about y: world x -> camera z, world z -> camera -x.
R_Y90 = np.array([[0.0, 0.0, -1.0], [0.0, 1.0, 0.0], [1.0, 0.0, 0.0]])


def random_camera(rng, name="c"):
    q, r = np.linalg.qr(rng.normal(size=(3, 3)))
    q = q * np.sign(np.diag(r))
    if np.linalg.det(q) < 0:
        q[:, 0] = -q[:, 0]
    k = np.array([[rng.uniform(500, 2000), rng.uniform(-5, 5), rng.uniform(300, 900)],
                  [0.0, rng.uniform(500, 2000), rng.uniform(200, 700)],
                  [0.0, 0.0, 1.0]])
    return Camera(name=name, K=k, R=q, t=rng.normal(size=3) * 3, width=1600, height=1200)


def test_project_known_point_by_hand():
    cam = Camera(name="a", K=K, R=R_Y90, t=[0.0, 0.0, 1.0], width=100, height=80)
    # R @ (3, 1, 0) + t = (0, 1, 3) + (0, 0, 1) = (0, 1, 4): u = 100*0/4+50, v = 200*1/4+40
    np.testing.assert_allclose(cam.project([[3.0, 1.0, 0.0]]), [[50.0, 90.0]])
    np.testing.assert_allclose(cam.depth([[3.0, 1.0, 0.0]]), [4.0])
    np.testing.assert_allclose(cam.center, [-1.0, 0.0, 0.0])
    np.testing.assert_allclose(cam.P, K @ np.array([[0, 0, -1, 0], [0, 1, 0, 0],
                                                    [1, 0, 0, 1.0]]))


def test_project_with_radial_distortion_by_hand():
    cam = Camera(name="a", K=K, R=np.eye(3), t=[0.0, 0.0, 2.0], dist=[0.1, 0, 0, 0],
                 width=100, height=80)
    # Normalised (x, y) = (1/4, 1/8): r^2 = 0.078125, radial factor 1 + 0.1 r^2 = 1.0078125.
    uv = cam.project([[1.0, 0.5, 2.0]])
    np.testing.assert_allclose(uv, [[100 * 0.25 * 1.0078125 + 50,
                                     200 * 0.125 * 1.0078125 + 40]], rtol=1e-12)
    wide = np.array([[1.0, 0.5, 2.0, 9.0]])
    np.testing.assert_array_equal(cam.project(wide[:, :3]), uv)  # strided input
    assert cam.project(np.zeros((0, 3))).shape == (0, 2)


def test_camera_rejects_bad_fields():
    with pytest.raises(ValueError, match=r"K must be \(3, 3\), got \(2, 3\)"):
        Camera(name="a", K=K[:2], R=np.eye(3), t=[0, 0, 1], width=10, height=10)
    with pytest.raises(ValueError, match="not orthonormal"):
        Camera(name="a", K=K, R=np.eye(3) * 1.01, t=[0, 0, 1], width=10, height=10)
    with pytest.raises(ValueError, match="reflection"):
        Camera(name="a", K=K, R=-np.eye(3), t=[0, 0, 1], width=10, height=10)
    with pytest.raises(ValueError, match="dist must have one of"):
        Camera(name="a", K=K, R=np.eye(3), t=[0, 0, 1], dist=[0.1, 0.2], width=10, height=10)
    with pytest.raises(ValueError, match="height must be a positive integer"):
        Camera(name="a", K=K, R=np.eye(3), t=[0, 0, 1], width=10, height=0)
    with pytest.raises(ValueError, match=r"points must be \(n, 3\), got \(3,\)"):
        Camera(name="a", K=K, R=np.eye(3), t=[0, 0, 1], width=10, height=10).project([1, 2, 3])


def test_from_projection_round_trip_on_random_cameras():
    rng = np.random.default_rng(0)
    for _ in range(20):
        cam = random_camera(rng)
        scale = rng.choice([-1, 1]) * rng.uniform(0.01, 100)
        got = Camera.from_projection(scale * cam.P, width=1600, height=1200, name="c")
        np.testing.assert_allclose(got.K, cam.K, rtol=1e-9, atol=1e-9)
        np.testing.assert_allclose(got.R, cam.R, atol=1e-9)
        np.testing.assert_allclose(got.t, cam.t, atol=1e-9)
        assert np.linalg.det(got.R) == pytest.approx(1.0)
        # P reproduced up to scale
        np.testing.assert_allclose(got.P * scale, scale * cam.P, rtol=1e-9, atol=1e-6)


def test_from_projection_rejects_non_cameras():
    P = np.hstack([np.array([[1.0, 0, 0], [0, 1, 0], [1, 1, 0]]), np.ones((3, 1))])
    with pytest.raises(InputError, match=r"^cam\.txt: .*rank < 3"):
        Camera.from_projection(P, width=10, height=10, name="a", path="cam.txt")
    with pytest.raises(ValueError, match="non-finite"):
        Camera.from_projection(np.full((3, 4), np.nan), width=10, height=10, name="a")
    with pytest.raises(ValueError, match=r"\(3, 4\), got \(3, 3\)"):
        Camera.from_projection(np.eye(3), width=10, height=10, name="a")


def test_check_in_front_detects_camera_looking_away():
    cam = ring_cameras(1, center=(0, 0, 0), radius=5.0, height_offset=0.0, width=64,
                       height=48)[0]
    points = np.random.default_rng(0).normal(size=(50, 3))
    check_in_front(cam, points)  # all in front: no error
    turn = np.diag([-1.0, 1.0, -1.0])  # half turn about the camera's own y axis
    away = Camera(name="back", K=cam.K, R=turn @ cam.R, t=turn @ cam.t, width=64, height=48)
    np.testing.assert_allclose(away.center, cam.center)
    assert (away.depth(points) < 0).all()
    with pytest.raises(InputError, match=r"^rig\.yaml: camera 'back' has 50 of 50 points"):
        check_in_front(away, points, path="rig.yaml")


def test_read_pmat(tmp_path):
    P = np.random.default_rng(0).normal(size=(3, 4))
    path = tmp_path / "Camera3.Pmat.cal"
    path.write_text("\n".join(" ".join(f"{v:.17g}" for v in row) for row in P) + "\n")
    np.testing.assert_array_equal(read_pmat(path), P)


@pytest.mark.parametrize("text, problem", [
    ("1 2 3 4\n5 6 7 8\n9 10 11\n", "expected 12 numbers .* found 11"),
    ("1 2 3 4\n5 6 7 8\n9 10 11 x12\n", "not a number: 'x12'"),
    ("1 2 3 4\n5 6 7 8\n9 10 11 nan\n", "projection matrix has non-finite entries"),
])
def test_read_pmat_malformed_names_file(tmp_path, text, problem):
    path = tmp_path / "Camera0.Pmat.cal"
    path.write_text(text)
    with pytest.raises(InputError, match=f"Camera0.Pmat.cal: {problem}") as info:
        read_pmat(path)
    assert "\n" not in str(info.value)


def test_read_pmat_missing_file(tmp_path):
    with pytest.raises(InputError, match="nope.cal: cannot read"):
        read_pmat(tmp_path / "nope.cal")


def test_cameras_file_round_trip(tmp_path):
    rng = np.random.default_rng(0)
    cams = ring_cameras(3, center=(0, 1, 0), radius=4.0, height_offset=0.5, width=640,
                        height=480)
    cams.append(Camera(name="dist", K=K, R=np.eye(3), t=[0, 0, 3],
                       dist=rng.normal(size=5) * 0.01, width=100, height=80))
    path = tmp_path / "cameras.yaml"
    write_cameras_file(path, cams)
    assert yaml.safe_load(path.read_text())["format_version"] == 1
    back = read_cameras_file(path)
    assert [c.name for c in back] == [c.name for c in cams]
    for a, b in zip(cams, back):
        for attr in ("K", "R", "t", "dist"):
            np.testing.assert_array_equal(getattr(a, attr), getattr(b, attr))
        assert (a.width, a.height) == (b.width, b.height)
    assert list(tmp_path.iterdir()) == [path]  # no temporary left behind


def test_cameras_file_with_projection_matrix(tmp_path):
    cam = random_camera(np.random.default_rng(0), name="p")
    path = tmp_path / "cameras.yaml"
    path.write_text(yaml.safe_dump({"format_version": 1, "cameras": [
        {"name": "p", "width": 1600, "height": 1200, "P": (-2.0 * cam.P).tolist()}]}))
    got, = read_cameras_file(path)
    np.testing.assert_allclose(got.K, cam.K, rtol=1e-9)
    np.testing.assert_allclose(got.R, cam.R, atol=1e-9)


GOOD = {"name": "a", "width": 10, "height": 8, "K": K.tolist(), "R": np.eye(3).tolist(),
        "t": [0, 0, 1]}


@pytest.mark.parametrize("entry, problem", [
    ({k: v for k, v in GOOD.items() if k != "height"},
     r"\$\.cameras\[0\]: 'height' is a required property"),
    ({**GOOD, "width": 0}, r"\$\.cameras\[0\]\.width: 0 is less than the minimum of 1"),
    ({**GOOD, "K": [[1, 0, 0], [0, 1, 0]]}, r"\$\.cameras\[0\]\.K: .* too short"),
    ({**GOOD, "P": np.ones((3, 4)).tolist()},
     r"\$\.cameras\[0\]: expected: One camera, given either by intrinsics K"),
    ({**GOOD, "R": [[1, 0, 0], [0, 1, 0], [0, 0.1, 1]]},
     r"\$\.cameras\[0\]: camera 'a': R is not orthonormal"),
    ({**GOOD, "dist": [0.1, 0.2]},
     r"\$\.cameras\[0\]\.dist: expected: OpenCV distortion .* 0, 4, 5, 8, 12 or 14 numbers"),
])
def test_cameras_file_malformed_names_file_and_location(tmp_path, entry, problem):
    path = tmp_path / "rig.yaml"
    path.write_text(yaml.safe_dump({"format_version": 1, "cameras": [entry]}))
    with pytest.raises(InputError, match=f"^{path}: {problem}") as info:
        read_cameras_file(path)
    assert "\n" not in str(info.value)


def test_cameras_file_invalid_yaml_and_duplicates(tmp_path):
    path = tmp_path / "rig.yaml"
    path.write_text("format_version: 1\ncameras: [\n")
    with pytest.raises(InputError, match=r"rig\.yaml: invalid YAML at line \d+"):
        read_cameras_file(path)
    path.write_text(yaml.safe_dump({"format_version": 1, "cameras": [GOOD, GOOD]}))
    with pytest.raises(InputError, match="rig.yaml: duplicate camera name 'a'"):
        read_cameras_file(path)
    with pytest.raises(InputError, match="missing.yaml: cannot read"):
        read_cameras_file(tmp_path / "missing.yaml")


@pytest.mark.parametrize("up", [(0.0, 1.0, 0.0), (0.0, 0.0, 2.0), (1.0, 1.0, 0.0)])
def test_ring_cameras_look_at_center_upright(up):
    center = np.array([0.5, 1.0, -2.0])
    cams = ring_cameras(8, center=center, radius=3.0, height_offset=1.0, up=up, width=640,
                        height=480, fov_deg=50.0)
    unit_up = np.asarray(up) / np.linalg.norm(up)
    assert [c.name for c in cams] == [f"cam{i}" for i in range(8)]
    for cam in cams:
        np.testing.assert_allclose(cam.project([center]), [[319.5, 239.5]], atol=1e-9)
        above = cam.project([center + 0.1 * unit_up])[0]
        assert above[1] < 239.5 - 1.0 and abs(above[0] - 319.5) < 1e-6
        offset = cam.center - center
        assert offset @ unit_up == pytest.approx(1.0)
        assert np.linalg.norm(offset - (offset @ unit_up) * unit_up) == pytest.approx(3.0)
        assert cam.K[1, 1] == cam.K[0, 0] == pytest.approx(240 / np.tan(np.radians(25)))
    # evenly spaced: neighbouring centres are equally far apart
    gaps = np.linalg.norm(np.diff([c.center for c in cams + cams[:1]], axis=0), axis=1)
    np.testing.assert_allclose(gaps, 2 * 3.0 * np.sin(np.pi / 8))


def test_camera_is_immutable():
    cam = Camera(name="a", K=K, R=np.eye(3), t=[0.0, 0.0, 1.0], width=10, height=8)
    with pytest.raises(ValueError, match="read-only"):
        cam.K[0, 0] = 1.0
    with pytest.raises(AttributeError):
        cam.width = 20
