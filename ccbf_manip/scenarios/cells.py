"""Helpers of the attached-object and dual-arm scenarios: hand IK, hand-space nominals, true distances.

* :func:`hand_ik` — position-only damped least squares on the joints of one arm;
* :class:`HandNominal` — each hand driven straight at a point (or at another hand) through the
  pseudo-inverse of its arm's position Jacobian, saturated;
* :func:`true_min_distance` — the smallest signed Coal distance over a set of pairs, every pair
  queried (no culling, no softmin): what "no penetration" is checked against.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from ..field import DistanceField

__all__ = ["HandNominal", "arm_columns", "frame_position", "hand_ik", "true_min_distance"]


def arm_columns(robot, prefix: str) -> np.ndarray:
    """Velocity indices of the joints whose name starts with ``prefix`` (one arm of a combined robot)."""
    model = robot.model
    cols = [
        model.idx_vs[j] + k
        for j in range(1, model.njoints)
        if model.names[j].startswith(prefix)
        for k in range(model.nvs[j])
    ]
    return np.array(cols, dtype=int)


def frame_position(robot, frame: str, q: np.ndarray) -> np.ndarray:
    """World position of ``frame`` at ``q``."""
    data = robot.model.createData()
    pin.framesForwardKinematics(robot.model, data, q)
    return data.oMf[robot.model.getFrameId(frame)].translation.copy()


def hand_ik(
    robot,
    frame: str,
    target: np.ndarray,
    q_init: np.ndarray,
    *,
    columns: np.ndarray | None = None,
    iterations: int = 300,
    tolerance: float = 2e-3,
    damping: float = 1e-2,
) -> np.ndarray | None:
    """A configuration putting ``frame`` at ``target`` (position only), moving only ``columns``.

    Damped least squares from ``q_init``, clipped into the joint limits each step. Returns
    ``None`` when the error stays above ``tolerance`` (m) after ``iterations``.
    """
    model, data = robot.model, robot.model.createData()
    fid = model.getFrameId(frame)
    cols = np.arange(model.nv) if columns is None else np.asarray(columns)
    lo, hi = robot.lower, robot.upper
    q = q_init.copy()
    for _ in range(iterations):
        pin.framesForwardKinematics(model, data, q)
        err = np.asarray(target) - data.oMf[fid].translation
        if np.linalg.norm(err) < tolerance:
            return q
        J = pin.computeFrameJacobian(model, data, q, fid, pin.LOCAL_WORLD_ALIGNED)[:3, cols]
        v = np.zeros(model.nv)
        v[cols] = J.T @ np.linalg.solve(J @ J.T + damping * np.eye(3), err)
        q = np.clip(pin.integrate(model, q, v), lo, hi)
    return None


@dataclass
class HandNominal:
    """u_d(q): each hand moves straight at its target at ``gain``·error, at most ``speed`` m/s.

    ``targets[k]`` is a fixed point (3,) or the name of another frame (chase it). ``goal`` (a
    configuration or ``None``) is only reported to :func:`~ccbf_manip.simulate.simulate`.
    """

    robot: object
    frames: Sequence[str]
    targets: Sequence[np.ndarray | str]
    columns: Sequence[np.ndarray]
    gain: float = 2.0
    speed: float = 0.5
    damping: float = 1e-2
    goal: np.ndarray | None = None

    def __call__(self, q: np.ndarray) -> np.ndarray:
        """The nominal joint velocity at ``q``."""
        model = self.robot.model  # type: ignore[attr-defined]
        data = model.createData()
        pin.framesForwardKinematics(model, data, q)
        pin.computeJointJacobians(model, data, q)
        u = np.zeros(model.nv)
        for frame, target, cols in zip(self.frames, self.targets, self.columns, strict=True):
            fid = model.getFrameId(frame)
            goal = data.oMf[model.getFrameId(target)].translation if isinstance(target, str) else np.asarray(target)
            v = self.gain * (goal - data.oMf[fid].translation)
            speed = float(np.linalg.norm(v))
            if speed > self.speed:
                v *= self.speed / speed
            J = pin.getFrameJacobian(model, data, fid, pin.LOCAL_WORLD_ALIGNED)[:3, cols]
            u[cols] = J.T @ np.linalg.solve(J @ J.T + self.damping * np.eye(3), v)
        return u


def true_min_distance(field: DistanceField, q: np.ndarray, keep: Callable[[str], bool] | None = None) -> float:
    """Smallest signed distance (m) over the field's collision pairs whose label passes ``keep``."""
    d = field.pair_distances(q)
    labels = field.pairs.labels
    if keep is not None:
        d = d[[k for k, lab in enumerate(labels) if keep(lab)]]
    return float(d.min()) if d.size else float("inf")
