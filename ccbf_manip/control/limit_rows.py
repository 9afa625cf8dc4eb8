"""Joint limits as rows of the filter's QP, for the joints a goal puts on a limit.

A goal on a joint limit (an IK solution at a wrist's ±π) has a limit term F = 0 there, so
D(q_g) ≤ min F = 0: no β can end its circulation band below D(q_g) (Assumption 1-7) and the
controller refuses the goal (123 of the 350 MotionBenchMaker ur5 goals). For such joints the terms leave D (:meth:`DistanceField.release_joint_limits`)
and the QP bounds the joint by the same barrier on each term alone, g·μ_i ≥ α(g·(q_i − q_min,i))
and −g·μ_i ≥ α(g·(q_max,i − q_i)). μ_i = 0 satisfies both anywhere inside the limits, so the rows
never conflict with the velocity box; derivation and measurements: docs/defaults.md.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Collection, Mapping

import numpy as np
import pinocchio as pin

from ..field import DistanceField

__all__ = ["LimitRows", "release_limits_at_goal"]


def release_limits_at_goal(field: DistanceField, goal: np.ndarray) -> tuple[str, ...]:
    """Release the limits of the joints whose limit term at ``goal`` is below the margin δ.

    Only when D(q_g) ≤ 0 (a goal the field admits keeps its limits in D). Returns the joints
    released by this call (model order).
    """
    ev = field(goal)
    if ev.D > 0 or not field.limits.labels:
        return ()
    values = field.limits.values_at(goal).tolist()
    names = tuple(dict.fromkeys(j for j, f in zip(field.limits.joints, values, strict=True) if f < field.margin))
    if names:
        field.release_joint_limits(names)
    return names


class LimitRows:
    """The rows g·μ_i ≥ α(g·(q_i − lo_i)) and −g·μ_i ≥ α(g·(hi_i − q_i)) of some joints.

    Args:
        model: The robot's Pinocchio model.
        joints: Names of 1-DoF joints with finite limits.
        gains: g per joint name (the field's joint-limit gains).
        box: The velocity box radii, or ``None``: a bound beyond a limit (α > 0) is kept
            inside 0.99·r so the rows stay feasible with the box.
    """

    def __init__(
        self, model: pin.Model, joints: Collection[str], gains: Mapping[str, float], box: np.ndarray | None
    ) -> None:
        ids = sorted(model.getJointId(j) for j in joints)
        self.joints = frozenset(joints)
        self.iq = np.array([model.idx_qs[j] for j in ids], dtype=int)
        self.iv = np.array([model.idx_vs[j] for j in ids], dtype=int)
        self.lo = np.asarray(model.lowerPositionLimit)[self.iq]
        self.hi = np.asarray(model.upperPositionLimit)[self.iq]
        self.g = np.array([gains[model.names[j]] for j in ids], dtype=float)
        k = len(ids)
        self.n_rows = 2 * k
        self.A = np.zeros((2 * k, model.nv))
        self.A[np.arange(k), self.iv] = self.g
        self.A[k + np.arange(k), self.iv] = -self.g
        self.A.flags.writeable = False
        self._cap = 0.99 * self.g * box[self.iv] if box is not None else np.full(k, math.inf)

    def bounds(self, q: np.ndarray, alpha: Callable[[float], float]) -> np.ndarray:
        """The right-hand sides b (lower rows, then upper rows) at ``q``."""
        f = np.concatenate([self.g * (q[self.iq] - self.lo), self.g * (self.hi - q[self.iq])])
        b = np.array([float(alpha(x)) for x in f.tolist()])
        return np.minimum(b, np.concatenate([self._cap, self._cap]))

    def clip(self, u: np.ndarray, q: np.ndarray, alpha: Callable[[float], float]) -> np.ndarray:
        """``u`` with no joint moving towards its limit faster than its rows allow.

        Never asks for motion (zero stays zero); a failing α forbids motion towards the limits.
        """
        try:
            b = self.bounds(q, alpha)
            if not np.all(np.isfinite(b)):
                raise ValueError("non-finite alpha")
        except Exception:
            b = np.zeros(self.n_rows)
        k = self.iv.size
        lower = np.minimum(b[:k] / self.g, 0.0)
        upper = np.maximum(-b[k:] / self.g, 0.0)
        out = np.array(u, dtype=float, copy=True)
        out[self.iv] = np.clip(out[self.iv], lower, upper)
        return out
