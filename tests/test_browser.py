"""The report page in a real browser (headless Chromium): it loads, every image decodes,
every section is there and has content, and it renders to a non-blank screenshot."""

import json
import re
import subprocess

import cv2
import numpy as np
import pytest

from cagetrack.capture.folder import load_capture
from cagetrack.io.meshio import read_mesh
from cagetrack.io.tables import columns
from cagetrack.report.page import SECTIONS, render_figures, render_report
from cagetrack.report.summary import summarize
from cagetrack.score.scoring import draw_view, score_frames
from cagetrack.synth.capture import default_capture

from cdp import CHROMIUM

pytestmark = pytest.mark.browser

# Run in the page after it loads; the result is read back from the dumped DOM.
CHECK = """<script>
window.addEventListener("load", () => {
  const images = [...document.images];
  const out = document.createElement("pre");
  out.id = "browser-check";
  out.textContent = JSON.stringify({
    images: images.length,
    broken: images.filter(i => !(i.complete && i.naturalWidth > 0)).map(i => i.alt),
    sections: Object.fromEntries([...document.querySelectorAll("section")]
                                 .map(s => [s.id, s.offsetHeight])),
    title: document.title});
  document.body.appendChild(out);
});
</script>"""


def chromium(tmp_path, *args):
    profile = tmp_path / "profile"
    profile.mkdir(exist_ok=True)
    return subprocess.run(
        [CHROMIUM, "--headless", "--no-sandbox", "--disable-gpu", "--disable-quic",
         "--no-first-run", "--disable-background-networking", "--disable-component-update",
         "--disable-sync", f"--user-data-dir={profile}", "--hide-scrollbars", *args],
        capture_output=True, text=True, timeout=180)


@pytest.fixture(scope="module")
def page(tmp_path_factory):
    """A report page of the tiny capture, with real overlays, scores and plots."""
    root = tmp_path_factory.mktemp("run")
    capture = load_capture(default_capture(root / "capture").parent)
    cameras = capture.load_cameras()
    frames = [0, 2, 5]
    truth, faces = zip(*(read_mesh(capture.mesh_path(f)) for f in frames))
    truth = np.stack(truth)
    moved = truth * [1.0, 1.02, 1.0]                          # 2% taller: errors to show
    grid = {}

    def keep(frame, camera, pictures):
        for kind, picture in pictures.items():
            path = root / "overlays" / f"cam{camera}_frame{frame:04d}_{kind}.png"
            path.parent.mkdir(exist_ok=True)
            cv2.imwrite(str(path), cv2.cvtColor(picture, cv2.COLOR_RGB2BGR))
            grid.setdefault((frame, camera), {})[kind] = path

    frame_rows, camera_rows = score_frames(
        capture, cameras, frames, moved, truth, faces[0],
        overlay_views={(f, c.name) for f in frames for c in cameras}, on_overlays=keep)
    info = {"name": capture.name, "root": str(capture.root), "units": "m", "fps": 10.0,
            "model_vertices": truth.shape[1], "model_faces": faces[0].shape[0],
            "template_diagonal": 1.3, "cameras": [c.name for c in cameras],
            "bytes_mesh_sequence": 400_000}
    stat = {"jobs": 1, "seconds": 1.0, "longest_seconds": 1.0, "max_rss_mb": 90.0}
    summary = summarize(
        capture=info, cage={"source": "generated", "genus": 0}, rig_parameters={},
        rig_checks={}, cage_vertices=8,
        fit={"constraint_fraction": 0.05, "laplacian_weight": 0.1, "seed": 0},
        frame_rows=frame_rows, camera_rows=camera_rows,
        timings={s: stat for s in ("prepare_cage", "rig", "fit", "regenerate", "score",
                                   "report")},
        storage={"animation": 50_000, "cages": 500, "usd": 60_000}, worst_count=2)
    cage = (truth[0][:8] * 1.2, np.array([[0, 1, 2], [0, 2, 3]]))
    by_name = {c.name: c for c in cameras}
    worst = [(v, draw_view(capture, by_name[v["camera"]], v["frame"],
                           moved[frames.index(v["frame"])], faces[0], cage=cage))
             for v in summary["worst_views"]]
    figures = render_figures(frame_rows, camera_rows, units="m",
                             camera_names=info["cameras"], worst=worst, grid=grid)
    html = render_report(summary, info, frame_rows, figures)
    path = root / "index.html"
    path.write_text(html.replace("</body>", CHECK + "</body>"), encoding="utf-8")
    assert set(frame_rows[0]) == set(columns("frame_metrics"))
    return path, html


def browser_check(tmp_path, path) -> dict:
    """What :data:`CHECK` found in the page at ``path``."""
    proc = chromium(tmp_path, "--virtual-time-budget=10000", "--dump-dom", path.as_uri())
    assert proc.returncode == 0, proc.stderr[-2000:]
    found = re.search(r'<pre id="browser-check">(.*?)</pre>', proc.stdout, re.S)
    assert found, "the page's check did not run: " + proc.stdout[-500:]
    return json.loads(found.group(1).replace("&quot;", '"').replace("&amp;", "&"))


def test_the_check_sees_a_broken_image(tmp_path):
    path = tmp_path / "broken.html"
    path.write_text('<!doctype html><title>t</title><body><section id="s">x</section>'
                    '<img src="data:image/png;base64,AAAA" alt="bad">'
                    '<img src="missing.png" alt="gone">' + CHECK + "</body>")
    check = browser_check(tmp_path, path)
    assert check["images"] == 2 and check["broken"] == ["bad", "gone"]


def test_page_loads_and_every_image_decodes(page, tmp_path):
    path, html = page
    check = browser_check(tmp_path, path)
    expected = html.count("<img ")
    # 2 plots + 2 worst views x 3 pictures + 3 frames x 4 cameras x 2 kinds.
    assert check["images"] == expected == 2 + 6 + 24
    assert check["broken"] == []
    assert set(check["sections"]) == {key for key, _ in SECTIONS}
    assert all(height > 50 for height in check["sections"].values()), check["sections"]
    assert check["title"] == "cagetrack report: synthetic"


def test_page_renders_to_a_screenshot(page, tmp_path):
    path, _ = page
    shot = tmp_path / "report.png"
    proc = chromium(tmp_path, "--window-size=1400,3000", f"--screenshot={shot}",
                    path.as_uri())
    assert proc.returncode == 0, proc.stderr[-2000:]
    image = cv2.imread(str(shot))
    assert image is not None and image.shape == (3000, 1400, 3)
    # Not blank: text, plots and pictures make many distinct colours.
    assert len(np.unique(image.reshape(-1, 3), axis=0)) > 1000
