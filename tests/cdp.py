"""Headless Chromium driven over the DevTools protocol, for tests and benchmarks that need
real-time timings and input (``--virtual-time-budget`` distorts timings, ``--dump-dom``
cannot press keys).

    with Chromium(url, width=1280, height=720) as page:
        page.evaluate("1 + 1")          # -> 2
        page.key("ArrowRight")
        png = page.screenshot()         # bytes
"""

from __future__ import annotations

import base64
import json
import os
import shutil
import signal
import subprocess
import tempfile
import time
import urllib.request
from pathlib import Path

CHROMIUM = next((p for p in map(shutil.which, ("chromium", "chromium-browser",
                                               "google-chrome")) if p), None)
# Set to 1 (as .ci/run does, where Chromium is installed), a browser test without a
# browser fails instead of skipping.
REQUIRE = "CAGETRACK_REQUIRE_BROWSER"


def pytest_runtest_setup(item):
    """The gate of tests marked ``browser`` (imported by conftest.py): skip them without
    Chromium, or fail them when :data:`REQUIRE` is 1."""
    if item.get_closest_marker("browser") is None or CHROMIUM is not None:
        return
    import pytest

    reason = "no Chromium on this machine (Debian: apt-get install chromium)"
    if os.environ.get(REQUIRE) == "1":
        pytest.fail(f"{reason}, and {REQUIRE}=1 requires one", pytrace=False)
    pytest.skip(reason)

# WebGL2 without a GPU: ANGLE on SwiftShader, Chromium's software rasterizer.
FLAGS = ("--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
         "--disable-background-networking", "--disable-component-update", "--disable-sync",
         "--hide-scrollbars", "--use-gl=angle", "--use-angle=swiftshader",
         "--enable-unsafe-swiftshader", "--remote-debugging-port=0")

# Key name -> (key, code, windowsVirtualKeyCode) for Input.dispatchKeyEvent.
_KEYS = {"ArrowRight": ("ArrowRight", "ArrowRight", 39),
         "ArrowLeft": ("ArrowLeft", "ArrowLeft", 37), "ArrowUp": ("ArrowUp", "ArrowUp", 38),
         "ArrowDown": ("ArrowDown", "ArrowDown", 40), " ": (" ", "Space", 32),
         "Home": ("Home", "Home", 36), "End": ("End", "End", 35)}


class Chromium:
    """One headless Chromium with one page at ``url``, closed on exit of the ``with``.

    Parameters
    ----------
    url : str
        Page to open, e.g. ``Path(...).as_uri()``.
    width, height : int
        Window size in CSS pixels (device scale factor 1).
    timeout : float
        Seconds to wait for the browser to start and for each command.
    """

    def __init__(self, url: str, *, width: int = 1280, height: int = 720,
                 timeout: float = 60.0):
        import websocket  # test extra: websocket-client

        if CHROMIUM is None:
            raise RuntimeError("no Chromium on this machine")
        self._profile = tempfile.TemporaryDirectory(prefix="cdp-profile-")
        self._proc = subprocess.Popen(
            [CHROMIUM, *FLAGS, f"--user-data-dir={self._profile.name}",
             f"--window-size={width},{height}", "about:blank"],
            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
        self._timeout = timeout
        self._id = 0
        try:
            port = self._port()
            with urllib.request.urlopen(f"http://127.0.0.1:{port}/json/list",
                                        timeout=timeout) as r:
                targets = json.load(r)
            target = next(t for t in targets if t["type"] == "page")
            self._ws = websocket.create_connection(target["webSocketDebuggerUrl"],
                                                   timeout=timeout, suppress_origin=True)
            self.send("Page.enable")
            self.send("Runtime.enable")
            self.send("Emulation.setDeviceMetricsOverride", width=width, height=height,
                      deviceScaleFactor=1, mobile=False)
            self.send("Page.navigate", url=url)
            self.wait_for("document.readyState === 'complete'")
        except BaseException:
            self.close()
            raise

    def _port(self) -> int:
        """The DevTools port, from the file Chromium writes in its profile."""
        path = Path(self._profile.name) / "DevToolsActivePort"
        deadline = time.monotonic() + self._timeout
        while time.monotonic() < deadline:
            if self._proc.poll() is not None:
                raise RuntimeError(f"Chromium exited with code {self._proc.returncode}")
            lines = path.read_text().split() if path.exists() else []
            if lines:
                return int(lines[0])
            time.sleep(0.05)
        raise TimeoutError("Chromium did not open its DevTools port")

    def send(self, method: str, **params) -> dict:
        """Send one DevTools command and return its result (events are dropped)."""
        self._id += 1
        self._ws.send(json.dumps({"id": self._id, "method": method, "params": params}))
        while True:
            reply = json.loads(self._ws.recv())
            if reply.get("id") == self._id:
                if "error" in reply:
                    raise RuntimeError(f"{method}: {reply['error']}")
                return reply["result"]

    def evaluate(self, expression: str):
        """Value of a JavaScript expression in the page (promises are awaited)."""
        result = self.send("Runtime.evaluate", expression=expression, awaitPromise=True,
                           returnByValue=True)
        if "exceptionDetails" in result:
            details = result["exceptionDetails"]
            raise RuntimeError(details.get("exception", {}).get("description")
                               or details.get("text"))
        return result["result"].get("value")

    def wait_for(self, expression: str, timeout: float | None = None):
        """Poll until a JavaScript expression is truthy; return its value."""
        deadline = time.monotonic() + (timeout or self._timeout)
        while time.monotonic() < deadline:
            value = self.evaluate(expression)
            if value:
                return value
            time.sleep(0.05)
        raise TimeoutError(f"timed out waiting for {expression!r}")

    def next_frames(self, count: int = 2) -> None:
        """Wait until the page has run ``count`` more animation frames: every
        requestAnimationFrame callback it had asked for (a drawing of what changed) has
        run."""
        self.evaluate("new Promise(done => { let k = %d; const step = () => --k > 0 ? "
                      "requestAnimationFrame(step) : done(true); "
                      "requestAnimationFrame(step); })" % count)

    def key(self, name: str) -> None:
        """Press and release one key: a name of :data:`_KEYS`, a digit or a letter."""
        if name in _KEYS:
            key, code, vk = _KEYS[name]
        elif len(name) == 1 and name.isalnum():
            key, vk = name, ord(name.upper())
            code = f"Digit{name}" if name.isdigit() else f"Key{name.upper()}"
        else:
            raise ValueError(f"no key {name!r}")
        common = {"key": key, "code": code, "windowsVirtualKeyCode": vk}
        self.send("Input.dispatchKeyEvent", type="keyDown",
                  **common, **({"text": key} if len(key) == 1 else {}))
        self.send("Input.dispatchKeyEvent", type="keyUp", **common)

    def drag(self, start: tuple[float, float], end: tuple[float, float], *,
             shift: bool = False, steps: int = 5) -> None:
        """Drag the left mouse button from ``start`` to ``end`` (CSS pixels)."""
        modifiers = 8 if shift else 0
        mouse = {"button": "left", "modifiers": modifiers}
        self.send("Input.dispatchMouseEvent", type="mousePressed", x=start[0], y=start[1],
                  clickCount=1, buttons=1, **mouse)
        for i in range(1, steps + 1):
            x = start[0] + (end[0] - start[0]) * i / steps
            y = start[1] + (end[1] - start[1]) * i / steps
            self.send("Input.dispatchMouseEvent", type="mouseMoved", x=x, y=y, buttons=1,
                      **mouse)
        self.send("Input.dispatchMouseEvent", type="mouseReleased", x=end[0], y=end[1],
                  clickCount=1, buttons=0, **mouse)

    def wheel(self, at: tuple[float, float], delta_y: float) -> None:
        """Turn the mouse wheel over ``at`` (CSS pixels)."""
        self.send("Input.dispatchMouseEvent", type="mouseWheel", x=at[0], y=at[1],
                  deltaX=0, deltaY=delta_y)

    def screenshot(self) -> bytes:
        """PNG of the viewport."""
        return base64.b64decode(self.send("Page.captureScreenshot", format="png")["data"])

    def close(self) -> None:
        ws = getattr(self, "_ws", None)
        if ws is not None:
            ws.close()
        # Chromium's helper processes (in its session) may still write to the profile
        # after the browser process exits: end them all before removing it.
        _end_group(self._proc)
        self._profile.cleanup()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


def _end_group(proc: subprocess.Popen, timeout: float = 10.0) -> None:
    """Terminate a process and every other process of its group (SIGTERM, then SIGKILL
    after ``timeout`` seconds), waiting until none is left running."""
    for sig in (signal.SIGTERM, signal.SIGKILL):
        try:
            os.killpg(proc.pid, sig)
        except ProcessLookupError:
            break
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            if proc.poll() is not None and not _group_running(proc.pid):
                return
            time.sleep(0.05)
    proc.wait()


def _group_running(pgid: int) -> bool:
    """Whether a process of group ``pgid`` is still running (not a zombie)."""
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat.read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        if int(fields[2]) == pgid and fields[0] != "Z":
            return True
    return False


def player_frame_rate(page: Chromium, seconds: float = 5.0) -> tuple[float, float, list]:
    """Frames the animation player (cagetrack/report/templates/player.html) draws per
    second while it plays, from its requestAnimationFrame timings over at least
    ``seconds``; the player must be playing already.

    Returns
    -------
    fps : float
    span : float
        Seconds between the first and last timing.
    regen : list of float
        Milliseconds of regeneration (and normals) of each new frame in that time.
    """
    page.evaluate("player.resetStats()")
    time.sleep(seconds)
    page.wait_for(f"(t => t.length > 1 && t[t.length - 1] - t[0] >= {1000 * seconds})"
                  "(player.stats().times)", timeout=seconds + 30)
    stats = page.evaluate("player.stats()")
    t = stats["times"]
    span = (t[-1] - t[0]) / 1000.0
    return (len(t) - 1) / span, span, stats["regen"]
