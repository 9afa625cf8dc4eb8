"""Following an obstacle from pose updates: a twist estimate when they come at a steady rate.

:class:`PoseTrack` keeps an obstacle's last pose and update interval. A new pose gives a
world-frame twist [v; ω] by finite differences over the last interval (v of the frame's origin,
R = exp([ω]×·dt)·R_prev) when the last two intervals are within a factor 2 of each other and at
most ``max_interval``; otherwise none. :meth:`PoseTrack.expired` says when the updates stopped
(no update for twice the last interval). :func:`same_shape` tells a move from a reshape.
Used by :class:`ccbf_manip.loop.SafetyLoop`.
"""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin

from .shapes import Obstacle

__all__ = ["PoseTrack", "same_shape"]

_SHAPE_KEYS_IGNORED = ("name", "position", "rpy", "quaternion", "velocity", "color")


class PoseTrack:
    """Pose history of one obstacle: a twist estimate when its updates come at a steady rate."""

    def __init__(self, pose: pin.SE3, t: float) -> None:
        self.pose, self.t, self.interval = pose, t, math.nan

    def update(self, pose: pin.SE3, t: float, *, max_interval: float) -> np.ndarray | None:
        """Record a pose at time t; the world-frame twist [v; ω], or None when not steady."""
        dt = t - self.t
        if dt <= 0.0:  # the same stamp again (a republished marker): no new information
            self.pose = pose
            return None
        previous, self.interval = self.interval, dt
        steady = dt <= max_interval and 0.5 <= dt / previous <= 2.0  # False while previous is NaN
        twist = None
        if steady:
            v = (pose.translation - self.pose.translation) / dt
            w = pin.log3(pose.rotation @ self.pose.rotation.T) / dt  # R = exp([ω]× dt)·R_prev
            twist = np.concatenate([v, w])
        self.pose, self.t = pose, t
        return twist

    def expired(self, now: float) -> bool:
        """No update for twice the last interval: the obstacle is no longer followed."""
        return now - self.t > 2.0 * self.interval


def same_shape(a: Obstacle, b: Obstacle) -> bool:
    """Same class and shape parameters (pose, twist and colour aside)."""
    if type(a) is not type(b):
        return False
    da, db = a.to_dict(), b.to_dict()
    for key in _SHAPE_KEYS_IGNORED:
        da.pop(key, None)
        db.pop(key, None)
    return da == db
