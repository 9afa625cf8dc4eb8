"""Self filter: remove the points of a cloud that lie on the robot itself (within its geometry + padding).

A camera that sees the arm would otherwise make the arm avoid its own image. A point is removed
when a lower bound of its signed distance to some robot collision geometry is ≤ ``padding``
(terms/point_bounds.py: exact for spheres, capsules, cylinders and boxes, the face planes and the
nearest-vertex direction for convex meshes, the bounding capsule otherwise), so every point truly
within ``padding`` of the robot goes, and a few more near the edges of convex meshes.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np
import pinocchio as pin

from ..scene.cloud import as_points
from ..terms.culling import bounding_capsule
from ..terms.point_bounds import local_bound

if TYPE_CHECKING:
    from ..robot import Robot

__all__ = ["DEFAULT_PADDING", "SelfFilter", "self_filter"]

#: Default padding (metres) around the robot's collision geometry.
DEFAULT_PADDING = 0.02


class SelfFilter:
    """Removes the points on a robot at a configuration (module doc).

    Args:
        robot: The robot (its collision geometries are used).
        padding: Points within this distance (metres, ≥ 0) of a geometry are removed.
    """

    def __init__(self, robot: Robot, *, padding: float = DEFAULT_PADDING) -> None:
        if not (np.isfinite(padding) and padding >= 0.0):
            raise ValueError(f"padding must be a finite number >= 0, got {padding!r}")
        self.robot = robot
        self.padding = float(padding)
        self.data = robot.model.createData()
        gm = robot.collision_model
        self.geometry_model = gm
        self.geometry_data = pin.GeometryData(gm)
        geoms = [go.geometry for go in gm.geometryObjects]
        self._bounds = [local_bound(g) for g in geoms]
        caps = [bounding_capsule(g) for g in geoms]
        self._ends = np.array([[a, b] for a, b, _ in caps]).reshape(-1, 2, 3)
        self._radius = np.array([r for _, _, r in caps])

    def mask(self, points: Any, q: Any) -> np.ndarray:
        """Boolean mask (N,) of the world ``points`` that are on the robot at ``q``."""
        pts = as_points(points)
        q = self.robot.check_configuration(q)
        pin.forwardKinematics(self.robot.model, self.data, q)
        pin.updateGeometryPlacements(self.robot.model, self.data, self.geometry_model, self.geometry_data)
        on = np.zeros(pts.shape[0], dtype=bool)
        if not pts.shape[0]:
            return on
        pad = self.padding
        for k, M in enumerate(self.geometry_data.oMg):
            R, t = np.asarray(M.rotation), np.asarray(M.translation)
            a, b = self._ends[k] @ R.T + t
            reach = self._radius[k] + pad
            lo, hi = np.minimum(a, b) - reach, np.maximum(a, b) + reach
            box = np.flatnonzero(np.all((pts >= lo) & (pts <= hi), axis=1) & ~on)
            if not box.size:
                continue
            x = pts[box]
            e = b - a
            ee = float(e @ e)
            s = np.clip((x - a) @ e / ee, 0.0, 1.0) if ee > 0.0 else np.zeros(box.size)
            near = np.linalg.norm(x - a - s[:, None] * e, axis=1) <= reach
            box, x = box[near], x[near]
            bound = self._bounds[k]
            if bound is not None and box.size:
                box = box[bound((x - t) @ R) <= pad]
            on[box] = True
        return on

    def __call__(self, points: Any, q: Any) -> np.ndarray:
        """The world ``points`` (N, 3) that are not on the robot at ``q``."""
        pts = as_points(points)
        return pts[~self.mask(pts, q)]


def self_filter(points: Any, robot: Robot, q: Any, *, padding: float = DEFAULT_PADDING) -> np.ndarray:
    """``points`` (world, (N, 3)) minus those within ``padding`` of ``robot``'s geometry at ``q``.

    Builds a :class:`SelfFilter` each call; keep one :class:`SelfFilter` at sensor rate.
    """
    return SelfFilter(robot, padding=padding)(points, q)
