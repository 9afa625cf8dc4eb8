r"""MoveIt planning scenes and motion-plan requests (YAML or dicts) with line-numbered errors.

:func:`load_moveit_scene` reads a ``moveit_msgs/PlanningScene`` as MoveIt and MotionBenchMaker
write it (YAML, or the same structure as a dict): ``world.collision_objects``, each with an
``id``, an optional object ``pose`` and ``header.frame_id``, ``primitives`` (``type`` box /
sphere / cylinder / cone, by name or by the message's number 1–4, and ``dimensions``) with
``primitive_poses``, and ``meshes`` (``vertices``, ``triangles``) with ``mesh_poses``.
``fixed_frame_transforms`` place frames named by ``child_frame_id`` in the planning frame.

Poses compose as ``world ← frame ← object ← primitive``: the world pose of a primitive is
``T_frame · pose · primitive_pose`` (MoveIt's own convention; the other order puts the
MotionBenchMaker goals inside the cans). ``position`` is ``[x, y, z]`` or ``{x, y, z}``,
``orientation`` a quaternion ``[x, y, z, w]`` or ``{x, y, z, w}`` (normalised; a zero
quaternion is an error, not the identity).

Shapes: box ``[x, y, z]`` (full sides) → :class:`~ccbf_manip.scene.Box`, sphere ``[r]`` →
:class:`~ccbf_manip.scene.Sphere`, cylinder and cone ``[height, radius]`` →
:class:`~ccbf_manip.scene.Cylinder` / :class:`~ccbf_manip.scene.Cone`, meshes →
:class:`~ccbf_manip.scene.ConvexMesh` (the convex hull of the mesh's vertices, what the filter
uses for every mesh). An object with one shape keeps its ``id`` as the obstacle name; an
object with several gives ``id/0``, ``id/1``, … in file order (primitives, then meshes).

Fields that do not change the geometry (``robot_state``, ``allowed_collision_matrix``,
``name``, colours, ``subframe_*``, ``type``, ``workspace_parameters`` …) are ignored. Fields
with geometry this importer cannot represent raise an error naming them: ``planes``, a
non-empty ``octomap``, ``attached_collision_objects`` of the robot state, an ``operation``
other than ADD, an unknown ``header.frame_id``.

:func:`load_motion_request` reads a ``moveit_msgs/MotionPlanRequest``:
``start_state.joint_state`` (``name``, ``position``) and
``goal_constraints[0].joint_constraints`` (``joint_name``, ``position``) → a
:class:`MotionRequest` with ``q_start`` and ``q_goal`` for a given robot. Joints are matched
by name; model joints the start state does not name keep the robot's ``q0`` value, joints the
goal does not name keep their start value (MotionBenchMaker's gripper joints). The start state
may name joints the model holds fixed (fixed in the URDF or locked): they are skipped. Goal
joints that are not coordinates of the model, and start-state names that are no joint of the
robot, are listed in the error.

Errors are :class:`~ccbf_manip.exceptions.SceneFormatError` with the file and the 1-based
line of the offending value (PyYAML's node marks), e.g.
``scene0001.yaml, line 42: world.collision_objects[3].primitives[0]: box needs 3 dimensions``.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin

from ..exceptions import SceneFormatError
from ..scene import Box, Cone, ConvexMesh, Cylinder, Scene, Sphere
from ..scene.shapes import Obstacle

__all__ = ["MotionRequest", "load_motion_request", "load_moveit_scene", "read_yaml"]

Key = tuple[Any, ...]

#: shape_msgs/SolidPrimitive type numbers.
_PRIMITIVE_NUMBERS = {1: "box", 2: "sphere", 3: "cylinder", 4: "cone"}
_DIMENSIONS = {"box": 3, "sphere": 1, "cylinder": 2, "cone": 2}


class _Doc:
    """A parsed document: the data plus the line of every value (by its key path)."""

    def __init__(self, data: Any, lines: dict[Key, int], name: str, path: Path | None) -> None:
        self.data, self.lines, self.name, self.path = data, lines, name, path

    def line(self, key: Key) -> int | None:
        """Line of the value at ``key``, else of its nearest known parent."""
        k = tuple(key)
        while k:
            if k in self.lines:
                return self.lines[k]
            k = k[:-1]
        return self.lines.get((), None)

    def error(self, key: Key, message: str) -> SceneFormatError:
        line = self.line(key) if self.path is not None else None
        where = f"{self.name}, line {line}" if line is not None else self.name
        label = _label(key)
        return SceneFormatError(
            f"{where}: {label + ': ' if label else ''}{message}", path=self.path, line=line, key=label or None
        )


def _label(key: Key) -> str:
    out = ""
    for part in key:
        out += f"[{part}]" if isinstance(part, int) else (f".{part}" if out else str(part))
    return out


def read_yaml(source: str | Path) -> tuple[Any, dict[Key, int], Path]:
    """Parse a YAML file: (data, line of every value by key path, path). Syntax errors name the line."""
    import yaml

    path = Path(source)
    if not path.is_file():
        raise FileNotFoundError(f"file not found: {path}")
    text = path.read_text(encoding="utf-8")
    try:
        node = yaml.compose(text, Loader=yaml.SafeLoader)
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        line = mark.line + 1 if mark is not None else None
        where = f"{path}, line {line}" if line is not None else str(path)
        problem = getattr(exc, "problem", None) or str(exc)
        raise SceneFormatError(f"{where}: invalid YAML: {problem}", path=path, line=line) from None
    lines: dict[Key, int] = {}
    constructor = yaml.SafeLoader("")
    data = _build(node, (), lines, constructor) if node is not None else None
    return data, lines, path


def _build(node: Any, key: Key, lines: dict[Key, int], constructor: Any) -> Any:
    import yaml

    lines[key] = node.start_mark.line + 1
    if isinstance(node, yaml.MappingNode):
        out: dict[Any, Any] = {}
        for k_node, v_node in node.value:
            k = constructor.construct_object(k_node, deep=True)
            if isinstance(k, list):
                k = tuple(k)
            out[k] = _build(v_node, (*key, k), lines, constructor)
            lines[key + (k,)] = (
                v_node.start_mark.line + 1 if not isinstance(v_node, yaml.ScalarNode) else k_node.start_mark.line + 1
            )
        return out
    if isinstance(node, yaml.SequenceNode):
        return [_build(v, (*key, i), lines, constructor) for i, v in enumerate(node.value)]
    return constructor.construct_object(node, deep=True)


def _document(source: str | Path | Mapping[str, Any], what: str) -> _Doc:
    if isinstance(source, Mapping):
        return _Doc(dict(source), {}, f"<{what}>", None)
    if not isinstance(source, (str, Path)):
        raise TypeError(f"{what} must be a YAML file path or a dict, got {type(source).__name__}")
    data, lines, path = read_yaml(source)
    doc = _Doc(data, lines, str(path), path)
    if not isinstance(data, Mapping):
        raise doc.error((), f"a {what} must be a mapping, got {type(data).__name__}")
    return doc


def _get(doc: _Doc, obj: Any, key: Key, name: str, default: Any = None) -> Any:
    if not isinstance(obj, Mapping):
        raise doc.error(key, f"must be a mapping, got {type(obj).__name__} {obj!r}")
    return obj.get(name, default)


def _numbers(doc: _Doc, value: Any, key: Key, n: int | None, what: str) -> np.ndarray:
    ok = isinstance(value, (list, tuple)) and all(
        isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) for v in value
    )
    if not ok or (n is not None and len(value) != n):
        size = f"{n} " if n is not None else ""
        raise doc.error(key, f"{what} must be a list of {size}finite numbers, got {value!r}")
    return np.asarray(value, dtype=float)


def _xyz(doc: _Doc, value: Any, key: Key, names: str, what: str) -> np.ndarray:
    if isinstance(value, Mapping):
        missing = [c for c in names if c not in value]
        if missing:
            raise doc.error(key, f"{what} is missing {', '.join(missing)}")
        return _numbers(doc, [value[c] for c in names], key, len(names), what)
    return _numbers(doc, value, key, len(names), what)


def _pose(doc: _Doc, value: Any, key: Key, *, translation: str = "position", rotation: str = "orientation") -> pin.SE3:
    """A geometry_msgs Pose (or Transform with ``translation``/``rotation``); absent parts: identity."""
    if value is None:
        return pin.SE3.Identity()
    if not isinstance(value, Mapping):
        raise doc.error(key, f"a pose must be a mapping with {translation} and {rotation}, got {value!r}")
    p = value.get(translation)
    t = np.zeros(3) if p is None else _xyz(doc, p, (*key, translation), "xyz", translation)
    o = value.get(rotation)
    if o is None:
        return pin.SE3(np.eye(3), t)
    xyzw = _xyz(doc, o, (*key, rotation), "xyzw", f"{rotation} (quaternion x, y, z, w)")
    norm = float(np.linalg.norm(xyzw))
    if norm < 1e-9:
        raise doc.error((*key, rotation), f"{rotation} is the zero quaternion (no rotation): give [0, 0, 0, 1]")
    x, y, z, w = xyzw / norm
    return pin.SE3(pin.Quaternion(w, x, y, z).toRotationMatrix(), t)


def _frames(doc: _Doc, data: Mapping[str, Any]) -> dict[str, pin.SE3]:
    """Planning-frame placements of the frames named by ``fixed_frame_transforms``."""
    frames: dict[str, pin.SE3] = {}
    entries = data.get("fixed_frame_transforms") or []
    if not isinstance(entries, list):
        raise doc.error(("fixed_frame_transforms",), "must be a list")
    for i, entry in enumerate(entries):
        key: Key = ("fixed_frame_transforms", i)
        child = _get(doc, entry, key, "child_frame_id")
        if not isinstance(child, str) or not child:
            raise doc.error((*key, "child_frame_id"), f"must be a frame name, got {child!r}")
        parent = (_get(doc, entry, key, "header") or {}).get("frame_id", "") or ""
        pose = _pose(doc, entry.get("transform"), (*key, "transform"), translation="translation", rotation="rotation")
        frames[child.lstrip("/")] = frames.get(parent.lstrip("/"), pin.SE3.Identity()) * pose
    return frames


def _primitive(doc: _Doc, prim: Any, key: Key, name: str, pose: pin.SE3) -> Obstacle:
    kind = _get(doc, prim, key, "type")
    if isinstance(kind, int) and not isinstance(kind, bool):
        kind = _PRIMITIVE_NUMBERS.get(kind, kind)
    if isinstance(kind, str):
        kind = kind.lower()
    if kind not in _DIMENSIONS:
        raise doc.error((*key, "type"), f"unknown primitive type {kind!r}; expected box, sphere, cylinder or cone")
    dims = _numbers(doc, prim.get("dimensions"), (*key, "dimensions"), _DIMENSIONS[kind], f"{kind} dimensions")
    if not np.all(dims > 0):
        raise doc.error((*key, "dimensions"), f"{kind} dimensions must be > 0, got {dims.tolist()}")
    if kind == "box":
        return Box(name, size=tuple(dims), pose=pose)
    if kind == "sphere":
        return Sphere(name, radius=float(dims[0]), pose=pose)
    height, radius = float(dims[0]), float(dims[1])
    return (Cylinder if kind == "cylinder" else Cone)(name, radius=radius, length=height, pose=pose)


def _mesh(doc: _Doc, mesh: Any, key: Key, name: str, pose: pin.SE3) -> Obstacle:
    verts = _get(doc, mesh, key, "vertices")
    if not isinstance(verts, list) or len(verts) < 4:
        raise doc.error((*key, "vertices"), f"a mesh needs at least 4 vertices, got {verts!r}")
    pts = np.array([_xyz(doc, v, (*key, "vertices", i), "xyz", "vertex") for i, v in enumerate(verts)])
    tris = mesh.get("triangles") or []
    for i, tri in enumerate(tris if isinstance(tris, list) else [tris]):
        idx = tri.get("vertex_indices") if isinstance(tri, Mapping) else tri
        ok = isinstance(idx, list) and len(idx) == 3 and all(isinstance(j, int) and 0 <= j < len(pts) for j in idx)
        if not ok:
            raise doc.error(
                (*key, "triangles", i), f"a triangle needs 3 vertex indices in [0, {len(pts)}), got {idx!r}"
            )
    try:
        return ConvexMesh.from_points(name, pts, pose=pose)
    except ValueError as exc:
        raise doc.error((*key, "vertices"), str(exc)) from None


def _poses(doc: _Doc, obj: Mapping[str, Any], key: Key, shapes: str, poses: str) -> tuple[list[Any], list[pin.SE3]]:
    items = obj.get(shapes) or []
    if not isinstance(items, list):
        raise doc.error((*key, shapes), "must be a list")
    plist = obj.get(poses) or []
    if not isinstance(plist, list) or len(plist) not in (0, len(items)):  # none: all at the object pose
        raise doc.error((*key, poses), f"needs one pose per entry of {shapes} ({len(items)}), got {plist!r}")
    out = [_pose(doc, p, (*key, poses, i)) for i, p in enumerate(plist)] or [pin.SE3.Identity()] * len(items)
    return items, out


def _object(doc: _Doc, obj: Any, key: Key, frames: Mapping[str, pin.SE3]) -> list[Obstacle]:
    oid = _get(doc, obj, key, "id")
    if not isinstance(oid, str) or not oid.strip():
        raise doc.error((*key, "id"), f"a collision object needs a non-empty id, got {oid!r}")
    if obj.get("planes"):
        raise doc.error((*key, "planes"), f"object {oid!r}: planes are not supported (use a thin box)")
    op = obj.get("operation", 0)
    if op not in (0, "0", "add", "ADD", b"\x00", None):
        raise doc.error((*key, "operation"), f"object {oid!r}: only ADD objects are supported, got operation {op!r}")
    frame = ((obj.get("header") or {}).get("frame_id") or "").lstrip("/")
    if frame and frame not in frames:
        known = ", ".join(sorted(frames)) or "none"
        raise doc.error(
            (*key, "header", "frame_id"),
            f"object {oid!r}: unknown frame {frame!r} (fixed_frame_transforms give: {known})",
        )
    base = (frames[frame] if frame else pin.SE3.Identity()) * _pose(doc, obj.get("pose"), (*key, "pose"))
    prims, ppose = _poses(doc, obj, key, "primitives", "primitive_poses")
    meshes, mpose = _poses(doc, obj, key, "meshes", "mesh_poses")
    total = len(prims) + len(meshes)
    if total == 0:
        raise doc.error(key, f"object {oid!r} has no primitives or meshes")

    def name(k: int) -> str:
        return oid if total == 1 else f"{oid}/{k}"

    out = [_primitive(doc, p, (*key, "primitives", i), name(i), base * ppose[i]) for i, p in enumerate(prims)]
    out += [_mesh(doc, m, (*key, "meshes", i), name(len(prims) + i), base * mpose[i]) for i, m in enumerate(meshes)]
    return out


def load_moveit_scene(source: str | Path | Mapping[str, Any]) -> Scene:
    """A :class:`~ccbf_manip.scene.Scene` from a MoveIt planning scene (YAML file or dict).

    See the module docstring for the fields read, the pose composition and the errors.

    Raises:
        FileNotFoundError
            No such file.
        SceneFormatError
            Bad YAML, a malformed or unsupported field (named, with its line).
    """
    doc = _document(source, "planning scene")
    data = doc.data
    frames = _frames(doc, data)
    rs = data.get("robot_state") or {}
    if isinstance(rs, Mapping) and rs.get("attached_collision_objects"):
        raise doc.error(("robot_state", "attached_collision_objects"), "attached collision objects are not supported")
    world = data.get("world") or {}
    if not isinstance(world, Mapping):
        raise doc.error(("world",), f"must be a mapping, got {world!r}")
    octo = world.get("octomap") or {}
    if isinstance(octo, Mapping) and (octo.get("octomap") or {}).get("data"):
        raise doc.error(
            ("world", "octomap"), "octomaps are not supported (load the points with a point-cloud obstacle)"
        )
    objects = world.get("collision_objects") or []
    if not isinstance(objects, list):
        raise doc.error(("world", "collision_objects"), "must be a list")
    scene = Scene()
    for i, obj in enumerate(objects):
        key: Key = ("world", "collision_objects", i)
        for obst in _object(doc, obj, key, frames):
            if obst.name in scene:
                raise doc.error((*key, "id"), f"duplicate object id {obst.name!r}")
            scene.add(obst)
    return scene


@dataclass
class MotionRequest:
    """A motion-plan request resolved against a robot.

    Attributes:
        q_start, q_goal:
            Configurations (size ``robot.nq``).
        start_names, goal_names:
            Joint names the request gives for the start state and the goal, in file order.
        group:
            ``group_name`` of the request ("" if absent).
        path:
            The file (None for a dict).
    """

    q_start: np.ndarray
    q_goal: np.ndarray
    start_names: list[str] = field(default_factory=list)
    goal_names: list[str] = field(default_factory=list)
    group: str = ""
    path: Path | None = None


def _joint_slots(robot: Any) -> dict[str, tuple[int, int]]:
    """Name → (idx_q, nq) of the model's one-coordinate joints (revolute, prismatic)."""
    model = robot.model
    out = {}
    for j in range(1, model.njoints):
        if model.nqs[j] == 1:
            out[model.names[j]] = (int(model.idx_qs[j]), 1)
    return out


def _immovable(robot: Any) -> set[str]:
    """Joints of the robot that are not coordinates of the model: locked or fixed in the URDF."""
    model = robot.model
    fixed = {f.name for f in model.frames if f.type == pin.FrameType.FIXED_JOINT}
    return fixed | set(getattr(robot, "locked_joints", ()) or ())


def _unknown(doc: _Doc, key: Key, names: list[str], slots: Mapping[str, Any], robot: Any) -> SceneFormatError:
    bad = [n for n in names if n not in slots]
    lk = [n for n in bad if n in _immovable(robot)]
    note = f" ({', '.join(lk)}: fixed or locked)" if lk else ""
    return doc.error(
        key,
        f"joints not in the model of {getattr(robot, 'name', 'the robot')!r}: {', '.join(bad)}{note}; "
        f"model joints: {', '.join(slots)}",
    )


def load_motion_request(source: str | Path | Mapping[str, Any], robot: Any) -> MotionRequest:
    """``q_start`` and ``q_goal`` of a MoveIt motion-plan request for ``robot`` (see the module docstring).

    Raises:
        FileNotFoundError
            No such file.
        SceneFormatError
            Bad YAML; missing start state or joint goal; joint names not in the model (all listed);
            mismatched ``name``/``position`` lengths; values outside the joint limits — with lines.
    """
    doc = _document(source, "motion request")
    data = doc.data
    slots = _joint_slots(robot)
    q_start = np.array(robot.q0, dtype=float)
    js = ((data.get("start_state") or {}).get("joint_state")) if isinstance(data.get("start_state"), Mapping) else None
    skey: Key = ("start_state", "joint_state")
    start_names: list[str] = []
    if js:
        names, pos = js.get("name") or [], js.get("position") or []
        if not (isinstance(names, list) and all(isinstance(n, str) for n in names)):
            raise doc.error((*skey, "name"), f"must be a list of joint names, got {names!r}")
        pos = _numbers(doc, pos, (*skey, "position"), len(names), f"position (one per name, {len(names)})")
        # a start state is a whole robot state: joints the model holds fixed (fixed in the URDF,
        # or locked) are skipped; names that are no joint of the robot at all are an error
        skip = _immovable(robot)
        if any(n not in slots and n not in skip for n in names):
            raise _unknown(doc, (*skey, "name"), [n for n in names if n not in skip], slots, robot)
        for n, v in zip(names, pos):
            if n in slots:
                q_start[slots[n][0]] = v
                start_names.append(n)
    goals = data.get("goal_constraints")
    if not (isinstance(goals, list) and goals):
        raise doc.error(("goal_constraints",), "the request has no goal_constraints")
    # MoveIt ORs several goals; the first is used (MotionBenchMaker writes one)
    jc = _get(doc, goals[0], ("goal_constraints", 0), "joint_constraints")
    gkey: Key = ("goal_constraints", 0, "joint_constraints")
    if not (isinstance(jc, list) and jc):
        other = [k for k in ("position_constraints", "orientation_constraints") if goals[0].get(k)]
        what = f" (only joint goals are supported; this goal has {', '.join(other)})" if other else ""
        raise doc.error(gkey, f"the first goal has no joint_constraints{what}")
    q_goal = q_start.copy()
    goal_names: list[str] = []
    for i, c in enumerate(jc):
        name = _get(doc, c, (*gkey, i), "joint_name")
        if not isinstance(name, str):
            raise doc.error((*gkey, i, "joint_name"), f"must be a joint name, got {name!r}")
        goal_names.append(name)
    if any(n not in slots for n in goal_names):
        bad = next(i for i, n in enumerate(goal_names) if n not in slots)
        raise _unknown(doc, (*gkey, bad, "joint_name"), goal_names, slots, robot)
    for i, c in enumerate(jc):
        v = _numbers(doc, [c.get("position")], (*gkey, i, "position"), 1, "position")[0]
        q_goal[slots[goal_names[i]][0]] = v
    for q, key, names in ((q_start, skey, start_names), (q_goal, gkey, goal_names)):
        lo, hi = robot.lower, robot.upper
        out = np.flatnonzero((q < lo - 1e-9) | (q > hi + 1e-9))
        if out.size:
            inv = {v[0]: n for n, v in slots.items()}
            j = int(out[0])
            n = inv.get(j, f"q[{j}]")
            at = key if n not in names else (*key, names.index(n))
            raise doc.error(at, f"joint {n} = {q[j]:.6g} is outside its limits [{lo[j]:.6g}, {hi[j]:.6g}]")
    group = data.get("group_name") or ""
    return MotionRequest(q_start, q_goal, start_names, goal_names, str(group), doc.path)
