r"""Meshcat viewer: the robot, its obstacles, the closest pair and D, live or as a static HTML file.

:class:`Viewer` draws a :class:`~ccbf_manip.robot.Robot` (its visual meshes through
Pinocchio's ``MeshcatVisualizer``; optionally its collision geometry) and the obstacles of a
:class:`~ccbf_manip.scene.Scene` in a meshcat scene, then

* streams configurations: ``viewer.display(q, info)`` inside a control loop, with a fading
  trail of a chosen frame (the end effector by default), a line between the witness points of
  the current closest robot–obstacle pair and a text label with D and the distance;
* plays a :class:`~ccbf_manip.simulate.Trajectory` back (``viewer.play(traj, speed=2)``);
* saves a self-contained static HTML animation (``viewer.save_html("run.html", traj)``) that
  opens offline in any browser, without Python;
* keeps obstacles in sync with the scene: obstacles moved with :meth:`Scene.set_pose` move in the
  viewer at the next ``display`` (``scene.version`` / ``scene.changed_since``), and adding or
  removing obstacles redraws them.

Server
------
``Viewer(robot, scene)`` starts its own meshcat server in a subprocess, **bound to 127.0.0.1
only**. (meshcat 0.3.2's own ``meshcat.Visualizer()`` binds the ZMQ socket to 127.0.0.1 but
its HTTP/websocket server to *every* interface, ``0.0.0.0`` and ``::``; the subprocess here
runs the same server with Tornado's listen address forced to ``127.0.0.1``.) The server stops
when the viewer is closed (``close()``, ``with Viewer(...)``, or at interpreter exit). Pass
``zmq_url="tcp://127.0.0.1:6000"`` to attach to a server you started yourself
(``meshcat-server``), e.g. one that outlives your script; ``server=False`` draws into an
in-memory scene only (no process, no URL), which is all :meth:`Viewer.save_html` needs.

Every command sent to meshcat is also recorded locally (the same scene tree the server keeps),
so the static HTML is built without asking the server and works even after it is gone.

Example::

    viewer = Viewer(robot, scene, open=True)       # prints/opens http://127.0.0.1:7000/static/
    traj = simulate(controller, nominal, q0, callback=viewer.callback)   # live, at loop rate
    viewer.play(traj, speed=2.0)                   # replay twice as fast
    viewer.save_html("reach.html", traj)           # offline animation
"""

from __future__ import annotations

import atexit
import base64
import html as _html
import math
import os
import subprocess
import sys
import threading
import time
import warnings
from collections import deque
from pathlib import Path
from typing import Any, Mapping, Sequence

import coal
import meshcat
import meshcat.geometry as mg
import numpy as np
import pinocchio as pin
import umsgpack
from meshcat.animation import Animation
from meshcat.commands import SetAnimation
from meshcat.servers.tree import SceneTree, find_node, walk

__all__ = ["Viewer", "RobotDrawing", "start_server", "MeshcatServer"]

Color = Sequence[float]

#: Colours (RGBA in [0, 1]).
DEFAULT_OBSTACLE_COLOR = (0.85, 0.33, 0.25, 0.85)
TRAIL_COLOR = (0.10, 0.45, 0.95)
CLOSEST_COLOR = (0.95, 0.10, 0.45)
BACKGROUND = ((1.0, 1.0, 1.0), (0.80, 0.82, 0.86))  # top, bottom

_SERVER_CODE = r"""
import sys
import tornado.web
_listen = tornado.web.Application.listen
def _listen_localhost(self, port, address="127.0.0.1", **kwargs):
    # meshcat 0.3.2 calls app.listen(port) without an address: every interface.
    return _listen(self, port, address="127.0.0.1", **kwargs)
tornado.web.Application.listen = _listen_localhost
from meshcat.servers import zmqserver as _zs
_handle = _zs.ZMQWebSocketBridge.handle_zmq
def _handle_zmq(self, frames):
    # extra request: how many browsers are connected (answered at once, unlike "wait")
    if frames and frames[0] == b"ccbf_clients":
        self.zmq_socket.send(str(len(self.websocket_pool)).encode())
        return
    _handle(self, frames)
_zs.ZMQWebSocketBridge.handle_zmq = _handle_zmq
from meshcat.servers.zmqserver import main
sys.argv = ["ccbf-meshcat-server"] + sys.argv[1:]
main()
"""


# ----------------------------------------------------------------------------------------
# server process
# ----------------------------------------------------------------------------------------
class MeshcatServer:
    """A meshcat server subprocess bound to 127.0.0.1 (see :func:`start_server`).

    Attributes
    ----------
    zmq_url, web_url:
        Where to send commands, and the page to open in a browser.
    process:
        The :class:`subprocess.Popen` object.
    """

    def __init__(self, process: subprocess.Popen, zmq_url: str, web_url: str) -> None:
        self.process = process
        self.zmq_url = zmq_url
        self.web_url = web_url
        atexit.register(self.stop)

    @property
    def alive(self) -> bool:
        """True while the server process runs."""
        return self.process.poll() is None

    def stop(self) -> None:
        """Terminate the server process (idempotent)."""
        p = self.process
        if p.poll() is None:
            p.terminate()
            try:
                p.wait(timeout=3)
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait(timeout=3)


def start_server(*, timeout: float = 30.0) -> MeshcatServer:
    """Start a meshcat server (ZMQ + HTTP/websocket) listening on 127.0.0.1 only.

    Ports are the first free ones from 6000 (ZMQ) and 7000 (HTTP), as with ``meshcat-server``.

    Raises
    ------
    RuntimeError
        If the server exits or does not report its URLs within ``timeout`` seconds.
    """
    proc = subprocess.Popen(
        [sys.executable, "-u", "-c", _SERVER_CODE],
        stdout=subprocess.PIPE,
        stderr=subprocess.DEVNULL,
        stdin=subprocess.DEVNULL,
        start_new_session=True,
    )
    urls: dict[str, str] = {}
    done = threading.Event()

    def reader() -> None:
        assert proc.stdout is not None
        for raw in proc.stdout:
            line = raw.decode("utf-8", "replace").strip()
            for key in ("zmq_url", "web_url"):
                if line.startswith(key + "="):
                    urls[key] = line.split("=", 1)[1]
            if len(urls) == 2:
                done.set()
        done.set()  # EOF: the process ended

    threading.Thread(target=reader, daemon=True, name="meshcat-server-stdout").start()
    if not done.wait(timeout) or len(urls) != 2:
        code = proc.poll()
        if code is None:
            proc.kill()
        raise RuntimeError(
            "could not start the meshcat server "
            + (f"(exit code {code})" if code is not None else f"(no URL after {timeout:g} s)")
            + f": {sys.executable} -c <meshcat.servers.zmqserver with a 127.0.0.1 listener>"
        )
    return MeshcatServer(proc, urls["zmq_url"], urls["web_url"])


# ----------------------------------------------------------------------------------------
# a meshcat "window" that records every command (and forwards it to a server if any)
# ----------------------------------------------------------------------------------------
class _RecordingWindow:
    """Stand-in for ``meshcat.visualizer.ViewerWindow``.

    Keeps the scene tree the meshcat server would keep (objects, transforms, properties,
    animations) so that :meth:`static_html` works without a server, and forwards each command
    to a real server when connected. A server that stops answering (``timeout`` seconds) is
    dropped with a warning; recording continues.
    """

    def __init__(self, zmq_url: str | None = None, *, web_url: str | None = None, timeout: float = 15.0) -> None:
        self.tree = SceneTree()
        self.zmq_url = zmq_url
        self.web_url = web_url
        self.timeout_ms = int(timeout * 1000)
        self.socket = None
        self.sent = 0
        if zmq_url is not None:
            import zmq

            self._zmq = zmq
            self.context = zmq.Context.instance()
            self._connect()
            if self.web_url is None:
                self.socket.send(b"url")
                self.web_url = self._recv("asking the server for its URL").decode("utf-8")
                # meshcat's own client reconnects after asking for the URL (see ViewerWindow).
                self._connect()

    def _connect(self) -> None:
        if self.socket is not None:
            self.socket.close(linger=0)
        self.socket = self.context.socket(self._zmq.REQ)
        self.socket.setsockopt(self._zmq.LINGER, 0)
        self.socket.connect(self.zmq_url)

    def _recv(self, what: str) -> bytes:
        if not self.socket.poll(self.timeout_ms):
            self.socket.close(linger=0)
            self.socket = None
            raise TimeoutError(f"meshcat server at {self.zmq_url} did not answer within {self.timeout_ms} ms ({what})")
        return self.socket.recv()

    @property
    def connected(self) -> bool:
        return self.socket is not None

    # -- meshcat's window interface ---------------------------------------------------------
    def send(self, command) -> None:
        data = command.lower()
        packed = umsgpack.packb(data)
        self.send_raw(data["type"], data["path"], packed)

    def send_raw(self, kind: str, path: str, packed: bytes, *, record: bool = True) -> None:
        if record:
            self._record(kind, path, packed)
        if self.socket is None:
            return
        try:
            self.socket.send_multipart([kind.encode("utf-8"), path.encode("utf-8"), packed])
            self._recv(kind)
            self.sent += 1
        except TimeoutError as exc:
            warnings.warn(f"{exc}; the viewer keeps recording but stops streaming", RuntimeWarning, stacklevel=3)

    def open(self) -> None:
        if self.web_url:
            import webbrowser

            webbrowser.open(self.web_url, new=2)

    def clients(self) -> int | None:
        """Number of connected browsers (servers started by :func:`start_server` only), else None."""
        if self.socket is None:
            return None
        self.socket.send(b"ccbf_clients")
        try:
            reply = self._recv("ccbf_clients")
        except TimeoutError:
            return None
        try:
            return int(reply)
        except ValueError:  # another meshcat server: "error: unrecognized comand"
            return None

    def wait(self) -> str:
        """Block until a browser is connected (meshcat's own "wait"; no timeout)."""
        if self.socket is None:
            return "no server"
        self.socket.send(b"wait")
        return self.socket.recv().decode("utf-8")

    def get_scene(self) -> str:
        return self.static_html()

    # -- local scene tree (mirrors meshcat.servers.zmqserver.ZMQWebSocketBridge.handle_zmq) --
    def _record(self, kind: str, path: str, packed: bytes) -> None:
        parts = [p for p in path.split("/") if p]
        if kind == "set_transform":
            find_node(self.tree, parts).transform = packed
        elif kind == "set_object":
            node = find_node(self.tree, parts)
            node.object = packed
            node.properties = []
        elif kind == "set_property":
            node = find_node(self.tree, parts)
            key = umsgpack.unpackb(packed).get("property")
            node.properties = [p for p in node.properties if p[0] != key] + [(key, packed)]
        elif kind == "set_animation":
            find_node(self.tree, parts).animation = packed
        elif kind == "delete":
            if parts:
                parent = find_node(self.tree, parts[:-1])
                parent.pop(parts[-1], None)
            else:
                self.tree = SceneTree()

    def commands(self) -> list[bytes]:
        """The recorded scene as packed meshcat commands, in the order a browser needs them."""
        out: list[bytes] = []
        for node in walk(self.tree):
            if node.object is not None:
                out.append(node.object)
            out.extend(p for _, p in node.properties)
            if node.transform is not None:
                out.append(node.transform)
            if node.animation is not None:
                out.append(node.animation)
        return out

    def static_html(self, *, extra: Sequence[bytes] = (), title: str = "ccbf_manip", overlay: str = "") -> str:
        """A self-contained HTML page (meshcat's JavaScript inlined) drawing the recorded scene."""
        return _html_page(self.commands() + list(extra), title=title, overlay=overlay)


def _meshcat_js() -> str:
    path = Path(meshcat.__file__).parent / "viewer" / "dist" / "main.min.js"
    return path.read_text(encoding="utf-8")


def _html_page(commands: Sequence[bytes], *, title: str, overlay: str) -> str:
    # Commands are decoded synchronously, in order (meshcat's own export uses fetch() on data
    # URLs, whose promises may resolve out of order: an animation could arrive before its
    # objects). "</script" cannot occur in base64 text.
    blobs = ",\n".join(f'"{base64.b64encode(c).decode("ascii")}"' for c in commands)
    js = _meshcat_js().replace("</script", "<\\/script")
    box = f'<div id="ccbf-overlay">{overlay}</div>' if overlay else ""
    return f"""<!DOCTYPE html>
<html>
<head><meta charset="utf-8"><title>{_html.escape(title)}</title>
<style>
body {{ margin: 0; }}
#meshcat-pane {{ width: 100vw; height: 100vh; overflow: hidden; }}
#ccbf-overlay {{ position: absolute; left: 8px; top: 8px; padding: 6px 10px; background: rgba(255,255,255,0.85);
  font: 13px/1.35 monospace; white-space: pre; border-radius: 4px; pointer-events: none; color: #222; }}
</style></head>
<body>
<div id="meshcat-pane"></div>
{box}
<script>{js}</script>
<script>
var viewer = new MeshCat.Viewer(document.getElementById("meshcat-pane"));
var ccbfCommands = [
{blobs}
];
var ccbfErrors = 0;
for (var i = 0; i < ccbfCommands.length; i++) {{
  var s = atob(ccbfCommands[i]);
  var b = new Uint8Array(s.length);
  for (var j = 0; j < s.length; j++) b[j] = s.charCodeAt(j);
  try {{ viewer.handle_command_bytearray(b); }} catch (e) {{ ccbfErrors++; console.error("ccbf_manip: command " + i + ": " + e); }}
}}
ccbfCommands = null;
window.ccbfReady = true;
</script>
</body>
</html>
"""


# ----------------------------------------------------------------------------------------
# meshcat geometry helpers
# ----------------------------------------------------------------------------------------
class _TextTexture(mg.Texture):
    """meshcat's ``_text`` canvas texture (supported by the bundled JavaScript)."""

    def __init__(self, text: str, font_size: int = 48, font_face: str = "sans-serif") -> None:
        super().__init__()
        self.text, self.font_size, self.font_face = text, font_size, font_face

    def lower(self, object_data):
        return {"uuid": self.uuid, "type": "_text", "text": self.text,
                "font_size": self.font_size, "font_face": self.font_face}


class _Plane(mg.Geometry):
    def __init__(self, width: float, height: float) -> None:
        super().__init__()
        self.width, self.height = width, height

    def lower(self, object_data):
        return {"uuid": self.uuid, "type": "PlaneGeometry", "width": self.width, "height": self.height,
                "widthSegments": 1, "heightSegments": 1}


def _rgb_int(c: Color) -> int:
    r, g, b = (int(round(255 * min(max(float(v), 0.0), 1.0))) for v in c[:3])
    return (r << 16) + (g << 8) + b


def _material(color: Color, *, kind=mg.MeshPhongMaterial, **kw) -> mg.Material:
    alpha = float(color[3]) if len(color) > 3 else 1.0
    return kind(color=_rgb_int(color), opacity=alpha, transparent=alpha < 1.0, **kw)


_Y_TO_Z = np.array([[1.0, 0, 0, 0], [0, 0, -1.0, 0], [0, 1.0, 0, 0], [0, 0, 0, 1.0]])  # three.js y-axis -> z


def _obstacle_geometry(obs) -> tuple[mg.Geometry, np.ndarray]:
    """meshcat geometry of an obstacle and the fixed transform obstacle frame <- geometry."""
    from .scene import Box, Capsule, ConvexMesh, Cylinder, Sphere

    if isinstance(obs, Sphere):
        return mg.Sphere(obs.radius), np.eye(4)
    if isinstance(obs, Box):
        return mg.Box(list(obs.size)), np.eye(4)
    if isinstance(obs, Cylinder):
        return mg.Cylinder(obs.length, obs.radius), _Y_TO_Z
    if isinstance(obs, Capsule):
        from pinocchio.visualize.meshcat_visualizer import createCapsule

        return createCapsule(obs.length, obs.radius), np.eye(4)
    if isinstance(obs, ConvexMesh):
        return mg.TriangularMeshGeometry(obs.vertices, obs.faces), np.eye(4)
    # Unknown obstacle type: draw its coal geometry through Pinocchio's converter.
    from pinocchio.visualize.meshcat_visualizer import loadMesh

    g = obs.geometry()
    if isinstance(g, coal.ConvexBase):
        return loadMesh(g), np.eye(4)
    raise TypeError(f"cannot draw obstacle '{obs.name}' of type {type(obs).__name__}")


def _segment_matrix(p1: np.ndarray, p2: np.ndarray) -> tuple[np.ndarray, float]:
    """Rigid transform taking the x axis to the direction p1 -> p2, placed at p1; and the length."""
    d = np.asarray(p2, float) - np.asarray(p1, float)
    L = float(np.linalg.norm(d))
    M = np.eye(4)
    M[:3, 3] = p1
    if L > 1e-12:
        x = d / L
        a = np.array([0.0, 0.0, 1.0]) if abs(x[2]) < 0.9 else np.array([1.0, 0.0, 0.0])
        y = np.cross(a, x)
        y /= np.linalg.norm(y)
        z = np.cross(x, y)
        M[:3, :3] = np.column_stack([x, y, z])
    return M, L


def _fade(n: int, color: Color, background: Color, gamma: float = 1.5) -> np.ndarray:
    """(3, n) vertex colours fading from the background (oldest) to ``color`` (newest)."""
    s = (np.arange(n) + 1.0) / max(n, 1)
    s = s**gamma
    c, b = np.asarray(color[:3], float), np.asarray(background[:3], float)
    return (b[:, None] + (c - b)[:, None] * s[None, :]).astype(np.float32)


def _default_frame(robot) -> str:
    """A well-known tool frame if the robot has one, else the deepest body frame of the chain."""
    model = robot.model
    for name in ("panda_hand_tcp", "tool0", "ee_link", "gripperMover", "j2s6s200_end_effector", "gripper"):
        if model.existFrame(name):
            return name
    best, best_depth = model.frames[len(model.frames) - 1].name, -1
    for f in model.frames:
        if f.type != pin.FrameType.BODY:
            continue
        depth = len(model.supports[f.parentJoint])
        if depth > best_depth:
            best, best_depth = f.name, depth
    return best


# ----------------------------------------------------------------------------------------
# one robot drawing
# ----------------------------------------------------------------------------------------
class RobotDrawing:
    """One robot in a :class:`Viewer` (the primary one, a comparison run, a goal ghost).

    Created by :class:`Viewer` and :meth:`Viewer.add_robot`; use :meth:`display`.
    """

    def __init__(
        self,
        viewer: "Viewer",
        robot,
        name: str,
        *,
        color: Color | None = None,
        collision: bool = False,
        collision_color: Color = (0.3, 0.8, 0.3, 0.45),
        visuals: bool = True,
        frame: str | None = None,
        trail: bool = True,
        trail_length: int = 400,
        trail_color: Color = TRAIL_COLOR,
        closest: bool = True,
        label: bool = True,
        label_position: Sequence[float] | None = None,
    ) -> None:
        from pinocchio.visualize import MeshcatVisualizer

        self.viewer = viewer
        self.robot = robot
        self.name = name
        self.root = f"{viewer.prefix}/{name}"
        self.color = None if color is None else tuple(float(c) for c in color)
        vmodel = robot.visual_model.copy()
        if self.color is not None and visuals:
            rgba = np.array(self.color + ((1.0,) if len(self.color) == 3 else ()), dtype=float)
            dae = 0
            for go in vmodel.geometryObjects:
                if str(go.meshPath).lower().endswith(".dae"):
                    # meshcat 0.3.2's JavaScript ignores materials sent with a Collada mesh, and
                    # Pinocchio's override path then fails to draw the mesh at all: keep the file's.
                    dae += 1
                    continue
                go.meshColor = rgba
                go.overrideMaterial = True
            if dae:
                warnings.warn(f"{dae} Collada (.dae) visual meshes of '{robot.name}' keep their own colours "
                              "(meshcat 0.3.2 cannot recolour them); for a uniform colour use "
                              "visuals=False, collision=True, collision_color=...", UserWarning, stacklevel=3)
        self.model = robot.model
        self.data = robot.model.createData()
        self.cmodel = robot.collision_model
        self.cdata = pin.GeometryData(self.cmodel)
        # Only what is shown is loaded (hidden meshes would still be sent and saved in HTML files).
        # (Pinocchio's visualizer needs geometry models, so hidden ones are empty ones.)
        self.viz = MeshcatVisualizer(robot.model, robot.collision_model if collision else pin.GeometryModel(),
                                     vmodel if visuals else pin.GeometryModel())
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # "get_image" capability notice of meshcat 0.3.x
            self.viz.initViewer(viewer=viewer.vis)
            self.viz.loadViewerModel(rootNodeName=self.root, visual_color=None,
                                     collision_color=tuple(collision_color) if collision else None)
        self.viz.displayCollisions(bool(collision))
        self.viz.displayVisuals(bool(visuals))
        self.frame = frame if frame is not None else _default_frame(robot)
        if not self.model.existFrame(self.frame):
            raise ValueError(f"frame '{self.frame}' is not a frame of robot '{robot.name}'")
        self.frame_id = self.model.getFrameId(self.frame)
        self.trail_enabled = bool(trail)
        self.trail = deque(maxlen=int(trail_length))
        self.trail_color = tuple(trail_color)
        self.closest_enabled = bool(closest)
        self.label_enabled = bool(label)
        self.label_position = np.array(label_position if label_position is not None else (0.0, 0.0, 1.05))
        self._last_trail_send = 0.0
        self._last_label = None
        self._last_label_send = 0.0
        self.q = None
        self._geom_ids = {go.name: i for i, go in enumerate(self.cmodel.geometryObjects)}
        self._req = coal.DistanceRequest()
        self._res = coal.DistanceResult()
        if self.closest_enabled:
            v = viewer.vis[self.root + "_marks"]
            line = mg.Line(mg.PointsGeometry(np.array([[0, 1.0], [0, 0], [0, 0]], dtype=np.float32)),
                           mg.LineBasicMaterial(color=_rgb_int(CLOSEST_COLOR), linewidth=3))
            v["closest/line"].set_object(line)
            for end in ("p1", "p2"):
                v[f"closest/{end}"].set_object(mg.Sphere(0.012), _material(CLOSEST_COLOR))
            v["closest"].set_property("visible", False)

    # ---------------------------------------------------------------------------- drawing
    def _vis(self, sub: str):
        return self.viewer.vis[f"{self.root}_marks/{sub}"]

    def visual_nodes(self) -> list[tuple[str, pin.GeometryObject]]:
        """(meshcat path, geometry object) of every visual geometry."""
        out = []
        for kind, gm in ((pin.GeometryType.VISUAL, self.viz.visual_model if self.viz.display_visuals else None),
                         (pin.GeometryType.COLLISION, self.viz.collision_model if self.viz.display_collisions else None)):
            if gm is not None:
                out += [(self.viz.getViewerNodeName(go, kind), go, kind) for go in gm.geometryObjects]
        return out

    def display(
        self,
        q: np.ndarray,
        info: Any = None,
        *,
        D: float | None = None,
        closest: tuple[str, np.ndarray, np.ndarray, float] | None = None,
        text: str | None = None,
    ) -> None:
        """Place the robot at q; update the trail, the closest pair and the label.

        Parameters
        ----------
        q:
            Configuration (size nq).
        info:
            The :class:`~ccbf_manip.controller.FilterInfo` of this step (optional): D and the
            closest pair (``info.evaluation.min_label``) are taken from it.
        D:
            D(q) to print when no ``info`` is given.
        closest:
            ``(label, p1, p2, distance)`` to draw instead of computing it.
        text:
            Extra text for the label (e.g. ``"CBF"``).
        """
        q = self.robot.check_configuration(q)
        self.q = q.copy()
        self.viz.display(q)  # forward kinematics + visual (and collision) placements
        pin.updateFramePlacement(self.model, self.viz.data, self.frame_id)
        now = time.perf_counter()
        if self.trail_enabled:
            self.trail.append(self.viz.data.oMf[self.frame_id].translation.copy())
            if now - self._last_trail_send >= self.viewer.min_update_period or len(self.trail) < 3:
                self._send_trail()
                self._last_trail_send = now
        if info is not None:
            D = float(info.D)
        if self.closest_enabled or self.label_enabled:
            if closest is None and self.closest_enabled:
                label = None
                ev = getattr(info, "evaluation", None) if info is not None else None
                if ev is not None:
                    label = ev.min_label
                closest = self.viewer._closest_pair(self, q, label)
            if self.closest_enabled:
                self._draw_closest(closest)
            if self.label_enabled and now - self._last_label_send >= 0.2:
                self._draw_label(D, closest, text)
                self._last_label_send = now

    def _send_trail(self) -> None:
        pts = np.array(self.trail, dtype=np.float32).T
        if pts.shape[1] < 2:
            return
        colors = _fade(pts.shape[1], self.trail_color, self.viewer.background[1])
        self._vis("trail").set_object(
            mg.Line(mg.PointsGeometry(pts, color=colors), mg.LineBasicMaterial(vertexColors=True, linewidth=2))
        )

    def clear_trail(self) -> None:
        """Forget the trail."""
        self.trail.clear()
        self._vis("trail").delete()

    def _draw_closest(self, closest) -> None:
        v = self._vis("closest")
        if closest is None:
            v.set_property("visible", False)
            return
        _, p1, p2, _ = closest
        M, L = _segment_matrix(p1, p2)
        S = M.copy()
        S[:3, 0] *= max(L, 1e-6)
        v["line"].set_transform(S)
        T1, T2 = np.eye(4), np.eye(4)
        T1[:3, 3], T2[:3, 3] = p1, p2
        v["p1"].set_transform(T1)
        v["p2"].set_transform(T2)
        v.set_property("visible", True)

    def _draw_label(self, D, closest, text) -> None:
        lines = [text] if text else []
        if D is not None and math.isfinite(D):
            lines.append(f"D = {D:+.3f}")
        if closest is not None:
            lines.append(f"d = {closest[3]:.3f} m")
        key = tuple(lines)
        if key == self._last_label:
            return
        self._last_label = key
        # one short line per plane: meshcat's text texture is a 256-pixel square canvas and
        # shrinks the font until the line fits
        for i in range(3):
            node = self._vis(f"label/{i}")
            if i >= len(lines):
                node.delete()
                continue
            tex = _TextTexture(lines[i], font_size=44)
            node.set_object(mg.Mesh(_Plane(1.0, 1.0), mg.MeshBasicMaterial(map=tex, transparent=True, side=2)))
            node.set_transform(self.viewer._label_matrix(self.label_position - np.array([0.0, 0.0, 0.1 * i])))


# ----------------------------------------------------------------------------------------
# viewer
# ----------------------------------------------------------------------------------------
class Viewer:
    """Meshcat viewer of a robot among the obstacles of a scene.

    Parameters
    ----------
    robot:
        The :class:`~ccbf_manip.robot.Robot` (visual meshes are drawn; it is not modified).
    scene:
        The :class:`~ccbf_manip.scene.Scene` (or ``None``). Obstacles are drawn with their
        pose and colour and follow :meth:`Scene.set_pose` at each :meth:`display`.
    zmq_url:
        Attach to a running meshcat server (``"tcp://127.0.0.1:6000"``) instead of starting one.
    open:
        Open the page in the default web browser.
    collision:
        Also draw the robot's collision geometry (translucent green).
    visuals:
        Draw the visual meshes (``False`` with ``collision=True``: only the convex collision
        hulls, e.g. for a light HTML file — the panda's visual meshes weigh 10 MB).
    server:
        ``False``: no server at all, the scene is only recorded (for :meth:`save_html`).
    frame:
        Frame whose trail is drawn (default: the tool frame / deepest frame).
    color:
        Override the robot's colours (RGBA), e.g. ``(0.2, 0.4, 0.9, 1)``. Collada (``.dae``)
        meshes keep their own colours (meshcat 0.3.2 cannot recolour them; a warning says so).
    trail, trail_length:
        Draw a fading trail of the last ``trail_length`` positions of ``frame``.
    show_closest:
        Draw the closest robot–obstacle pair (a line between the witness points) and a label
        with D and the distance.
    camera:
        Camera position (world coordinates, metres); it looks at the robot base.
    prefix:
        meshcat path under which everything is drawn.
    max_rate:
        Trails are re-sent at most this often per second (robot poses are sent at every call).
    background:
        (top, bottom) RGB colours of the background gradient.
    grid:
        Show meshcat's floor grid and axes.
    quiet:
        Do not print the URL.
    """

    def __init__(
        self,
        robot,
        scene=None,
        *,
        zmq_url: str | None = None,
        open: bool = False,
        collision: bool = False,
        visuals: bool = True,
        server: bool = True,
        frame: str | None = None,
        color: Color | None = None,
        trail: bool = True,
        trail_length: int = 400,
        show_closest: bool = True,
        camera: Sequence[float] | None = (1.9, -1.5, 1.3),
        prefix: str = "ccbf",
        max_rate: float = 30.0,
        background: tuple[Color, Color] = BACKGROUND,
        grid: bool = True,
        quiet: bool = False,
    ) -> None:
        self.robot = robot
        self.scene = scene
        self.prefix = prefix
        self.background = background
        self.min_update_period = 1.0 / max_rate if max_rate and max_rate > 0 else 0.0
        self.server: MeshcatServer | None = None
        if zmq_url is None and server:
            self.server = start_server()
            zmq_url = self.server.zmq_url
            web_url = self.server.web_url
        else:
            web_url = None
        self.window = _RecordingWindow(zmq_url, web_url=web_url)
        self.vis = meshcat.Visualizer(window=self.window)
        self._closed = False
        self._field = None  # own distance field, for the closest pair when no FilterInfo is given
        self._obstacle_geoms: dict[str, tuple[Any, Any]] = {}
        self._drawn_structure = None
        self._drawn_version = None
        self.camera = np.array(camera, dtype=float) if camera is not None else None
        self.grid = bool(grid)
        self._setup_stage()
        self._sync_scene(force=True)
        self.drawings: dict[str, RobotDrawing] = {}
        self.main = self.add_robot("robot", robot=robot, color=color, collision=collision, visuals=visuals, frame=frame,
                                   trail=trail, trail_length=trail_length, closest=show_closest, label=show_closest)
        if self.url and not quiet:
            print(f"meshcat viewer: {self.url}", flush=True)
        if open and self.url:
            self.window.open()

    # ---------------------------------------------------------------------------- basics
    @property
    def url(self) -> str | None:
        """The page to open in a browser (``None`` without a server)."""
        return self.window.web_url

    @property
    def zmq_url(self) -> str | None:
        """The server's ZMQ address (to attach more clients), ``None`` without a server."""
        return self.window.zmq_url

    @property
    def connected(self) -> bool:
        """True while commands reach a server."""
        return self.window.connected

    def close(self) -> None:
        """Stop the server this viewer started (a server it attached to keeps running)."""
        if self._closed:
            return
        self._closed = True
        if self.window.socket is not None:
            self.window.socket.close(linger=0)
            self.window.socket = None
        if self.server is not None:
            self.server.stop()

    def __enter__(self) -> "Viewer":
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def browsers(self) -> int | None:
        """How many browsers have the page open (``None`` if unknown: no server, or a server
        this viewer attached to)."""
        return self.window.clients() if self.server is not None else None

    def wait(self, timeout: float | None = None) -> bool:
        """Wait until a browser has the page open; True if one has (False on timeout).

        With a server started by this viewer the wait polls and can time out; with an attached
        server it is meshcat's blocking ``wait`` (``timeout`` must be None).
        """
        if self.server is None:
            if self.window.socket is None:
                return False
            if timeout is not None:
                raise ValueError("wait(timeout=...) needs a server started by this Viewer")
            self.window.wait()
            return True
        deadline = None if timeout is None else time.monotonic() + timeout
        while True:
            n = self.browsers()
            if n:
                return True
            if n is None or (deadline is not None and time.monotonic() >= deadline):
                return False
            time.sleep(0.2)

    def _setup_stage(self) -> None:
        bg = self.vis["/Background"]
        bg.set_property("top_color", list(self.background[0]))
        bg.set_property("bottom_color", list(self.background[1]))
        if not self.grid:
            self.vis["/Grid"].set_property("visible", False)
            self.vis["/Axes"].set_property("visible", False)
        if self.camera is not None:
            self.set_camera(self.camera)

    def set_camera(self, position: Sequence[float]) -> None:
        """Place the camera at ``position`` (world coordinates, z up); it orbits the origin."""
        x, y, z = (float(v) for v in position)
        self.camera = np.array([x, y, z])
        # meshcat's camera node is in three.js coordinates (y up): (x, y, z)_world -> (x, z, -y).
        self.vis["/Cameras/default/rotated/<object>"].set_property("position", [x, z, -y])

    def _label_matrix(self, position: np.ndarray) -> np.ndarray:
        """A plane at ``position`` facing the camera (horizontal direction), upright."""
        cam = self.camera if self.camera is not None else np.array([3.0, 0.0, 1.0])
        d = cam - position
        d[2] = 0.0
        n = d / np.linalg.norm(d) if np.linalg.norm(d) > 1e-9 else np.array([1.0, 0, 0])
        up = np.array([0.0, 0.0, 1.0])
        right = np.cross(up, n)
        M = np.eye(4)
        M[:3, :3] = np.column_stack([right, up, n]) * 0.6
        M[:3, 3] = position
        return M

    # ---------------------------------------------------------------------------- robots
    def add_robot(self, name: str, *, robot=None, color: Color | None = None, **kwargs) -> RobotDrawing:
        """Draw another robot (e.g. the CBF run next to the CCBF run, or a goal ghost).

        Keyword arguments are those of :class:`RobotDrawing` (``collision``, ``frame``,
        ``trail``, ``trail_length``, ``trail_color``, ``closest``, ``label``, ``label_position``).
        """
        if name in self.drawings:
            raise ValueError(f"a robot named '{name}' is already drawn")
        d = RobotDrawing(self, robot if robot is not None else self.robot, name, color=color, **kwargs)
        self.drawings[name] = d
        return d

    def show_goal(self, q_goal: np.ndarray, *, color: Color = (0.15, 0.75, 0.35, 0.35)) -> RobotDrawing:
        """Draw a translucent ghost of the robot at the goal configuration."""
        if "goal" not in self.drawings:
            # the convex collision hulls: light (no second copy of the visual meshes in HTML files)
            self.add_robot("goal", trail=False, closest=False, label=False,
                           visuals=False, collision=True, collision_color=color)
        g = self.drawings["goal"]
        g.display(q_goal)
        return g

    # ---------------------------------------------------------------------------- obstacles
    def _sync_scene(self, *, force: bool = False) -> None:
        scene = self.scene
        if scene is None:
            return
        if force or scene.structure_version != self._drawn_structure:
            self.vis[f"{self.prefix}/obstacles"].delete()
            self._obstacle_geoms = {}
            for obs in scene:
                geom, intrinsic = _obstacle_geometry(obs)
                node = self.vis[f"{self.prefix}/obstacles/{obs.name}"]
                node["shape"].set_object(geom, _material(obs.color or DEFAULT_OBSTACLE_COLOR))
                node["shape"].set_transform(intrinsic)
                node.set_transform(obs.pose.homogeneous)
        elif scene.version != self._drawn_version:
            for name in scene.changed_since(self._drawn_version):
                self.vis[f"{self.prefix}/obstacles/{name}"].set_transform(scene[name].pose.homogeneous)
        self._drawn_structure = scene.structure_version
        self._drawn_version = scene.version

    def _obstacle_geometry(self, name: str):
        if name not in self._obstacle_geoms:
            self._obstacle_geoms[name] = self.scene[name].geometry()
        return self._obstacle_geoms[name]

    # ---------------------------------------------------------------------------- closest pair
    def _closest_pair(self, drawing: RobotDrawing, q: np.ndarray, label: str | None):
        """(label, p1, p2, distance) of the closest geometric pair at q, or None."""
        scene = self.scene
        if label is None:
            if scene is None or len(scene) == 0:
                return None
            if self._field is None or self._field.robot is not drawing.robot:
                from .distance import DistanceField

                self._field = DistanceField(drawing.robot, scene, joint_limits=False, self_collision=False)
            try:
                ev = self._field.evaluate(q, full_jacobian=False)
            except Exception:
                return None
            label = ev.min_label
            if label is None:
                return None
        try:
            a, b = label.split(" | ", 1)
        except ValueError:
            return None
        model, data = drawing.model, drawing.viz.data
        pin.updateGeometryPlacements(model, data, drawing.cmodel, drawing.cdata)
        ids = drawing._geom_ids

        def resolve(name):
            if name in ids:
                i = ids[name]
                M = drawing.cdata.oMg[i]
                return drawing.cmodel.geometryObjects[i].geometry, coal.Transform3s(M.rotation, M.translation)
            if scene is not None and name in scene:
                return self._obstacle_geometry(name), scene[name].transform()
            return None

        ga, gb = resolve(a), resolve(b)
        if ga is None or gb is None:
            return None
        res = drawing._res
        res.clear()
        d = coal.distance(ga[0], ga[1], gb[0], gb[1], drawing._req, res)
        return label, np.array(res.getNearestPoint1()), np.array(res.getNearestPoint2()), float(d)

    # ---------------------------------------------------------------------------- streaming
    def display(self, q: np.ndarray, info: Any = None, **kwargs) -> None:
        """Show the (primary) robot at q; see :meth:`RobotDrawing.display`.

        Also moves the obstacles whose pose changed since the previous call.
        """
        self._sync_scene()
        self.main.display(q, info, **kwargs)

    def callback(self, k: int, t: float, q: np.ndarray, u: np.ndarray, info: Any) -> None:
        """A :func:`~ccbf_manip.simulate.simulate` callback: ``simulate(..., callback=viewer.callback)``."""
        self.display(q, info)

    def play(
        self,
        trajectory,
        *,
        speed: float = 1.0,
        fps: float = 30.0,
        drawing: str | RobotDrawing | None = None,
        others: Mapping[str, Any] | None = None,
        progress: bool = False,
    ) -> None:
        """Play a trajectory back in (scaled) real time: ``speed=2`` is twice as fast.

        Frames are sampled at ``fps`` of wall time. ``others`` maps names of drawings added with
        :meth:`add_robot` to their own trajectories, played in sync.
        """
        if not speed > 0:
            raise ValueError(f"speed must be > 0, got {speed}")
        main = self._drawing(drawing)
        tracks = [(main, trajectory)] + [(self._drawing(n), tr) for n, tr in (others or {}).items()]
        t_end = max(float(tr.t[-1]) for _, tr in tracks)
        for d, _ in tracks:
            d.trail.clear()
        frames = max(2, int(math.ceil(t_end / speed * fps)) + 1)
        bar = None
        if progress:
            from tqdm import tqdm

            bar = tqdm(total=frames, desc="replay", unit="frame", leave=False, disable=None)
        start = time.perf_counter()
        for i in range(frames):
            t = min(t_end, i * speed / fps)
            self._sync_scene()
            for d, tr in tracks:
                k = min(int(np.searchsorted(tr.t, t, side="right")) - 1, len(tr.t) - 1)
                k = max(k, 0)
                self._apply_obstacles(tr, k)
                d.display(tr.q[k], D=float(tr.D[k]) if len(tr.D) else None, text=tr.meta.get("label"))
            if bar is not None:
                bar.update(1)
            delay = start + (i + 1) / fps - time.perf_counter()
            if delay > 0:
                time.sleep(delay)
        if bar is not None:
            bar.close()

    def _drawing(self, drawing) -> RobotDrawing:
        if drawing is None:
            return self.main
        if isinstance(drawing, RobotDrawing):
            return drawing
        return self.drawings[drawing]

    def _apply_obstacles(self, trajectory, k: int) -> None:
        poses = trajectory.meta.get("obstacle_poses") if getattr(trajectory, "meta", None) else None
        if poses and self.scene is not None:
            for name, M in poses[min(k, len(poses) - 1)].items():
                if name in self.scene:
                    self.scene.set_pose(name, np.asarray(M))
            self._sync_scene()

    # ---------------------------------------------------------------------------- animation / HTML
    def animation(
        self,
        trajectory,
        *,
        fps: float = 30.0,
        speed: float = 1.0,
        drawing: str | RobotDrawing | None = None,
        others: Mapping[str, Any] | None = None,
    ) -> Animation:
        """A meshcat :class:`~meshcat.animation.Animation` of trajectories (robot poses, obstacle
        poses recorded in ``trajectory.meta["obstacle_poses"]``, the closest pair, a marker on
        the trail frame). Trails are drawn whole, as static lines.
        """
        if not speed > 0:
            raise ValueError(f"speed must be > 0, got {speed}")
        anim = Animation(default_framerate=int(round(fps)))
        main = self._drawing(drawing)
        tracks = [(main, trajectory)] + [(self._drawing(n), tr) for n, tr in (others or {}).items()]
        t_end = max(float(tr.t[-1]) for _, tr in tracks)
        frames = max(2, int(math.ceil(t_end / speed * fps)) + 1)
        scene_backup = {o.name: o.pose.copy() for o in self.scene} if self.scene is not None else {}
        try:
            for d, tr in tracks:
                self._animate_drawing(anim, d, tr, frames, fps, speed, t_end)
        finally:
            if self.scene is not None:
                for name, M in scene_backup.items():
                    if name in self.scene:
                        self.scene.set_pose(name, M)
        return anim

    def _animate_drawing(self, anim: Animation, d: RobotDrawing, tr, frames: int, fps: float, speed: float, t_end: float) -> None:
        nodes = d.visual_nodes()
        model, data = d.model, d.viz.data
        geo = {pin.GeometryType.VISUAL: (d.viz.visual_model, d.viz.visual_data),
               pin.GeometryType.COLLISION: (d.viz.collision_model, d.viz.collision_data)}
        kinds = sorted({k for _, _, k in nodes}, key=int)
        poses = tr.meta.get("obstacle_poses") if getattr(tr, "meta", None) else None
        path = []
        for i in range(frames):
            t = min(t_end, i * speed / fps)
            k = max(min(int(np.searchsorted(tr.t, t, side="right")) - 1, len(tr.t) - 1), 0)
            q = tr.q[k]
            pin.forwardKinematics(model, data, q)
            for kind in kinds:
                pin.updateGeometryPlacements(model, data, *geo[kind])
            pin.updateFramePlacement(model, data, d.frame_id)
            p = data.oMf[d.frame_id].translation.copy()
            path.append(p)
            with anim.at_frame(self.vis, i) as f:
                for node, go, kind in nodes:
                    gm, gd = geo[kind]
                    f[node].set_transform(gd.oMg[gm.getGeometryId(go.name)].homogeneous)
                    if np.any(np.asarray(go.meshScale) != 1.0):
                        f[node].set_property("scale", "vector3", [float(s) for s in go.meshScale])
                if poses and self.scene is not None:
                    for name, M in poses[min(k, len(poses) - 1)].items():
                        if name in self.scene:
                            f[f"{self.prefix}/obstacles/{name}"].set_transform(np.asarray(M))
                            self.scene.set_pose(name, np.asarray(M))
                marker = np.eye(4)
                marker[:3, 3] = p
                f[f"{d.root}_marks/marker"].set_transform(marker)
                if d.closest_enabled:
                    c = self._closest_pair(d, q, None)
                    if c is not None:
                        M, L = _segment_matrix(c[1], c[2])
                        f[f"{d.root}_marks/closest/line"].set_transform(M)
                        f[f"{d.root}_marks/closest/line"].set_property("scale", "vector3", [max(L, 1e-6), 1.0, 1.0])
                        T1, T2 = np.eye(4), np.eye(4)
                        T1[:3, 3], T2[:3, 3] = c[1], c[2]
                        f[f"{d.root}_marks/closest/p1"].set_transform(T1)
                        f[f"{d.root}_marks/closest/p2"].set_transform(T2)
        # static objects of the animation: the whole trail and a marker on the trail frame
        if d.trail_enabled and len(path) >= 2:
            pts = np.array(path, dtype=np.float32).T
            d._vis("trail").set_object(
                mg.Line(mg.PointsGeometry(pts, color=_fade(pts.shape[1], d.trail_color, self.background[1], gamma=0.7)),
                        mg.LineBasicMaterial(vertexColors=True, linewidth=2)))
        d._vis("marker").set_object(mg.Sphere(0.015), _material(d.trail_color + (1.0,)))
        if d.closest_enabled:
            d._vis("closest").set_property("visible", True)
        d._vis("label").delete()

    def static_html(
        self,
        trajectory=None,
        *,
        fps: float = 30.0,
        speed: float = 1.0,
        others: Mapping[str, Any] | None = None,
        title: str | None = None,
        overlay: str | None = None,
        loop: bool = True,
    ) -> str:
        """The current scene (and, if given, an animation of ``trajectory``) as one HTML page."""
        extra: list[bytes] = []
        if trajectory is not None:
            anim = self.animation(trajectory, fps=fps, speed=speed, others=others)
            cmd = SetAnimation(anim, play=True, repetitions=100000 if loop else 1).lower()
            extra.append(umsgpack.packb(cmd))
        if overlay is None and trajectory is not None:
            overlay = _overlay_text(trajectory, others)
        return self.window.static_html(extra=extra, title=title or f"ccbf_manip: {self.robot.name}",
                                       overlay=_html.escape(overlay or ""))

    def save_html(self, path: str | os.PathLike, trajectory=None, **kwargs) -> Path:
        """Write :meth:`static_html` to ``path`` (a self-contained file; open it offline)."""
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(self.static_html(trajectory, **kwargs), encoding="utf-8")
        return path


def _overlay_text(trajectory, others=None) -> str:
    rows = [(trajectory.meta.get("label", "run"), trajectory)]
    rows += [(tr.meta.get("label", name), tr) for name, tr in (others or {}).items()]
    lines = []
    for name, tr in rows:
        s = tr.summary()
        tg = f"{s['time_to_goal']:.2f} s" if s["time_to_goal"] is not None else "—"
        lines.append(f"{name}: {s['status']}, time to goal {tg}, min D {s['min_D']:.3f}, min distance {s['min_distance']:.3f} m")
    return "\n".join(lines)
