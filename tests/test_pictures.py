"""The player's camera pictures (cagetrack.report.pictures, stage player_pictures): each
image downscaled once to the size the page shows it, stored losslessly, and what the page
embeds cut from them; and their job in the workflow, which waits for nothing but the
capture's check."""

import base64
import json
import re
import subprocess
import sys
from pathlib import Path

import cv2
import h5py
import numpy as np
import pytest

from conftest import run_workflow as snakemake
from conftest import write_box_animation

from cagetrack.capture.folder import load_capture
from cagetrack.errors import InputError
from cagetrack.export.animation import read_animation
from cagetrack.io.images import read_image
from cagetrack.report import PictureFile, downscaled, jpeg_data_uri, shown_size, write_player
from cagetrack.synth.capture import default_capture

REPO = Path(__file__).resolve().parent.parent
WIDTH = 64          # the synthetic capture's 160 x 120 images shown 64 x 48 (s = 0.4)


@pytest.fixture(scope="module")
def made(tmp_path_factory):
    """The tiny capture and its pictures at WIDTH, written by the stage."""
    root = tmp_path_factory.mktemp("pictures")
    capture = load_capture(default_capture(root / "capture").parent)
    info = root / "capture.json"
    info.write_text(json.dumps({"name": capture.name, "root": str(capture.root)}))
    out = root / "player" / "pictures.h5"
    proc = subprocess.run([sys.executable, str(REPO / "stages" / "player_pictures.py"),
                           "--capture-json", str(info), "--out", str(out),
                           "--image-width", str(WIDTH), "--threads", "2"],
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr[-2000:]
    return {"capture": capture, "info": info, "path": out, "log": proc.stderr}


def test_shown_size_scales_to_the_width_and_never_enlarges():
    assert shown_size(1600, 1200) == (400, 300)
    assert shown_size(800, 600, 400) == (400, 300)
    assert shown_size(160, 120, 400) == (160, 120)
    assert shown_size(161, 121, 80) == (80, 60)           # rounded: 60.1
    assert shown_size(4000, 3, 400) == (400, 1)           # at least a pixel


def test_every_picture_is_its_image_downscaled_once(made):
    capture = made["capture"]
    cams = capture.load_cameras()
    with h5py.File(made["path"], "r") as f:
        assert f.attrs["format"] == "player_pictures" and f.attrs["format_version"] == 1
        assert f.attrs["image_width"] == WIDTH
        assert f["png"].shape == (len(cams), len(capture.frames))
        assert f["frames"][:].tolist() == list(capture.frames)
        assert (f["sizes"][:] == [64, 48]).all()
    with PictureFile(made["path"]) as pictures:
        assert pictures.cameras == [c.name for c in cams]
        assert pictures.frames == list(capture.frames) and pictures.image_width == WIDTH
        for cam in cams:
            assert pictures.size(cam.name) == (64, 48)
            for frame in capture.frames:
                got = pictures.image(cam.name, frame)
                image = read_image(capture.image_path("images", cam.name, frame),
                                   dtype=np.uint8)
                # Lossless: exactly OpenCV's area downscale of the 8-bit image.
                want = cv2.resize(image, (64, 48), interpolation=cv2.INTER_AREA)
                assert got.shape == (48, 64, 3) and got.dtype == np.uint8
                np.testing.assert_array_equal(got, want)
    assert f"camera {cams[-1].name}: {len(capture.frames)} pictures" in made["log"]


def test_a_missing_frame_or_camera_and_another_file_are_named(made, tmp_path):
    with PictureFile(made["path"]) as pictures:
        with pytest.raises(InputError, match="has no pictures of frame 999"):
            pictures.image(pictures.cameras[0], 999)
        with pytest.raises(InputError, match="has no pictures of camera nine"):
            pictures.image("nine", pictures.frames[0])
    other = tmp_path / "other.h5"
    with h5py.File(other, "w") as f:
        f.attrs["format"] = "ground_truth"
    with pytest.raises(InputError, match="expected 'player_pictures'"):
        PictureFile(other)


def test_downscaled_keeps_grey_pictures_grey_and_converts_floats():
    rng = np.random.default_rng(0)
    grey = rng.integers(0, 256, size=(30, 40, 1), dtype=np.uint8)
    small = downscaled(grey, (20, 15))
    assert small.shape == (15, 20, 1) and small.dtype == np.uint8
    assert downscaled(grey, (40, 30)) is grey
    floats = rng.random((6, 8, 3)).astype(np.float32)
    np.testing.assert_array_equal(downscaled(floats, (8, 6)),
                                  np.clip(np.rint(floats * 255.0), 0, 255).astype(np.uint8))


def data_uri_bytes(uri: str) -> bytes:
    return base64.b64decode(uri.split(",", 1)[1])


def page_meta(html: str) -> dict:
    """The meta JSON of a player page."""
    return json.loads(re.search(r'<script id="player-meta" type="application/json">(.*?)'
                                r"</script>", html, re.S).group(1))


@pytest.fixture(scope="module")
def animation(made, tmp_path_factory):
    """An animation of the tiny capture's frames through a box cage's mean value rig."""
    path = tmp_path_factory.mktemp("animation") / "cage_animation.h5"
    write_box_animation(made["capture"], path)
    return path


def test_the_page_embeds_crops_cut_from_the_pictures(made, animation, tmp_path):
    # The page from the stored pictures: its full picture is the first frame's picture,
    # and each crop the rectangle at crop_at of that frame's picture, JPEG-encoded: byte
    # for byte.
    capture = made["capture"]
    anim = read_animation(animation)
    cams = capture.load_cameras()
    with PictureFile(made["path"]) as pictures:
        write_player(tmp_path / "stored.html", anim, k=4, cameras=cams,
                     image=pictures.image, image_width=WIDTH, threads=2)
        meta = page_meta((tmp_path / "stored.html").read_text(encoding="utf-8"))
        checked = 0
        for cam, view in zip(cams, meta["cameras"]):
            first = pictures.image(cam.name, capture.frames[0])
            assert view["full"] == jpeg_data_uri(first, None, 60)
            assert len(view["crops"]) == len(capture.frames)
            if not view["crops"]:
                continue
            # The crop's size, from its JPEG; it lies inside the picture shown.
            jpeg = cv2.imdecode(np.frombuffer(data_uri_bytes(view["crops"][0]), np.uint8),
                                cv2.IMREAD_COLOR)
            h, w = jpeg.shape[:2]
            x, y = view["crop_at"]
            assert 0 <= x and x + w <= 64 and 0 <= y and y + h <= 48
            for frame, uri in zip(capture.frames, view["crops"]):
                picture = pictures.image(cam.name, frame)
                assert uri == jpeg_data_uri(picture[y:y + h, x:x + w], None, 60)
                checked += 1
        assert checked >= len(capture.frames)

    # The same page from the full-size images, downscaled by the player itself.
    def image(camera, frame):
        return read_image(capture.image_path("images", camera, frame), dtype=np.uint8)

    write_player(tmp_path / "full.html", anim, k=4, cameras=cams, image=image,
                 image_width=WIDTH)
    assert (tmp_path / "full.html").read_bytes() == (tmp_path / "stored.html").read_bytes()
    # A picture of neither size is refused.
    with pytest.raises(ValueError, match="a 10x10 picture, expected 160x120 or the size "
                                         "shown, 64x48"):
        write_player(tmp_path / "bad.html", anim, k=4, cameras=cams,
                     image=lambda camera, frame: np.zeros((10, 10, 3), np.uint8),
                     image_width=WIDTH)


def test_the_player_refuses_pictures_made_for_another_width(made, animation, tmp_path):
    proc = subprocess.run([sys.executable, str(REPO / "stages" / "player.py"),
                           "--animation", str(animation),
                           "--capture-json", str(made["info"]),
                           "--pictures", str(made["path"]), "--image-width", "400",
                           "--out", str(tmp_path / "p.html"), "--stats",
                           str(tmp_path / "p.json")], capture_output=True, text=True,
                          timeout=60)
    assert proc.returncode == 2
    assert proc.stderr.strip().splitlines()[-1] == (
        f"error: {made['path']}: has pictures for a width of {WIDTH} pixels, not 400 "
        "(--image-width)")
    assert not (tmp_path / "p.html").exists()


def dag_edges(text: str) -> set[tuple[str, str]]:
    """(rule, rule) edges, producer to consumer, of ``snakemake --dag``'s DOT text."""
    names = {m.group(1): m.group(2) for m in
             re.finditer(r'^\s*(\d+)\[label = "([\w]+)', text, flags=re.M)}
    return {(names[a], names[b]) for a, b in re.findall(r"^\s*(\d+) -> (\d+)", text,
                                                        flags=re.M)}


def upstream(edges: set, rule: str) -> set[str]:
    """Every rule whose jobs ``rule``'s jobs wait for."""
    seen, todo = set(), [rule]
    while todo:
        node = todo.pop()
        for a, b in edges:
            if b == node and a not in seen:
                seen.add(a)
                todo.append(a)
    return seen


@pytest.mark.slow
def test_the_pictures_job_waits_for_the_check_alone(tmp_path):
    # The check run (its output shapes the DAG), then the whole DAG: the pictures job
    # hangs on the check and the capture only, the player on it; with player.images
    # false it is not in the DAG.
    proc = snakemake(tmp_path, "results/synthetic/capture.json")
    assert proc.returncode == 0, proc.stderr[-3000:]
    proc = snakemake(tmp_path, "--dag")
    assert proc.returncode == 0, proc.stderr[-3000:]
    edges = dag_edges(proc.stdout)
    assert upstream(edges, "player_pictures") == {"check_capture", "synthetic_capture"}
    assert ("player_pictures", "player") in edges
    assert {"fit", "rig", "prepare_cage", "export"} <= upstream(edges, "player")
    proc = snakemake(tmp_path, "--dry-run")
    assert proc.returncode == 0 and "player_pictures" in proc.stdout
    proc = snakemake(tmp_path, "--dag", "--config", "player={images: false}")
    assert proc.returncode == 0, proc.stderr[-3000:]
    edges = dag_edges(proc.stdout)
    assert "player_pictures" not in {r for edge in edges for r in edge}
    assert ("export", "player") in edges
