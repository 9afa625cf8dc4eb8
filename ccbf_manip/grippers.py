"""Gripper joints: which joints are a gripper's, and locking a mimic group as a whole.

A gripper left free breaks the defaults of a whole-arm filter: its velocity limit (a panda
finger's 0.2 m/s) caps the velocity box (β(0) < r fails), its short range (0–0.04 m) caps D
through the joint-limit rows, and its finger–finger and finger–hand pairs are always close.
:func:`load_robot` therefore locks them by default (``grippers="locked"``; ``"free"`` keeps
them), at their q0 value.

A joint is a gripper joint when every movable joint below it is a gripper joint and it is in
a mimic group (a driving joint and the joints that mimic it) or prismatic with a range of at
most :data:`FINGER_RANGE` or its name says finger, gripper, jaw, claw, thumb, knuckle or hand_
(a multi-joint finger, locked from its root). A mimic group counts only as a whole: one with
an arm joint below a member (a coupled wrist, e.g. ABB IRB 5400's joint5/joint5b) is not a
gripper. When that would lock every joint (a hand on its own) nothing is locked.

Mimic groups. A mimic joint has no configuration of its own (q_mimic = k·q + offset), so
locking only the driving joint must lock its mimics too (:func:`expand_locks` adds them;
Pinocchio crashes otherwise), and locking only a mimic joint is refused with the driving joint
named (it would silently do nothing).
"""

from __future__ import annotations

import re
from collections.abc import Iterable

import pinocchio as pin

from .exceptions import RobotLoadError

__all__ = ["FINGER_RANGE", "expand_locks", "gripper_joints", "mimic_groups"]

#: A leaf prismatic joint with at most this range (metres) is a finger.
FINGER_RANGE = 0.1
_NAME = re.compile(r"finger|gripper|jaw|claw|thumb|hand_|knuckle", re.IGNORECASE)


def mimic_groups(model: pin.Model) -> dict[str, list[str]]:
    """Driving joint name → the names of the joints that mimic it."""
    out: dict[str, list[str]] = {}
    for a, b in zip(model.mimicking_joints, model.mimicked_joints, strict=True):
        out.setdefault(model.names[b], []).append(model.names[a])
    return out


def _children(model: pin.Model) -> dict[int, list[int]]:
    kids: dict[int, list[int]] = {}
    for j in range(1, model.njoints):
        kids.setdefault(model.parents[j], []).append(j)
    return kids


def gripper_joints(model: pin.Model) -> list[str]:
    """Names of the joints of :func:`load_robot`'s ``grippers="locked"`` (module doc)."""
    groups = mimic_groups(model)
    in_group = set(groups) | {m for ms in groups.values() for m in ms}
    kids = _children(model)
    gripper = [False] * model.njoints
    for j in range(model.njoints - 1, 0, -1):  # Pinocchio numbers children after parents
        name = model.names[j]
        below = all(gripper[k] for k in kids.get(j, []))  # a leaf, or only gripper joints below
        if not below:
            continue
        if name in in_group:
            gripper[j] = True
            continue
        if model.nqs[j] != 1:
            continue
        i = model.idx_qs[j]
        span = model.upperPositionLimit[i] - model.lowerPositionLimit[i]
        prismatic_finger = model.joints[j].shortname().startswith("JointModelP") and 0 <= span <= FINGER_RANGE
        gripper[j] = bool(prismatic_finger or _NAME.search(name))
    for driver, mimics in groups.items():  # a group is a gripper's only as a whole
        members = [model.getJointId(n) for n in (driver, *mimics)]
        if not all(gripper[j] for j in members):
            for j in members:
                gripper[j] = False
    found = [model.names[j] for j in range(1, model.njoints) if gripper[j]]
    movable = [model.names[j] for j in range(1, model.njoints) if model.nvs[j] > 0]
    if all(n in found for n in movable):  # a hand on its own keeps its joints
        return []
    return found


def expand_locks(model: pin.Model, names: Iterable[str]) -> list[str]:
    """``names`` plus the mimics of every locked driving joint, in model order.

    Raises:
    ------
    RobotLoadError
        When a mimic joint is locked without its driving joint.
    """
    groups = mimic_groups(model)
    driver = {m: d for d, ms in groups.items() for m in ms}
    wanted = list(dict.fromkeys(names))
    orphans = [n for n in wanted if n in driver and driver[n] not in wanted]
    if orphans:
        hint = ", ".join(f"'{n}' mimics '{driver[n]}'" for n in orphans)
        raise RobotLoadError(
            f"locked_joints: {hint}; a mimic joint has no motion of its own. Lock its driving joint "
            f"(its mimics are locked with it), e.g. locked_joints={sorted({driver[n] for n in orphans})}"
        )
    out = set(wanted)
    for d in wanted:
        out.update(groups.get(d, []))
    return [model.names[j] for j in range(1, model.njoints) if model.names[j] in out]
