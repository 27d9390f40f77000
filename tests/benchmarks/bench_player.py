"""Benchmark of the animation player on a finished run (crane): size, compression error,
regeneration time and frame rate in headless Chromium (software WebGL2).

    python tests/benchmarks/bench_player.py --results /work/base/results/crane \
        [--k 12 16 24 32] [--windows 3] [--images-k 16]

Prints one table, a row per number of weights kept per vertex: the page's size without
pictures, the regeneration error against the full H (RMS and max, % of the bounding-box
diagonal and cm), the page's regeneration and vertex normals per frame (mean over all
frames, outside the draw loop), and the frame rate at 1280x720 while playing, mesh and
cage drawn (median of --windows windows of 5 s of requestAnimationFrame timings), in the
default (following) view and in the view of the whole motion. A baseline row measured in
the same run draws nothing (mesh and cage off): the ceiling of the browser's frame clock.
Then the size with the camera pictures, and the frame rate through a capture camera
(picture, mesh and cage), for --images-k.
"""

import argparse
import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from benchtable import table
from cagetrack.capture.folder import load_capture
from cagetrack.export.animation import read_animation
from cagetrack.io.images import read_image
from cagetrack.io.jsonio import read_json
from cagetrack.report.player import write_player

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from cdp import Chromium, player_frame_rate  # noqa: E402


def frame_rates(page, windows: int, seconds: float = 5.0) -> list[float]:
    """Frames drawn per second while playing, one value per window of ``seconds``."""
    page.evaluate("player.setFrame(0)")
    page.evaluate("player.play()")
    time.sleep(1.0)
    out = [player_frame_rate(page, seconds)[0] for _ in range(windows)]
    page.evaluate("player.pause()")
    return out


def measure(path: Path, windows: int, views: dict) -> dict:
    """Regeneration time and the median frame rate of each named view settings."""
    out = {}
    with Chromium(path.as_uri(), width=1280, height=720) as page:
        page.wait_for("window.player && window.player.ready || window.playerError")
        error = page.evaluate("window.playerError || null")
        if error:
            raise RuntimeError(error)
        page.wait_for("player.stats().times.length > 0")
        assert page.evaluate("player.canvasSize()") == [1280, 720]
        cost = page.evaluate(f"player.benchRegen({3 * len(page.evaluate('player.meta.frames'))})")
        out["regen_ms"], out["normals_ms"] = cost["regen"], cost["normals"]
        for name, settings in views.items():
            page.evaluate(f"player.set({settings})")
            if "camera" in settings:
                page.wait_for("player.picturesReady(player.state.camera)")
            out[name] = statistics.median(frame_rates(page, windows))
    return out


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--results", required=True, type=Path,
                        help="results/<capture> of a finished run")
    parser.add_argument("--k", type=int, nargs="+", default=[12, 16, 24, 32])
    parser.add_argument("--images-k", type=int, default=16)
    parser.add_argument("--windows", type=int, default=3)
    args = parser.parse_args()

    info = read_json(args.results / "capture.json")
    capture = load_capture(info["root"])
    cameras = capture.load_cameras()
    animation = read_animation(args.results / "export" / "cage_animation.h5")
    m = animation["H"].shape[0]
    def truth(frames):
        return np.stack([capture.read_frame(int(f), expect_vertices=m) for f in frames])

    cm = 100.0 if animation["units"] == "m" else float("nan")
    views = {"fps_follow": "{mesh: true, cage: true, follow: true, camera: -1}",
             "fps_whole": "{mesh: true, cage: true, follow: false, camera: -1}"}
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for k in args.k:
            path = Path(tmp) / f"player_k{k}.html"
            start = time.perf_counter()
            stats = write_player(path, animation, k=k, cameras=cameras, truth=truth)
            build_s = time.perf_counter() - start
            d = stats["diagonal"]
            row = {"k": k, "MB": stats["bytes"] / 1e6, "build_s": build_s,
                   "rms_%diag": 100 * stats["rms"] / d, "max_%diag": 100 * stats["max"] / d,
                   "rms_cm": stats["rms"] * cm, "max_cm": stats["max"] * cm}
            if not rows:
                baseline = measure(path, args.windows,
                                   {"fps_follow": "{mesh: false, cage: false}"})
                rows.append({"k": "nothing drawn", "fps_follow": baseline["fps_follow"]})
            row.update(measure(path, args.windows, views))
            rows.append(row)
        print(table(rows, ["k", "MB", "build_s", "rms_%diag", "max_%diag", "rms_cm",
                           "max_cm", "regen_ms", "normals_ms", "fps_follow", "fps_whole"]))

        def image(camera, frame):
            return read_image(capture.image_path("images", camera, frame))

        path = Path(tmp) / "player_images.html"
        start = time.perf_counter()
        stats = write_player(path, animation, k=args.images_k, cameras=cameras, image=image,
                             truth=truth)
        build_s = time.perf_counter() - start
        got = measure(path, args.windows,
                      {"fps_camera": "{mesh: true, cage: true, camera: 0}"})
        print(f"\nwith the camera pictures (k = {args.images_k}): {stats['bytes'] / 1e6:.2f} MB "
              f"of which pictures {stats['image_bytes'] / 1e6:.2f} MB, built in {build_s:.0f} s;"
              f" {got['fps_camera']:.1f} frames per second through camera "
              f"{cameras[0].name} (picture, mesh and cage)")


if __name__ == "__main__":
    main()
