"""Attached objects: a held obstacle becomes robot geometry on one frame.

:func:`attach` adds the obstacle's Coal geometry to the robot's collision model (and its drawing
to the visual model) on the parent joint of ``frame``, so it moves with the hand: it is paired
with every obstacle and, as a self-collision partner, with every link except its *touch links*.
:func:`detach` removes it again and hands back an obstacle at its world pose. Both bump
``robot.geometry_version``; a :class:`~ccbf_manip.terms.CollisionPairs` (and so a
``DistanceField`` or controller) built on the robot rebuilds its pairs at its next evaluation.

Touch links (docs/attach.md): by default every link whose collision geometry hangs on the parent
joint J of ``frame`` or on a joint below J (J in the joint's support): the hand, the fingers
(locked or free) and the flange links rigidly fixed to J. Those touch the object by construction.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass
from typing import Any

import numpy as np
import pinocchio as pin

from .scene.poses import as_se3

__all__ = ["DEFAULT_COLOR", "AttachedObject", "attach", "default_touch_links", "detach"]

#: Drawing color of an attached object whose obstacle has none (RGBA).
DEFAULT_COLOR = (0.95, 0.55, 0.15, 1.0)


@dataclass(frozen=True)
class AttachedObject:
    """One held object.

    Attributes:
        name: The obstacle's name (also its geometry name in the collision and visual models).
        obstacle: The obstacle as given (its pose is the pose at attach time).
        frame: The frame it is attached to.
        pose: Its placement in ``frame`` (frame <- object).
        touch_links: Links it may touch (no self-collision pair with them).
    """

    name: str
    obstacle: Any
    frame: str
    pose: pin.SE3
    touch_links: frozenset[str]


def default_touch_links(robot: Any, frame: str) -> frozenset[str]:
    """Links carrying geometry on the parent joint of ``frame`` or on any joint below it."""
    model = robot.model
    joint = model.frames[_frame_id(robot, frame)].parentJoint
    out = set()
    for i, go in enumerate(robot.collision_model.geometryObjects):
        if go.name in robot.attached:
            continue
        if joint == 0 or joint in model.supports[go.parentJoint]:
            out.add(robot.geometry_link(i))
    return frozenset(out)


def attach(
    robot: Any,
    obstacle: Any,
    frame: str,
    *,
    pose: Any = None,
    q: np.ndarray | None = None,
    touch_links: Iterable[str] | None = None,
) -> AttachedObject:
    """Attach ``obstacle`` (a :class:`~ccbf_manip.scene.Obstacle`) to ``frame`` of ``robot``.

    Args:
        robot: The robot; its collision and visual models gain one geometry each.
        obstacle: The held object (any obstacle shape; its name must be new to the robot).
        frame: A frame of the robot model (a link, a TCP frame, ...).
        pose: The object's placement in ``frame`` (anything :func:`~ccbf_manip.scene.as_se3`
            accepts). ``None``: where it is now, ``obstacle.pose`` seen from ``frame`` at ``q``.
        q: The configuration that ``pose=None`` refers to (default ``robot.q0``).
        touch_links: Links the object may touch (no pair with them); ``None``:
            :func:`default_touch_links`. An empty list pairs it with every link not on its joint.

    Returns:
        The :class:`AttachedObject` record (also in ``robot.attached``).

    Raises:
        ValueError: Unknown frame or touch link, or a name already used by a robot geometry.
    """
    name = getattr(obstacle, "name", None)
    if not callable(getattr(obstacle, "geometry", None)) or not isinstance(name, str):
        raise ValueError(f"attach: obstacle must be a ccbf_manip.scene obstacle (Box, Sphere, ...), got {obstacle!r}")
    taken = [go.name for go in robot.collision_model.geometryObjects] + [
        go.name for go in robot.visual_model.geometryObjects
    ]
    if name in taken:
        raise ValueError(f"attach: robot '{robot.name}' already has a geometry named '{name}'; rename the obstacle")
    fid = _frame_id(robot, frame)
    f = robot.model.frames[fid]
    if pose is None:
        q = robot.check_configuration(robot.q0 if q is None else q)
        data = robot.model.createData()
        pin.framesForwardKinematics(robot.model, data, q)
        f_M_o = data.oMf[fid].actInv(obstacle.pose)
    else:
        f_M_o = as_se3(pose, what=f"attach '{name}' pose")
    if touch_links is None:
        touch = default_touch_links(robot, frame)
    else:
        touch = frozenset(touch_links)
        links = {robot.geometry_link(i) for i in range(len(robot.collision_model.geometryObjects))}
        unknown = sorted(touch - links - {fr.name for fr in robot.model.frames})
        if unknown:
            raise ValueError(f"attach: touch_links names unknown link(s) {unknown}; the links are {sorted(links)}")
    placement = f.placement * f_M_o
    color = np.asarray(obstacle.color if obstacle.color is not None else DEFAULT_COLOR, dtype=float)
    for gm in (robot.collision_model, robot.visual_model):
        go = pin.GeometryObject(name, f.parentJoint, fid, placement, obstacle.geometry())
        go.meshColor = color
        gm.addGeometryObject(go)
    record = AttachedObject(name, obstacle, frame, pin.SE3(f_M_o), touch)
    robot.attached[name] = record
    robot.geometry_version += 1
    return record


def detach(robot: Any, name: str, *, q: np.ndarray | None = None) -> Any:
    """Remove the attached object ``name``; returns a copy of its obstacle at its world pose at ``q``.

    ``q`` defaults to ``robot.q0``; pass the current configuration to put the object back into a
    scene where the hand left it (``scene.add(robot.detach("box", q=q))``).

    Raises:
        KeyError: ``name`` is not attached (the message lists what is).
    """
    if name not in robot.attached:
        raise KeyError(
            f"detach: nothing named '{name}' is attached to robot '{robot.name}'; attached: {sorted(robot.attached)}"
        )
    record = robot.attached.pop(name)
    for gm in (robot.collision_model, robot.visual_model):
        gm.removeGeometryObject(name)
    robot.geometry_version += 1
    q = robot.check_configuration(robot.q0 if q is None else q)
    data = robot.model.createData()
    pin.framesForwardKinematics(robot.model, data, q)
    world = data.oMf[robot.model.getFrameId(record.frame)] * record.pose
    out = _copy_obstacle(record.obstacle)
    out.pose = world
    return out


def _copy_obstacle(obstacle: Any) -> Any:
    import copy

    return copy.copy(obstacle)


def _frame_id(robot: Any, frame: str) -> int:
    if not isinstance(frame, str) or not robot.model.existFrame(frame):
        names = [f.name for f in robot.model.frames]
        hint = [n for n in names if "hand" in n or "tcp" in n or "tool" in n or "ee" in n][:8] or names[-8:]
        raise ValueError(f"attach: robot '{robot.name}' has no frame {frame!r}; e.g. {hint}")
    return int(robot.model.getFrameId(frame))
