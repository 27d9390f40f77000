"""The animation player: compression of H, the page's data, and the page itself played in
headless Chromium over the DevTools protocol (keyboard, camera view, pixels, positions
read back from the page, frame rate)."""

import base64
import gzip
import importlib
import json
import re
import subprocess
import sys
from pathlib import Path

import cv2
import numpy as np
import pytest

from cagetrack.capture.cameras import Camera
from cagetrack.capture.folder import load_capture
from cagetrack.export.animation import read_animation
from cagetrack.io.images import read_image
from cagetrack.report import (FORMAT, FORMAT_VERSION, camera_clip_matrix, compress_weights,
                              compressed_positions, regeneration_error, subject_rect,
                              vertex_positions, write_player)
from cagetrack.report.player_data import Largest
from cagetrack.synth.capture import default_capture
from cdp import Chromium
from conftest import write_box_animation

REPO = Path(__file__).resolve().parent.parent
# The module, which the package's name deform (the function) hides.
DEFORM = importlib.import_module("cagetrack.coords.deform")
PLAYER = importlib.import_module("cagetrack.report.player")


def random_weights(m, n, seed, signed=False):
    """(m, n) rows summing to one: non-negative and peaked like harmonic coordinates, or
    with some negative entries like mean value coordinates."""
    rng = np.random.default_rng(seed)
    w = rng.random((m, n)) ** 6
    if signed:
        w -= 0.1 * rng.random((m, n)) ** 6
    return w / w.sum(axis=1, keepdims=True)


def random_cages(n, frames, seed):
    rng = np.random.default_rng(seed)
    rest = rng.normal(size=(n, 3))
    return rest, rest + 0.2 * rng.normal(size=(frames, n, 3))


@pytest.mark.parametrize("signed", [False, True])
def test_compression_keeps_a_partition_of_unity(signed):
    H = random_weights(300, 40, seed=1, signed=signed)
    idx, q, scale = compress_weights(H, 6)
    assert idx.shape == q.shape == (300, 6) and idx.dtype == np.uint8
    assert (q.astype(np.int64).sum(axis=1) == scale).all()       # exactly, as integers
    assert (np.diff(idx.astype(int), axis=1) > 0).all()            # sorted, distinct
    # Without cages: the largest weights of each row, none negative.
    kept = np.take_along_axis(H, idx.astype(int), axis=1).min(axis=1)
    dropped = H.copy()
    np.put_along_axis(dropped, idx.astype(int), -1.0, axis=1)
    assert (dropped.max(axis=1) <= kept).all() and (q >= 0).all()
    # 16-bit: weights in [0, 1] at the finest scale int16 allows.
    assert scale == 32767


def test_compression_is_exact_but_for_rounding_when_k_covers_the_cage():
    H = random_weights(200, 12, seed=2)
    rest, cages = random_cages(12, 5, seed=3)
    idx, q, scale = compress_weights(H, 50, np.concatenate([rest[None], cages]))
    assert idx.shape == (200, 12) and (idx == np.arange(12)).all()
    assert np.abs(q / scale - H).max() <= 1.0 / scale
    err = regeneration_error(vertex_positions(H, cages), idx, q, scale, cages)
    extent = np.abs(cages).max()
    assert err["max"] <= 12 / scale * 2 * extent and err["rms"] <= err["max"]


def test_compression_error_is_within_the_weight_bound_and_measured_right():
    H = random_weights(400, 30, seed=4)
    rest, cages = random_cages(30, 7, seed=5)
    idx, q, scale = compress_weights(H, 5)
    dense = np.zeros_like(H)
    np.put_along_axis(dense, idx.astype(int), q / scale, axis=1)
    full = vertex_positions(H, cages)
    got = compressed_positions(idx, q, scale, cages)
    assert np.allclose(got, np.einsum("mn,fnc->fmc", dense, cages))
    # Both rows sum to one, so the error is sum_j dw_j (c_j - x): at most |dw|_1 times
    # the farthest cage vertex.
    dw = np.abs(dense - H).sum(axis=1)
    reach = np.linalg.norm(cages[:, None, :, :] - full[:, :, None, :], axis=3).max(axis=2)
    d = np.linalg.norm(got - full, axis=2)
    assert (d <= dw * reach + 1e-12).all() and d.max() > 1e-3   # bound holds, not trivially
    err = regeneration_error(vertex_positions(H, cages), idx, q, scale, cages)
    assert err["max"] == pytest.approx(d.max()) and err["rms"] == pytest.approx(
        np.sqrt(np.mean(d ** 2)))


def test_fitting_the_kept_weights_to_the_frames_never_does_worse_per_vertex():
    H = random_weights(400, 30, seed=6)
    rest, cages = random_cages(30, 9, seed=7)
    full = vertex_positions(H, cages)
    plain = compress_weights(H, 5)
    fitted = compress_weights(H, 5, cages)
    assert (fitted[1].astype(np.int64).sum(axis=1) == fitted[2]).all()

    def per_vertex(c):
        return (np.linalg.norm(compressed_positions(*c, cages) - full, axis=2) ** 2).sum(0)

    # Least squares over these frames, up to the rounding to 16 bits.
    assert (per_vertex(fitted) <= per_vertex(plain) + 1e-6).all()
    assert per_vertex(fitted).sum() < 0.5 * per_vertex(plain).sum()


def test_compression_rejects_bad_input():
    with pytest.raises(ValueError):
        compress_weights(np.ones(5), 2)
    with pytest.raises(ValueError):
        compress_weights(np.ones((3, 4)) / 4, 0)
    with pytest.raises(ValueError):
        compress_weights(np.zeros((3, 4)), 2)


def test_camera_clip_matrix_projects_like_the_camera():
    cam = Camera(name="c", K=[[800, 2, 330], [0, 790, 250], [0, 0, 1]],
                 R=cv2.Rodrigues(np.array([0.1, -0.3, 0.2]))[0], t=[0.1, -0.2, 4.0],
                 width=640, height=480)
    pts = np.random.default_rng(0).normal(scale=0.5, size=(50, 3))
    clip = np.c_[pts, np.ones(50)] @ camera_clip_matrix(cam, near=2.0, far=8.0).T
    ndc = clip[:, :3] / clip[:, 3:]
    uv = cam.project(pts)
    assert np.allclose((ndc[:, 0] + 1) * 640 / 2 - 0.5, uv[:, 0])
    assert np.allclose((1 - ndc[:, 1]) * 480 / 2 - 0.5, uv[:, 1])
    ends = np.array([[0, 0, 2.0, 1], [0, 0, 8.0, 1]])     # camera space -> world
    world = (ends[:, :3] - cam.t) @ cam.R
    z = np.c_[world, np.ones(2)] @ camera_clip_matrix(cam, 2.0, 8.0).T
    assert np.allclose(z[:, 2] / z[:, 3], [-1, 1])
    x0, y0, x1, y1 = subject_rect(cam, pts, margin=0.0)
    assert x0 <= uv[:, 0].min() and uv[:, 0].max() < x1
    assert y0 <= uv[:, 1].min() and uv[:, 1].max() < y1


def page_parts(html):
    """The meta JSON and the decoded arrays of a player page."""
    meta = json.loads(re.search(r'<script id="player-meta" type="application/json">(.*?)'
                                r"</script>", html, re.S).group(1))
    data = re.search(r'<script id="player-data" type="application/octet-stream">(.*?)'
                     r"</script>", html, re.S).group(1)
    raw = gzip.decompress(base64.b64decode(data))
    arrays = {name: np.frombuffer(raw, dtype=np.dtype(a["dtype"]).newbyteorder("<"),
                                  count=int(np.prod(a["shape"])),
                                  offset=a["offset"]).reshape(a["shape"])
              for name, a in meta["arrays"].items()}
    return meta, arrays


@pytest.fixture(scope="module")
def synthetic(tmp_path_factory):
    """The tiny capture, a mean value rig in a box cage, cages fitted to every frame, the
    exported animation and its player page written by the stage."""
    root = tmp_path_factory.mktemp("player")
    capture = load_capture(default_capture(root / "capture").parent)
    animation = root / "cage_animation.h5"
    truth = write_box_animation(capture, animation)
    info = root / "capture.json"
    info.write_text(json.dumps({"name": capture.name, "root": str(capture.root),
                                "fps": capture.fps}))
    page = root / "report" / "player.html"
    pictures = root / "player" / "pictures.h5"
    # The pictures at the images' own size (160 wide): cut as the player always cut them.
    proc = subprocess.run([sys.executable, str(REPO / "stages" / "player_pictures.py"),
                           "--capture-json", str(info), "--out", str(pictures),
                           "--image-width", "160"], capture_output=True, text=True,
                          timeout=120)
    assert proc.returncode == 0, proc.stderr[-2000:]
    # 4 of the cage's 8 weights per vertex: a compression error the page must stay within.
    proc = subprocess.run([sys.executable, str(REPO / "stages" / "player.py"),
                           "--animation", str(animation), "--capture-json", str(info),
                           "--out", str(page), "--stats", str(root / "player.json"),
                           "--settings", '{"weights": 4}', "--image-width", "160",
                           "--pictures", str(pictures)],
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr[-2000:]
    return {"capture": capture, "animation": read_animation(animation), "truth": truth,
            "page": page, "html": page.read_text(encoding="utf-8"), "pictures": pictures,
            "info": info}


def test_page_carries_the_animation_and_its_stated_error(synthetic):
    meta, arrays = page_parts(synthetic["html"])
    anim = synthetic["animation"]
    assert meta["format"] == FORMAT and meta["format_version"] == FORMAT_VERSION
    assert meta["frames"] == anim["frames"].tolist() and meta["k"] == 4
    assert np.array_equal(arrays["cages"], anim["cages"])
    assert np.allclose(arrays["rest"], anim["cage/rest"], atol=1e-6)
    assert np.array_equal(arrays["faces"], anim["template/faces"])
    # The stated error is the error of what the page regenerates.
    full = vertex_positions(anim["H"], anim["cages"])
    got = compressed_positions(arrays["indices"], arrays["weights"], meta["scale"],
                               anim["cages"])
    d = np.linalg.norm(got - full, axis=2)
    assert meta["compression_error"]["max"] == pytest.approx(d.max())
    assert d.max() > 1e-4 * meta["diagonal"]                      # 4 of 8: not exact
    # Per-vertex error against the input frames, 31 levels as frame differences.
    levels = np.cumsum(arrays["vertex_error"].astype(np.int64), axis=0) % 256
    e = meta["vertex_error"]
    want = np.linalg.norm(full - synthetic["truth"], axis=2)
    assert np.abs(levels * e["top"] / e["levels"] - np.minimum(want, e["top"])).max() \
        <= 0.5 * e["top"] / e["levels"] + 1e-9
    # Every camera, with its first picture and one crop per frame.
    cams = meta["cameras"]
    assert [c["name"] for c in cams] == [c.name for c in synthetic["capture"].load_cameras()]
    assert all(len(c["crops"]) == len(meta["frames"]) for c in cams)
    assert "https://" not in synthetic["html"] and "http://" not in synthetic["html"]


def test_page_without_pictures_is_smaller_and_has_views(synthetic, tmp_path):
    anim = synthetic["animation"]
    cams = synthetic["capture"].load_cameras()
    stats = write_player(tmp_path / "bare.html", anim, k=4, cameras=cams)
    bare = (tmp_path / "bare.html").read_text(encoding="utf-8")
    assert stats["bytes"] == len(bare.encode("utf-8"))
    meta, _ = page_parts(bare)
    assert stats["image_bytes"] == 0 and stats["bytes"] < len(synthetic["html"])
    assert len(meta["cameras"]) == len(cams) and "full" not in meta["cameras"][0]
    assert meta["vertex_error"] is None


def truth_of(frames, truth):
    """``truth(frames)`` for a player from the (F, m, 3) meshes of ``frames``."""
    row = {int(f): k for k, f in enumerate(frames)}
    return lambda wanted: truth[[row[int(f)] for f in wanted]]


def test_pictures_on_two_threads_make_the_same_page_and_show_progress(synthetic, tmp_path):
    # The stage's page (one thread, 8-bit reads) against the library's on two threads,
    # from float reads: the same bytes.
    capture = synthetic["capture"]
    cams = capture.load_cameras()

    def image(camera, frame):
        return read_image(capture.image_path("images", camera, frame))

    lines = []
    write_player(tmp_path / "player.html", synthetic["animation"], k=4, cameras=cams,
                 image=image, truth=truth_of(capture.frames, synthetic["truth"]),
                 image_width=160, threads=2, progress=lines.append)
    assert (tmp_path / "player.html").read_text(encoding="utf-8") == synthetic["html"]
    assert lines == [f"camera {c.name}: {len(capture.frames)} pictures ({i + 1} of "
                     f"{len(cams)} cameras)" for i, c in enumerate(cams)]


def test_the_page_made_a_few_frames_at_a_time_is_the_page_made_at_once(synthetic, tmp_path,
                                                                        monkeypatch):
    # 20 frames (the synthetic motion and back again, jittered), pictures and errors, in
    # blocks of 1, 3 and all 20 frames: the same page, whose figures are numpy's of the
    # whole motion at once, and whose data block is gzip's of all its arrays.
    capture = synthetic["capture"]
    cams = capture.load_cameras()
    anim = dict(synthetic["animation"])
    rng = np.random.default_rng(4)
    order = np.r_[np.arange(6), np.arange(6)[::-1], np.arange(6), 2, 3]
    anim["frames"] = np.arange(20) + 7
    anim["cages"] = (anim["cages"][order] + rng.normal(scale=1e-3, size=(20,) + anim[
        "cages"].shape[1:])).astype(np.float32)
    truth = synthetic["truth"][order]

    def image(camera, frame):
        return read_image(capture.image_path("images", camera, int(order[frame - 7])),
                          dtype=np.uint8)

    m = anim["H"].shape[0]
    pages = {}
    monkeypatch.setattr(DEFORM, "_MIN_BLOCK", 1)
    for frames_a_block in (20, 3, 1):
        monkeypatch.setattr(PLAYER, "BLOCK_BYTES", frames_a_block * 24 * m)
        path = tmp_path / f"player{frames_a_block}.html"
        stats = write_player(path, anim, k=4, cameras=cams, image=image,
                             truth=truth_of(anim["frames"], truth), image_width=160)
        pages[frames_a_block] = path.read_text(encoding="utf-8")
        assert stats["bytes"] == path.stat().st_size
    assert pages[3] == pages[20] and pages[1] == pages[20]
    meta, arrays = page_parts(pages[20])
    full = vertex_positions(anim["H"], anim["cages"])
    d = np.linalg.norm(full - truth, axis=2)
    assert meta["vertex_error"]["top"] == float(np.quantile(d, 0.999))
    assert meta["vertex_error"]["rms"] == float(np.sqrt(np.mean(d ** 2)))
    assert meta["vertex_error"]["frame_rms"] == np.sqrt(np.mean(d ** 2, axis=1)).tolist()
    got = compressed_positions(arrays["indices"], arrays["weights"], meta["scale"],
                               anim["cages"])
    assert meta["compression_error"] == regeneration_error(full, arrays["indices"],
                                                           arrays["weights"], meta["scale"],
                                                           anim["cages"])
    assert meta["compression_error"]["rms"] == float(np.sqrt(np.mean(
        np.linalg.norm(got - full, axis=2) ** 2)))
    assert meta["low"] == full.min(axis=(0, 1)).tolist()
    assert meta["high"] == full.max(axis=(0, 1)).tolist()
    assert meta["figure"] == float(np.linalg.norm(full.max(axis=1) - full.min(axis=1),
                                                  axis=1).max())
    level = np.rint(np.clip(d / meta["vertex_error"]["top"], 0, 1) * 31).astype(np.int16)
    np.testing.assert_array_equal(arrays["vertex_error"],
                                  np.diff(level, axis=0, prepend=0).astype(np.uint8))
    raw = b""
    for name, a in meta["arrays"].items():
        raw += b"\0" * (a["offset"] - len(raw)) + arrays[name].tobytes()
    data = re.search(r'<script id="player-data" type="application/octet-stream">(.*?)'
                     r"</script>", pages[20], re.S).group(1)
    assert data == base64.b64encode(gzip.compress(raw, compresslevel=6, mtime=0)).decode()
    assert all(len(c["crops"]) == 20 for c in meta["cameras"])


@pytest.mark.parametrize("n", [1, 2, 999, 1000, 1001, 4096, 20_000])
def test_the_quantile_of_the_largest_values_is_numpys(n):
    rng = np.random.default_rng(n)
    values = np.round(rng.lognormal(size=n), 1)            # ties too
    for q in (0.0, 0.5, 0.999, 1.0):
        largest = Largest(n, q)
        for block in np.array_split(values, min(n, 7)):
            largest.add(block)
        assert largest.quantile() == float(np.quantile(values, q))


def screenshot(page) -> np.ndarray:
    return cv2.imdecode(np.frombuffer(page.screenshot(), np.uint8), cv2.IMREAD_COLOR)


def changed(a, b) -> int:
    """Pixels of two screenshots with a channel more than 40 levels apart."""
    return int((np.abs(a.astype(int) - b).max(axis=2) > 40).sum())


@pytest.mark.browser
def test_page_plays_in_chromium(synthetic):
    meta, _ = page_parts(synthetic["html"])
    anim = synthetic["animation"]
    F = len(meta["frames"])
    with Chromium(synthetic["page"].as_uri(), width=1280, height=720) as page:
        page.wait_for("window.player && window.player.ready || window.playerError")
        assert page.evaluate("window.playerError || null") is None
        page.wait_for("player.stats().times.length > 0")          # drawn once
        assert page.evaluate("player.canvasSize()") == [1280, 720]

        # Positions read back from the page: H @ cages[k] within the stated error
        # (plus float32 rounding).
        full = vertex_positions(anim["H"], anim["cages"])
        for k in range(F):
            got = np.array(page.evaluate(f"player.positions({k})")).reshape(-1, 3)
            d = np.linalg.norm(got - full[k], axis=1)
            assert d.max() <= meta["compression_error"]["max"] + 1e-5 * meta["diagonal"]

        # The keyboard steps frames and plays.
        first = screenshot(page)
        page.key("ArrowRight")
        page.key("ArrowRight")
        assert page.evaluate("player.state.frame") == 2
        page.key("ArrowLeft")
        assert page.evaluate("player.state.frame") == 1
        page.key("End")
        page.next_frames()                                          # End drawn
        last = screenshot(page)
        assert page.evaluate("player.state.frame") == F - 1
        assert changed(last, first) > 500
        regenerated = len(page.evaluate("player.stats().regen"))
        page.key(" ")
        assert page.evaluate("player.state.playing") is True
        # Playing on from the last frame, any other frame is past the loop: paused there,
        # in the same turn of the page's loop that saw it.
        state = page.wait_for(f"(s => s.playing && s.frame !== {F - 1} ? "
                              "(player.pause(), player.state) : null)(player.state)")
        assert state["playing"] is False and state["frame"] != F - 1   # looped on
        page.next_frames()
        assert len(page.evaluate("player.stats().regen")) > regenerated   # and drawn

        # Through capture camera 1, with the mesh and cage hidden: its own picture of
        # each frame, letterboxed (4:3 in 16:9).
        page.key("1")
        page.evaluate("player.set({mesh: false, cage: false})")
        assert page.evaluate("player.state.camera") == 0
        page.wait_for("player.picturesReady(0)")
        cam = synthetic["capture"].load_cameras()[0]
        w = round(cam.width * 720 / cam.height)
        x0 = (1280 - w) // 2

        def picture(frame):
            p = read_image(synthetic["capture"].image_path("images", cam.name, frame))
            return cv2.resize((p * 255).astype(np.uint8), (w, 720),
                              interpolation=cv2.INTER_AREA).astype(int)

        seen = {}
        for key, k in (("Home", 0), ("End", F - 1)):
            page.key(key)
            page.next_frames()
            shot = screenshot(page)
            seen[k] = cv2.cvtColor(shot[:, x0:x0 + w], cv2.COLOR_BGR2RGB).astype(int)
        # Mean over the picture but for the control bar and info box drawn over it:
        # 2 measured; flipped 36, 20 pixels off 9.
        diff = {(a, b): np.abs(seen[a] - picture(b))[100:640].mean()
                for a in (0, F - 1) for b in (0, F - 1)}
        assert diff[0, 0] < 6 and diff[F - 1, F - 1] < 6, diff
        assert diff[F - 1, F - 1] < diff[F - 1, 0], diff      # this frame's crop pasted
        page.evaluate("player.set({mesh: true, cage: true})")
        page.next_frames()
        with_mesh = screenshot(page)
        assert changed(with_mesh, shot) > 500

        # Nothing but the page itself was loaded (pictures are data URIs).
        assert page.evaluate("performance.getEntriesByType('resource')"
                             ".filter(e => !e.name.startsWith('data:')).map(e => e.name)") == []

        # The mouse turns, pans and zooms the orbit view (leaving the capture camera).
        before = page.evaluate("player.orbit")
        page.drag((640, 300), (740, 340))
        turned = page.evaluate("player.orbit")
        assert page.evaluate("player.state.camera") == -1
        assert turned["yaw"] != before["yaw"] and turned["pitch"] != before["pitch"]
        page.drag((640, 300), (700, 300), shift=True)
        assert page.evaluate("player.orbit")["pan"] != turned["pan"]
        page.wheel((640, 300), 300)
        assert page.evaluate("player.orbit")["dist"] > turned["dist"]

        # Playback in the orbit view, mesh and cage drawn: two loops' worth of frames
        # regenerated, each in a drawing (the rate is a benchmark's: software GL here).
        page.key("r")
        page.evaluate("player.resetStats()")
        page.key(" ")
        page.wait_for(f"player.stats().regen.length >= {2 * F}")
        page.key(" ")
        stats = page.evaluate("player.stats()")
        assert len(stats["times"]) >= len(stats["regen"]) >= 2 * F
        assert all(ms >= 0 for ms in stats["regen"])
        span = (stats["times"][-1] - stats["times"][0]) / 1000.0
        print(f"\nplayer on the synthetic capture at 1280x720: {len(stats['times']) - 1} "
              f"drawings in {span:.1f} s, regeneration + normals "
              f"{np.median(stats['regen']):.2f} ms a frame")


def test_stage_reports_a_bad_animation_file_in_one_line(synthetic, tmp_path):
    bad = tmp_path / "cage_animation.h5"
    bad.write_text("not HDF5")
    info = synthetic["page"].parent.parent / "capture.json"
    proc = subprocess.run([sys.executable, str(REPO / "stages" / "player.py"),
                           "--animation", str(bad), "--capture-json", str(info),
                           "--out", str(tmp_path / "player.html"),
                           "--stats", str(tmp_path / "player.json")],
                          capture_output=True, text=True, timeout=60)
    assert proc.returncode == 2
    assert proc.stderr.strip().splitlines()[-1].startswith(f"error: {bad}")
    assert not (tmp_path / "player.html").exists()
