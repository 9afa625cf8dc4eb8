"""``visualization_msgs/Marker`` → obstacles of a :class:`~ccbf_manip.loop.SafetyLoop`.

Pure Python over the message fields (no rclpy import): a marker is any object with ``ns``,
``id``, ``type``, ``action``, ``pose``, ``scale``, ``color`` and ``header`` as in
``visualization_msgs/Marker``.

* SPHERE (2): a :class:`~ccbf_manip.scene.Sphere` of radius max(scale)/2 (an ellipsoid
  becomes its enclosing sphere); CUBE (1): a :class:`~ccbf_manip.scene.Box` of size
  ``scale``; CYLINDER (3): a :class:`~ccbf_manip.scene.Cylinder` along the marker's z, radius
  max(scale.x, scale.y)/2, length scale.z (RViz's conventions). Other types are dropped with a
  WARN naming the type.
* ADD / MODIFY (0) add or move the obstacle ``"{ns}/{id}"``; DELETE (2) removes it; DELETEALL (3)
  removes every marker obstacle, or those of ``ns`` when it is given (Marker.msg's rule).
  The markers of one MarkerArray are applied in order, as one batch.
* Poses are in the robot's base frame: ``header.frame_id`` empty, ``world``, or a frame of the
  model fixed to the world (the root link, a ``world`` link...), whose placement is applied. A frame that moves
  with the robot, or one the model does not have, drops the marker with a WARN (there is no tf
  here). ``lifetime`` is not used: an obstacle stays until deleted.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import pinocchio as pin

from ..scene import Box, Cylinder, Obstacle, Sphere

__all__ = ["MarkerBatch", "marker_batch", "stamp_seconds", "world_frames"]

ADD, DELETE, DELETEALL = 0, 2, 3
CUBE, SPHERE, CYLINDER = 1, 2, 3
_TYPE_NAMES = {0: "ARROW", 1: "CUBE", 2: "SPHERE", 3: "CYLINDER", 4: "LINE_STRIP", 5: "LINE_LIST", 6: "CUBE_LIST",
               7: "SPHERE_LIST", 8: "POINTS", 9: "TEXT_VIEW_FACING", 10: "MESH_RESOURCE", 11: "TRIANGLE_LIST"}  # fmt: skip


@dataclass
class MarkerBatch:
    """The net effect of a MarkerArray: obstacles to set, names to remove, what was dropped."""

    obstacles: list[Obstacle] = field(default_factory=list)
    remove: list[str] = field(default_factory=list)
    problems: list[str] = field(default_factory=list)
    stamp: float | None = None


def stamp_seconds(stamp: Any) -> float | None:
    """``builtin_interfaces/Time`` → seconds; ``None`` for the zero stamp ("now")."""
    sec, nsec = int(stamp.sec), int(stamp.nanosec)
    return None if sec == 0 and nsec == 0 else sec + 1e-9 * nsec


def world_frames(model: pin.Model) -> dict[str, pin.SE3]:
    """The model's frames fixed to the world (parent joint 0) and their placements.

    ``""`` and ``"world"`` (ROS's usual name of the fixed frame, when the model has no frame of
    that name) are the model's world frame.
    """
    frames = {"": pin.SE3.Identity(), "world": pin.SE3.Identity()}
    for f in model.frames:
        if f.parentJoint == 0:
            frames[f.name] = pin.SE3(f.placement)
    return frames


def marker_name(marker: Any) -> str:
    return f"{marker.ns}/{marker.id}"


def _pose(marker: Any, frames: Mapping[str, pin.SE3]) -> pin.SE3 | str:
    frame = frames.get(marker.header.frame_id.lstrip("/"))  # "/panda_link0" (ROS 1 style) too
    if frame is None:
        known = sorted(n for n in frames if n)
        return f"frame '{marker.header.frame_id}' is not fixed to the robot's base (frames fixed to it: {known})"
    p, o = marker.pose.position, marker.pose.orientation
    xyzw = np.array([o.x, o.y, o.z, o.w], dtype=float)
    pos = np.array([p.x, p.y, p.z], dtype=float)
    if not (np.isfinite(xyzw).all() and np.isfinite(pos).all()):
        return "non-finite pose"
    norm = float(np.linalg.norm(xyzw))
    if abs(norm - 1.0) > 1e-3:
        return f"orientation quaternion of norm {norm:.4g} (expected 1)"
    quat = pin.Quaternion(xyzw[3], *(xyzw[:3] / norm))
    return frame * pin.SE3(quat.matrix(), pos)


def _color(marker: Any) -> tuple[float, float, float, float] | None:
    c = marker.color
    rgba = (float(c.r), float(c.g), float(c.b), float(c.a))
    if rgba[3] <= 0.0 or not all(math.isfinite(x) and 0.0 <= x <= 1.0 for x in rgba):
        return None
    return rgba


def _obstacle(marker: Any, frames: Mapping[str, pin.SE3]) -> Obstacle | str:
    kind = int(marker.type)
    if kind not in (CUBE, SPHERE, CYLINDER):
        return f"type {kind} ({_TYPE_NAMES.get(kind, 'unknown')}) is not an obstacle shape (SPHERE, CUBE, CYLINDER)"
    pose = _pose(marker, frames)
    if isinstance(pose, str):
        return pose
    s = np.array([marker.scale.x, marker.scale.y, marker.scale.z], dtype=float)
    if not (np.isfinite(s).all() and (s > 0).all()):
        return f"scale {s.tolist()} must be finite and > 0"
    name, color = marker_name(marker), _color(marker)
    if kind == CUBE:
        return Box(name, tuple(s.tolist()), pose=pose, color=color)
    if kind == SPHERE:
        return Sphere(name, float(s.max()) / 2.0, pose=pose, color=color)
    return Cylinder(name, float(max(s[0], s[1])) / 2.0, float(s[2]), pose=pose, color=color)


def marker_batch(markers: Iterable[Any], *, known: Iterable[str], frames: Mapping[str, pin.SE3]) -> MarkerBatch:
    """The net change of ``markers`` (in order) given the marker obstacles ``known`` now."""
    state: dict[str, Obstacle | None] = {}
    present = set(known)
    batch = MarkerBatch()
    for marker in markers:
        action, name = int(marker.action), marker_name(marker)
        if batch.stamp is None:
            batch.stamp = stamp_seconds(marker.header.stamp)
        if action == DELETEALL:
            prefix = f"{marker.ns}/" if marker.ns else ""
            for n in [n for n in present | set(state) if n.startswith(prefix)]:
                state[n] = None
        elif action == DELETE:
            state[name] = None
        elif action == ADD:
            try:
                obs = _obstacle(marker, frames)
            except ValueError as exc:  # an ObstacleError from a shape's own checks
                obs = str(exc)
            if isinstance(obs, str):
                batch.problems.append(f"marker '{name}' dropped: {obs}")
            else:
                state[name] = obs
        else:
            batch.problems.append(f"marker '{name}' dropped: unknown action {action}")
    for name, final in state.items():
        if final is not None:
            batch.obstacles.append(final)
        elif name in present:  # deleting a marker that is not there is a no-op, as in RViz
            batch.remove.append(name)
    return batch
