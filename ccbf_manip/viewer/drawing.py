"""Drawing in meshcat: colours, materials, obstacle geometry, and one robot (:class:`RobotDrawing`)."""

from __future__ import annotations

import math
import time
import warnings
from collections import deque
from collections.abc import Callable, Sequence
from typing import Any, Protocol

import coal
import meshcat.geometry as mg
import numpy as np
import pinocchio as pin

__all__ = [
    "BACKGROUND",
    "CLOSEST_COLOR",
    "DEFAULT_OBSTACLE_COLOR",
    "TRAIL_COLOR",
    "Color",
    "RobotDrawing",
    "ViewerHost",
    "obstacle_geometry",
    "witness_pair",
]

Color = Sequence[float]


class ViewerHost(Protocol):
    """What a :class:`RobotDrawing` uses of the viewer that owns it (:class:`~ccbf_manip.viewer.Viewer`).

    A protocol, so that this module does not import the viewer that imports it.
    """

    vis: Any
    scene: Any
    prefix: str
    background: Any  # a colour, or (top, bottom) colours of a gradient
    min_update_period: float

    def _closest_pair(
        self, drawing: RobotDrawing, q: np.ndarray, label: str | None
    ) -> tuple[str, np.ndarray, np.ndarray, float] | None: ...

    def _label_matrix(self, position: np.ndarray) -> np.ndarray: ...


#: Colours (RGBA in [0, 1]).
DEFAULT_OBSTACLE_COLOR = (0.85, 0.33, 0.25, 0.85)
TRAIL_COLOR = (0.10, 0.45, 0.95)
CLOSEST_COLOR = (0.95, 0.10, 0.45)
BACKGROUND = ((1.0, 1.0, 1.0), (0.80, 0.82, 0.86))  # top, bottom


# ----------------------------------------------------------------------------------------
# meshcat geometry helpers
# ----------------------------------------------------------------------------------------
class _TextTexture(mg.Texture):
    """meshcat's ``_text`` canvas texture (supported by the bundled JavaScript)."""

    def __init__(self, text: str, font_size: int = 48, font_face: str = "sans-serif") -> None:
        super().__init__()
        self.text, self.font_size, self.font_face = text, font_size, font_face

    def lower(self, object_data):
        return {
            "uuid": self.uuid,
            "type": "_text",
            "text": self.text,
            "font_size": self.font_size,
            "font_face": self.font_face,
        }


class _Plane(mg.Geometry):
    def __init__(self, width: float, height: float) -> None:
        super().__init__()
        self.width, self.height = width, height

    def lower(self, object_data):
        return {
            "uuid": self.uuid,
            "type": "PlaneGeometry",
            "width": self.width,
            "height": self.height,
            "widthSegments": 1,
            "heightSegments": 1,
        }


def _rgb_int(c: Color) -> int:
    r, g, b = (round(255 * min(max(float(v), 0.0), 1.0)) for v in c[:3])
    return (r << 16) + (g << 8) + b


def _material(color: Color, *, kind=mg.MeshPhongMaterial, **kw) -> mg.Material:
    alpha = float(color[3]) if len(color) > 3 else 1.0
    return kind(color=_rgb_int(color), opacity=alpha, transparent=alpha < 1.0, **kw)


_Y_TO_Z = np.array([[1.0, 0, 0, 0], [0, 0, -1.0, 0], [0, 1.0, 0, 0], [0, 0, 0, 1.0]])  # three.js y-axis -> z


def _capsule(radius: float, length: float) -> mg.Geometry:
    from pinocchio.visualize.meshcat_visualizer import createCapsule

    return createCapsule(length, radius)


#: meshcat geometry of each :class:`~ccbf_manip.scene.geometry.DrawingSpec` primitive, and the
#: fixed transform obstacle frame <- geometry (three.js cylinders run along y, coal's along z).
_PRIMITIVES: dict[str, Callable[..., tuple[mg.Geometry, np.ndarray]]] = {
    "sphere": lambda radius: (mg.Sphere(radius), np.eye(4)),
    "box": lambda size, rounding=0.0: (mg.Box(list(size)), np.eye(4)),
    "cylinder": lambda radius, length: (mg.Cylinder(length, radius), _Y_TO_Z),
    "capsule": lambda radius, length: (_capsule(radius, length), np.eye(4)),
    "mesh": lambda vertices, faces: (mg.TriangularMeshGeometry(vertices, faces), np.eye(4)),
    "points": lambda points, size: (_points(points, size), np.eye(4)),
}

#: colour of point clouds drawn without one of their own
POINTS_COLOR = (0.15, 0.55, 0.95, 1.0)


def _points(points: np.ndarray, size: float) -> mg.Points:
    """A meshcat point cloud (an object with its own material: set it without another)."""
    pts = np.asarray(points, dtype=np.float32).reshape(-1, 3)
    if not pts.shape[0]:  # meshcat needs a vertex
        pts = np.zeros((1, 3), dtype=np.float32)
    return mg.Points(mg.PointsGeometry(pts.T), mg.PointsMaterial(size=float(size), color=_rgb_int(POINTS_COLOR)))


def obstacle_geometry(obs: Any) -> tuple[mg.Geometry, np.ndarray]:
    """Meshcat geometry of an obstacle, from its :meth:`~ccbf_manip.scene.Obstacle.drawing`.

    Returned with the fixed transform obstacle frame <- geometry.

    A primitive this viewer does not know is drawn as the convex hull of the obstacle's
    surface points (the default :meth:`~ccbf_manip.scene.Obstacle.drawing`).
    """
    spec = obs.drawing()
    build = _PRIMITIVES.get(spec.primitive)
    if build is None:  # the hull of its surface points, as every Obstacle offers by default
        from ..scene.shapes import Obstacle

        spec = Obstacle.drawing(obs)
        build = _PRIMITIVES[spec.primitive]
    return build(**spec.params)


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
        viewer: ViewerHost,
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
                warnings.warn(
                    f"{dae} Collada (.dae) visual meshes of '{robot.name}' keep their own colours "
                    "(meshcat 0.3.2 cannot recolour them); for a uniform colour use "
                    "visuals=False, collision=True, collision_color=...",
                    UserWarning,
                    stacklevel=3,
                )
        self.model = robot.model
        self.data = robot.model.createData()
        self.cmodel = robot.collision_model
        self.cdata = pin.GeometryData(self.cmodel)
        # Only what is shown is loaded (hidden meshes would still be sent and saved in HTML files).
        # (Pinocchio's visualizer needs geometry models, so hidden ones are empty ones.)
        self.viz = MeshcatVisualizer(
            robot.model,
            robot.collision_model if collision else pin.GeometryModel(),
            vmodel if visuals else pin.GeometryModel(),
        )
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # "get_image" capability notice of meshcat 0.3.x
            self.viz.initViewer(viewer=viewer.vis)
            self.viz.loadViewerModel(
                rootNodeName=self.root, visual_color=None, collision_color=tuple(collision_color) if collision else None
            )
        self.viz.displayCollisions(bool(collision))
        self.viz.displayVisuals(bool(visuals))
        self.frame = frame if frame is not None else _default_frame(robot)
        if not self.model.existFrame(self.frame):
            raise ValueError(f"frame '{self.frame}' is not a frame of robot '{robot.name}'")
        self.frame_id = self.model.getFrameId(self.frame)
        self.trail_enabled = bool(trail)
        self.trail: deque[np.ndarray] = deque(maxlen=int(trail_length))
        self.trail_color = tuple(trail_color)
        self.closest_enabled = bool(closest)
        self.label_enabled = bool(label)
        self.label_position = np.array(label_position if label_position is not None else (0.0, 0.0, 1.05))
        self._last_trail_send = 0.0
        self._last_label: tuple[str, ...] | None = None
        self._last_label_send = 0.0
        self.q = None
        self._geom_ids = {go.name: i for i, go in enumerate(self.cmodel.geometryObjects)}
        self._req = coal.DistanceRequest()
        self._res = coal.DistanceResult()
        if self.closest_enabled:
            v = viewer.vis[self.root + "_marks"]
            line = mg.Line(
                mg.PointsGeometry(np.array([[0, 1.0], [0, 0], [0, 0]], dtype=np.float32)),
                mg.LineBasicMaterial(color=_rgb_int(CLOSEST_COLOR), linewidth=3),
            )
            v["closest/line"].set_object(line)
            for end in ("p1", "p2"):
                v[f"closest/{end}"].set_object(mg.Sphere(0.012), _material(CLOSEST_COLOR))
            v["closest"].set_property("visible", False)

    # ---------------------------------------------------------------------------- drawing
    def _vis(self, sub: str):
        return self.viewer.vis[f"{self.root}_marks/{sub}"]

    def visual_nodes(self) -> list[tuple[str, pin.GeometryObject, pin.GeometryType]]:
        """(meshcat path, geometry object, geometry type) of every drawn geometry."""
        out: list[tuple[str, pin.GeometryObject, pin.GeometryType]] = []
        for kind, gm in (
            (pin.GeometryType.VISUAL, self.viz.visual_model if self.viz.display_visuals else None),
            (pin.GeometryType.COLLISION, self.viz.collision_model if self.viz.display_collisions else None),
        ):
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

        Args:
            q:
                Configuration (size nq).
            info:
                The :class:`~ccbf_manip.control.info.FilterInfo` of this step (optional): D and the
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
                    closest = evaluation_pair(ev)
                if closest is None:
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
# the closest pair's witness points
# ----------------------------------------------------------------------------------------
def evaluation_pair(ev: Any) -> tuple[str, np.ndarray, np.ndarray, float] | None:
    """(label, p1, p2, distance) of the closest pair from an evaluation's witness points.

    The points are the :class:`~ccbf_manip.field.Evaluation`'s own; None when it has none for
    that pair (then :func:`witness_pair` re-runs the query).
    """
    label, witnesses = ev.min_label, getattr(ev, "witnesses", None)
    if label is None or witnesses is None or label not in ev.labels:
        return None
    p1, p2 = witnesses[ev.labels.index(label)]
    if not (np.all(np.isfinite(p1)) and np.all(np.isfinite(p2))):
        return None
    return label, p1.copy(), p2.copy(), float(ev.min_distance)


def witness_pair(
    drawing: RobotDrawing, label: str, scene: Any, obstacle_geometry: Callable[[str], Any]
) -> tuple[str, np.ndarray, np.ndarray, float] | None:
    """(label, p1, p2, distance) of the geometry pair ``"a | b"`` at the drawing's current pose, or None.

    The one place where the viewer re-runs a Coal distance query (world witness points p1 on
    ``a``, p2 on ``b``); it reads the placements of the last ``drawing.viz.display(q)``. To be
    used when no :class:`~ccbf_manip.field.Evaluation` with witness points is at hand (replay
    of a recorded trajectory, self pairs of a user term). ``obstacle_geometry(name)`` returns the (cached) Coal geometry of an obstacle.
    """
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
            return obstacle_geometry(name), scene[name].transform()
        return None

    ga, gb = resolve(a), resolve(b)
    if ga is None or gb is None:
        return None
    res = drawing._res
    res.clear()
    d = coal.distance(ga[0], ga[1], gb[0], gb[1], drawing._req, res)
    return label, np.array(res.getNearestPoint1()), np.array(res.getNearestPoint2()), float(d)
