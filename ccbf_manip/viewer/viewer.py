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
only** (see :mod:`ccbf_manip.viewer.server`). The server stops when the viewer is closed
(``close()``, ``with Viewer(...)``, or at interpreter exit). Pass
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

import html as _html
import math
import os
import time
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import meshcat
import numpy as np
import umsgpack
from meshcat.animation import Animation
from meshcat.commands import SetAnimation

from .drawing import (
    BACKGROUND,
    DEFAULT_OBSTACLE_COLOR,
    Color,
    RobotDrawing,
    _material,
    obstacle_geometry,
    witness_pair,
)
from .html import animate_drawing, overlay_text
from .recording import RecordingWindow
from .server import MeshcatServer, start_server

__all__ = ["Viewer"]


class Viewer:
    """Meshcat viewer of a robot among the obstacles of a scene.

    Args:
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
        self.window = RecordingWindow(zmq_url, web_url=web_url)
        self.vis = meshcat.Visualizer(window=self.window)
        self._closed = False
        self._field: Any = None  # own distance field, for the closest pair when no FilterInfo is given
        self._obstacle_geoms: dict[str, tuple[Any, Any]] = {}
        self._drawn_structure = None
        self._drawn_version = None
        self._cloud_revisions: dict[str, int] = {}
        self.camera = np.array(camera, dtype=float) if camera is not None else None
        self.grid = bool(grid)
        self._setup_stage()
        self._sync_scene(force=True)
        self.drawings: dict[str, RobotDrawing] = {}
        self.main = self.add_robot(
            "robot",
            robot=robot,
            color=color,
            collision=collision,
            visuals=visuals,
            frame=frame,
            trail=trail,
            trail_length=trail_length,
            closest=show_closest,
            label=show_closest,
        )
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

    def __enter__(self) -> Viewer:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def browsers(self) -> int | None:
        """How many browsers have the page open.

        ``None`` if unknown: no server, or a server this viewer attached to.
        """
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

    def set_camera(self, position: Sequence[float] | np.ndarray) -> None:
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
            self.add_robot(
                "goal", trail=False, closest=False, label=False, visuals=False, collision=True, collision_color=color
            )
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
            self._cloud_revisions = {}
            for obs in scene:
                self._draw_obstacle(obs)
                node = self.vis[f"{self.prefix}/obstacles/{obs.name}"]
                node.set_transform(obs.pose.homogeneous)
        elif scene.version != self._drawn_version:
            for name in scene.changed_since(self._drawn_version):
                self.vis[f"{self.prefix}/obstacles/{name}"].set_transform(scene[name].pose.homogeneous)
            for obs in scene:  # point clouds with new points (Scene.set_points)
                if obs.kind == "points" and self._cloud_revisions.get(obs.name) != getattr(obs, "revision", 0):
                    self._draw_obstacle(obs)
        self._drawn_structure = scene.structure_version
        self._drawn_version = scene.version

    def _draw_obstacle(self, obs: Any) -> None:
        geom, intrinsic = obstacle_geometry(obs)
        node = self.vis[f"{self.prefix}/obstacles/{obs.name}"]
        if obs.kind == "points":  # a meshcat point cloud carries its own material
            node["shape"].set_object(geom)
            self._cloud_revisions[obs.name] = getattr(obs, "revision", 0)
        else:
            node["shape"].set_object(geom, _material(obs.color or DEFAULT_OBSTACLE_COLOR))
        node["shape"].set_transform(intrinsic)

    def _obstacle_geometry(self, name: str):
        obs = self.scene[name]
        key = (name, getattr(obs, "revision", 0))  # a point cloud's geometry follows its points
        if self._obstacle_geoms.get(name, (None,))[0] != key:
            self._obstacle_geoms[name] = (key, obs.geometry())
        return self._obstacle_geoms[name][1]

    # ---------------------------------------------------------------------------- closest pair
    def _closest_pair(self, drawing: RobotDrawing, q: np.ndarray, label: str | None):
        """(label, p1, p2, distance) of the closest geometric pair at q, or None.

        ``label`` (``"a | b"``, e.g. ``info.evaluation.min_label``) names the pair; without it the
        viewer's own distance field (no joint limits, no self-collision) picks the closest one.
        """
        scene = self.scene
        if label is None:
            if scene is None or len(scene) == 0:
                return None
            if self._field is None or self._field.robot is not drawing.robot:
                from ..field import DistanceField

                self._field = DistanceField(drawing.robot, scene, joint_limits=False, self_collision=False)
            try:
                ev = self._field.evaluate(q, full_jacobian=False)
            except Exception:
                return None
            label = ev.min_label
            if label is None:
                return None
        return witness_pair(drawing, label, scene, self._obstacle_geometry)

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
        frames = max(2, math.ceil(t_end / speed * fps) + 1)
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
        """A meshcat :class:`~meshcat.animation.Animation` of trajectories.

        Robot poses, obstacle poses recorded in ``trajectory.meta["obstacle_poses"]``, the closest
        pair, a marker on the trail frame. Trails are drawn whole, as static lines.
        """
        if not speed > 0:
            raise ValueError(f"speed must be > 0, got {speed}")
        anim = Animation(default_framerate=round(fps))
        main = self._drawing(drawing)
        tracks = [(main, trajectory)] + [(self._drawing(n), tr) for n, tr in (others or {}).items()]
        t_end = max(float(tr.t[-1]) for _, tr in tracks)
        frames = max(2, math.ceil(t_end / speed * fps) + 1)
        scene_backup = {o.name: o.pose.copy() for o in self.scene} if self.scene is not None else {}
        try:
            for d, tr in tracks:
                animate_drawing(self, anim, d, tr, frames=frames, fps=fps, speed=speed, t_end=t_end)
        finally:
            if self.scene is not None:
                for name, M in scene_backup.items():
                    if name in self.scene:
                        self.scene.set_pose(name, M)
        return anim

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
            overlay = overlay_text(trajectory, others)
        return self.window.static_html(
            extra=extra, title=title or f"ccbf_manip: {self.robot.name}", overlay=_html.escape(overlay or "")
        )

    def save_html(self, path: str | os.PathLike, trajectory=None, **kwargs) -> Path:
        """Write :meth:`static_html` to ``path`` (a self-contained file; open it offline)."""
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(self.static_html(trajectory, **kwargs), encoding="utf-8")
        return path
