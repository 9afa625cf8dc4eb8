"""The viewer in a real browser: headless Chromium renders the live meshcat page and the saved
static HTML file; screenshots must show the robot (its visual meshes) and the obstacle.

Needs Debian's ``chromium`` (``.ci/run`` installs it); skipped with a reason otherwise.
Screenshots go to pytest's tmp_path, never into the repository.
"""

from __future__ import annotations

import shutil
import subprocess
import tempfile
import threading
import time
from pathlib import Path

import numpy as np
import pytest

CHROMIUM = next((p for p in (shutil.which("chromium"), shutil.which("chromium-browser")) if p), None)
pytestmark = pytest.mark.skipif(CHROMIUM is None, reason="chromium is not installed (apt-get install chromium)")

#: Uniform dark background, no grid: every bright grey pixel is the robot, every red one the box.
BG = (0.12, 0.12, 0.16)


class Chromium:
    """Headless Chromium driven through the DevTools protocol (a tornado websocket client).

    ``--screenshot`` with ``--virtual-time-budget`` does not wait for websocket traffic (the
    live meshcat page receives its meshes that way), so the page is polled instead: the
    screenshot is taken once the three.js scene holds at least ``min_meshes`` meshes and their
    number has been stable for half a second.
    """

    def __init__(self, *, size=(640, 480)) -> None:
        import asyncio
        import re

        self.profile = tempfile.mkdtemp(prefix="ccbf-chromium-")
        self.proc = subprocess.Popen(
            [
                CHROMIUM,
                "--headless",
                "--no-sandbox",
                "--disable-gpu",
                "--disable-quic",
                "--no-first-run",
                "--disable-background-networking",
                "--disable-component-update",
                "--disable-sync",
                "--use-gl=swiftshader",
                "--enable-unsafe-swiftshader",
                f"--user-data-dir={self.profile}",
                f"--window-size={size[0]},{size[1]}",
                "--remote-debugging-address=127.0.0.1",
                "--remote-debugging-port=0",
                "--remote-allow-origins=*",
                "about:blank",
            ],
            stdout=subprocess.DEVNULL,
            stderr=subprocess.PIPE,
            text=True,
        )
        deadline = time.monotonic() + 30
        port = None
        lines = []
        while time.monotonic() < deadline:
            line = self.proc.stderr.readline()
            if not line:
                break
            lines.append(line)
            m = re.search(r"DevTools listening on ws://127\.0\.0\.1:(\d+)/", line)
            if m:
                port = int(m.group(1))
                break
        if port is None:
            self.close()
            raise RuntimeError("chromium did not start its DevTools server: " + "".join(lines)[-2000:])
        threading.Thread(target=lambda: [None for _ in self.proc.stderr], daemon=True).start()  # drain
        import json
        import urllib.request

        pages = json.load(urllib.request.urlopen(f"http://127.0.0.1:{port}/json/list", timeout=10))
        ws = next(p["webSocketDebuggerUrl"] for p in pages if p.get("type") == "page")
        from tornado.websocket import websocket_connect

        self.loop = asyncio.new_event_loop()

        async def connect():
            return await websocket_connect(ws, max_message_size=1 << 28)

        self.conn = self.loop.run_until_complete(connect())
        self.next_id = 0

    def call(self, method: str, timeout: float = 30.0, **params):
        import asyncio
        import json

        self.next_id += 1
        mid = self.next_id

        async def exchange():
            await self.conn.write_message(json.dumps({"id": mid, "method": method, "params": params}))
            while True:
                raw = await asyncio.wait_for(self.conn.read_message(), timeout)
                if raw is None:
                    raise RuntimeError(f"DevTools connection closed during {method}")
                msg = json.loads(raw)
                if msg.get("id") == mid:  # skip events
                    if "error" in msg:
                        raise RuntimeError(f"{method}: {msg['error']}")
                    return msg.get("result", {})

        return self.loop.run_until_complete(exchange())

    def evaluate(self, expression: str):
        r = self.call("Runtime.evaluate", expression=expression, returnByValue=True)
        return r.get("result", {}).get("value")

    def screenshot(self, url: str, out: Path, *, min_meshes: int, timeout: float = 25.0) -> np.ndarray:

        self.call("Page.enable")
        self.call("Page.navigate", url=url)
        count = "(function(){try{var n=0;viewer.scene.traverse(function(o){if(o.isMesh&&o.visible)n++});return n}catch(e){return -1}})()"
        deadline = time.monotonic() + timeout
        last, stable_since = -2, time.monotonic()
        while time.monotonic() < deadline:
            n = self.evaluate(count)
            if n != last:
                last, stable_since = n, time.monotonic()
            elif n is not None and n >= min_meshes and time.monotonic() - stable_since > 0.5:
                break
            time.sleep(0.1)
        assert last is not None and last >= min_meshes, f"page showed {last} meshes after {timeout} s (< {min_meshes})"
        return self.capture(out)

    def capture(self, out: Path, *, settle: float = 0.3) -> np.ndarray:
        """Screenshot of the current page (after ``settle`` seconds of rendering)."""
        import base64

        from PIL import Image

        time.sleep(settle)
        data = self.call("Page.captureScreenshot", format="png")["data"]
        out.write_bytes(base64.b64decode(data))
        return np.asarray(Image.open(out).convert("RGB")).astype(int)

    def close(self) -> None:
        try:
            if getattr(self, "conn", None) is not None:
                self.conn.close()
                self.loop.close()
        finally:
            if self.proc.poll() is None:
                self.proc.terminate()
                try:
                    self.proc.wait(timeout=5)
                except subprocess.TimeoutExpired:
                    self.proc.kill()
            shutil.rmtree(self.profile, ignore_errors=True)


@pytest.fixture(scope="module")
def chromium():
    c = Chromium()
    yield c
    c.close()


def classify(img: np.ndarray) -> dict[str, float]:
    """Fractions of pixels that are robot-like (grey/white/black, far from the background)
    and obstacle-like (saturated red)."""
    R, G, B = img[..., 0], img[..., 1], img[..., 2]
    bg = np.array(BG) * 255
    far = np.abs(img - bg).sum(axis=2) > 90
    grey = (img.max(axis=2) - img.min(axis=2)) < 45
    red = (R > 120) & (R > G + 70) & (R > B + 70)
    # ignore meshcat's "Open Controls" bar (top right, black)
    mask = np.ones(R.shape, bool)
    mask[:30, :] = False
    return {
        "robot": float((far & grey & mask).mean()),
        "red": float((red & mask).mean()),
        "red_x": float(np.mean(np.nonzero(red & mask)[1])) if np.any(red & mask) else float("nan"),
    }


@pytest.fixture(scope="module")
def panda(get_robot):
    return get_robot("panda")


def _viewer(robot, scene, **kw):
    from ccbf_manip.viewer import Viewer

    return Viewer(
        robot, scene, background=(BG, BG), grid=False, show_closest=False, camera=(1.5, -1.1, 1.0), quiet=True, **kw
    )


def _scene():
    from ccbf_manip import Box, Scene

    return Scene([Box("box", (0.3, 0.3, 0.3), pose=[0.55, 0.35, 0.15], color=(0.9, 0.1, 0.1, 1.0))])


def test_live_viewer_draws_robot_and_moving_obstacle(panda, chromium, tmp_path):
    scene = _scene()
    v = _viewer(panda, scene)
    try:
        v.display(panda.q0)
        n_meshes = len(panda.visual_model.geometryObjects) + 1
        img = chromium.screenshot(v.url, tmp_path / "live.png", min_meshes=n_meshes)
        c = classify(img)
        assert c["robot"] > 0.01, f"robot not drawn: {c} (see {tmp_path / 'live.png'})"
        assert c["red"] > 0.01, f"obstacle not drawn: {c}"
        # move the obstacle through the scene and stream: the open page shows it elsewhere
        scene.set_pose("box", [0.35, -0.55, 0.15])
        v.display(panda.q0)
        c2 = classify(chromium.capture(tmp_path / "live_moved.png", settle=1.0))
        assert c2["red"] > 0.005 and abs(c2["red_x"] - c["red_x"]) > 40, (c, c2)
    finally:
        v.close()


def test_static_html_draws_robot_offline(panda, chromium, tmp_path):
    from ccbf_manip import Trajectory

    scene = _scene()
    v = _viewer(panda, scene, server=False)
    q = np.array([panda.q0 + d for d in np.linspace(0.0, 0.3, 10)])
    traj = Trajectory(
        t=np.linspace(0, 1, 10),
        q=q,
        u=np.zeros((10, 7)),
        u_nominal=np.zeros((10, 7)),
        D=np.ones(10),
        min_distance=np.ones(10),
        closest=[""] * 10,
        filter_status=["ok"] * 10,
        status="timeout",
        time_to_goal=None,
        final_error=0.0,
        wall_time=0.0,
    )
    path = v.save_html(tmp_path / "anim.html", traj)
    img = chromium.screenshot(
        path.as_uri(), tmp_path / "html.png", min_meshes=len(panda.visual_model.geometryObjects) + 1
    )
    c = classify(img)
    assert c["robot"] > 0.01, f"robot not drawn in the static HTML: {c} (see {tmp_path / 'html.png'})"
    assert c["red"] > 0.01, f"obstacle not drawn in the static HTML: {c}"
