"""Checks independent of the distance field, and robot geometry helpers, for the corpus harness."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

__all__ = ["Truth", "frame_position", "hand_frame", "joint_axis", "world_aabb"]


class Truth:
    """Coal collision/distance check independent of the distance field.

    Pairs: robot geometries on different, non-adjacent joints whose link pair the SRDF does not
    disable, plus every moving robot geometry against every obstacle.
    """

    def __init__(self, robot, srdf: Path | None, obstacles: Sequence[tuple[str, Any, np.ndarray]] = ()) -> None:
        import pinocchio as pin

        self.pin = pin
        self.model = robot.model
        self.data = robot.model.createData()
        gm = robot.collision_model.copy()
        n_robot = len(gm.geometryObjects)
        disabled = _srdf_disabled(srdf)
        parents = robot.model.parents
        gos = gm.geometryObjects
        for i in range(n_robot):
            for j in range(i + 1, n_robot):
                ji, jj = gos[i].parentJoint, gos[j].parentJoint
                if ji == jj or parents[ji] == jj or parents[jj] == ji:
                    continue
                if frozenset((robot.geometry_link(i), robot.geometry_link(j))) in disabled:
                    continue
                gm.addCollisionPair(pin.CollisionPair(i, j))
        self.n_self = len(gm.collisionPairs)
        for name, geom, pose in obstacles:
            k = gm.addGeometryObject(pin.GeometryObject(name, 0, 0, _se3(pose), geom))
            for i in range(n_robot):
                if gos[i].parentJoint != 0:
                    gm.addCollisionPair(pin.CollisionPair(i, k))
        self.gm = gm
        self.gd = pin.GeometryData(gm)

    def in_collision(self, q: np.ndarray) -> bool:
        if not self.gm.collisionPairs:
            return False
        return bool(self.pin.computeCollisions(self.model, self.data, self.gm, self.gd, q, True))

    def min_distance(self, q: np.ndarray, *, obstacles_only: bool = False) -> float:
        if not self.gm.collisionPairs:
            return float("inf")
        self.pin.computeDistances(self.model, self.data, self.gm, self.gd, q)
        d = [r.min_distance for r in self.gd.distanceResults]
        if obstacles_only:
            d = d[self.n_self :]
        return float(min(d)) if d else float("inf")


def _srdf_disabled(srdf: Path | None) -> set[frozenset[str]]:
    if srdf is None:
        return set()
    from lxml import etree

    root = etree.parse(str(srdf)).getroot()
    return {frozenset((e.get("link1"), e.get("link2"))) for e in root.iter("disable_collisions")}


def _se3(pose: np.ndarray):
    import pinocchio as pin

    return pin.SE3(np.eye(3), np.asarray(pose, dtype=float))


def hand_frame(robot) -> int:
    """The body frame at the end of the longest kinematic chain (ties: farthest from the root)."""
    import pinocchio as pin

    model = robot.model
    data = model.createData()
    pin.framesForwardKinematics(model, data, robot.q0)
    best, key = 0, (-1, -1.0)
    for k, f in enumerate(model.frames):
        if f.type != pin.FrameType.BODY:
            continue
        depth = sum(j > 0 and model.joints[j].nv > 0 for j in model.supports[f.parentJoint])
        far = float(np.linalg.norm(data.oMf[k].translation))
        if (depth, far) > key:
            best, key = k, (depth, far)
    return best


def frame_position(robot, frame: int, q: np.ndarray) -> np.ndarray:
    import pinocchio as pin

    data = robot.model.createData()
    pin.framesForwardKinematics(robot.model, data, q)
    return data.oMf[frame].translation.copy()


def world_aabb(robot, index: int, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    import pinocchio as pin

    data = robot.model.createData()
    gm = robot.collision_model
    gd = pin.GeometryData(gm)
    pin.updateGeometryPlacements(robot.model, data, gm, gd, q)
    go = gm.geometryObjects[index]
    geom = go.geometry
    geom.computeLocalAABB()
    lo, hi = np.array(geom.aabb_local.min_), np.array(geom.aabb_local.max_)
    corners = np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])])
    M = gd.oMg[index]
    w = corners @ M.rotation.T + M.translation
    return w.min(axis=0), w.max(axis=0)


def joint_axis(joint) -> np.ndarray | None:
    short = joint.shortname()
    for tag, axis in (("X", (1, 0, 0)), ("Y", (0, 1, 0)), ("Z", (0, 0, 1))):
        if short.endswith(tag) and ("RevoluteUnaligned" not in short):
            return np.array(axis, dtype=float)
    if hasattr(joint, "extract"):
        ext = joint.extract()
        if hasattr(ext, "axis"):
            return np.asarray(ext.axis, dtype=float)
    return None
