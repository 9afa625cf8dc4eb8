"""Nominal controllers u_d(q) = −∇V(q) (paper Assumption 1-4).

:class:`GoalPotential` implements the paper's separable potential ::

    V(q) = Σ_i c_i |e_i|^p,    e = q ⊖ q_g,
    u_d,i = −c_i p |e_i|^(p−1) sign(e_i),

(§V-A uses c = 0.4, p = 1.5) and, with ``power=2, gain=0.5``, the quadratic
V = ½‖e‖² of §V-B (u_d = −e). e is computed with ``pinocchio.difference`` when a
robot is given, so continuous joints and other Lie groups are handled.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import pinocchio as pin

__all__ = ["GoalPotential"]


class GoalPotential:
    """u_d = −∇V for V = Σ c·|q_i − q_g,i|^p, optionally saturated.

    Args:
        goal:
            q_g (size nq).
        gain:
            c (scalar or per joint), > 0.
        power:
            p ≥ 1. p = 2 with gain 0.5 is the quadratic potential ½‖e‖².
        saturation:
            If given, u_d is scaled down so that ‖u_d‖∞ ≤ saturation.
        robot:
            Use ``pinocchio.difference`` on the robot's model for e (needed when nq ≠ nv).
    """

    def __init__(
        self,
        goal: np.ndarray,
        *,
        gain: float | Sequence[float] = 0.5,
        power: float = 2.0,
        saturation: float | None = None,
        robot=None,
    ) -> None:
        goal = np.asarray(goal, dtype=float)
        if goal.ndim != 1 or not np.all(np.isfinite(goal)):
            raise ValueError(f"goal must be a finite vector, got {goal}")
        if robot is not None and goal.shape != (robot.nq,):
            raise ValueError(f"goal has shape {goal.shape}, expected ({robot.nq},)")
        if not power >= 1.0:
            raise ValueError(f"power p must be >= 1 (V differentiable), got {power}")
        gain_arr = np.asarray(gain, dtype=float)
        if np.any(~np.isfinite(gain_arr)) or np.any(gain_arr <= 0):
            raise ValueError(f"gain must be > 0, got {gain}")
        if saturation is not None and not saturation > 0:
            raise ValueError(f"saturation must be > 0, got {saturation}")
        self.goal = goal
        self.gain = gain_arr
        self.power = float(power)
        self.saturation = saturation
        self.robot = robot

    def error(self, q: np.ndarray) -> np.ndarray:
        """E = q ⊖ q_g (tangent vector)."""
        if self.robot is not None:
            return pin.difference(self.robot.model, self.goal, np.asarray(q, dtype=float))
        return np.asarray(q, dtype=float) - self.goal

    def potential(self, q: np.ndarray) -> float:
        """V(q)."""
        e = self.error(q)
        return float(np.sum(self.gain * np.abs(e) ** self.power))

    def __call__(self, q: np.ndarray) -> np.ndarray:
        """u_d(q) = −∇V(q)."""
        e = self.error(q)
        u = -self.gain * self.power * np.abs(e) ** (self.power - 1.0) * np.sign(e)
        if self.saturation is not None:
            m = np.max(np.abs(u)) if u.size else 0.0
            if m > self.saturation:
                u = u * (self.saturation / m)
        return u
