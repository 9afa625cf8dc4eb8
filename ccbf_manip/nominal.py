"""Nominal controllers: goal potentials u_d(q) = −∇V(q) (paper Assumption 1-4) and a path follower.

:class:`GoalPotential` implements the paper's separable potential ::

    V(q) = Σ_i c_i |e_i|^p,    e = q ⊖ q_g,
    u_d,i = −c_i p |e_i|^(p−1) sign(e_i),

(§V-A uses c = 0.4, p = 1.5) and, with ``power=2, gain=0.5``, the quadratic
V = ½‖e‖² of §V-B (u_d = −e). e is computed with ``pinocchio.difference`` when a
robot is given, so continuous joints and other Lie groups are handled.

:class:`PathFollower` follows a joint-space path (an OMPL plan or any waypoint list): by
progress along it (what a safety filter needs: the reference waits while the filter holds the
robot back) or by time.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import pinocchio as pin

__all__ = ["GoalPotential", "PathFollower"]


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


class PathFollower:
    """u_d that follows a joint-space path (planner output or any waypoint list).

    The path is the piecewise-geodesic interpolation of ``waypoints`` (``pinocchio.interpolate``
    between consecutive ones), time-parametrised by ``times`` or, if not given, at the constant
    joint-space ``speed``. Two ways to use it:

    * ``follower(q)`` — **progress tracking** (what :func:`~ccbf_manip.simulate` and a safety
      filter need): the follower keeps its own progress s along the path (arc length, never
      decreasing), advanced to the point of the path closest to q within ``window`` ahead of it,
      and steers to the path point ``lookahead`` further on:
      u_d = gain · (q_ref ⊖ q), scaled so that ‖u_d‖∞ ≤ ``max_speed``. When the filter holds the
      robot back (an obstacle on the path), the reference waits instead of running away; near
      the end it is the goal potential of the last waypoint.
    * ``follower(q, t)`` — **time tracking** of the time-parametrised path: feed-forward
      velocity of the path at t plus ``gain`` · (q_ref(t) ⊖ q), with the same cap.

    Args:
        waypoints:
            (K, nq) configurations, K ≥ 1 (one waypoint: hold it).
        robot:
            The robot (:class:`~ccbf_manip.robot.Robot`): Lie-group interpolation and differences.
        times:
            Keyword-only, (K,) strictly increasing time stamps starting at 0 (s); default
            arc length / ``speed``.
        speed:
            Joint-space speed of the default time parametrisation (rad/s, > 0).
        gain:
            Proportional gain (1/s, > 0).
        lookahead:
            Arc length (rad) from the progress point to the progress-tracking reference (≥ 0).
        window:
            How far ahead of the current progress the projection may jump (rad, > 0): a path
            that passes near itself is not short-cut.
        max_speed:
            ‖u_d‖∞ cap (rad/s, > 0), ``None`` for none.

    Attributes:
        goal:
            The last waypoint (what :func:`~ccbf_manip.simulate` tests arrival against).
        length, duration:
            Arc length (rad) and duration (s) of the path.
        progress:
            Current arc-length progress (progress tracking).
    """

    def __init__(
        self,
        waypoints: Sequence[np.ndarray] | np.ndarray,
        robot,
        *,
        times: Sequence[float] | np.ndarray | None = None,
        speed: float = 0.5,
        gain: float = 4.0,
        lookahead: float = 0.25,
        window: float = 0.5,
        max_speed: float | None = 1.0,
    ) -> None:
        model = getattr(robot, "model", None)
        if model is None:
            raise ValueError(f"robot must be a ccbf_manip Robot (with .model), got {type(robot).__name__}")
        try:
            wp = np.array(waypoints, dtype=float)
        except (TypeError, ValueError):
            raise ValueError("waypoints must be a (K, nq) array of numbers") from None
        if wp.ndim == 1 and wp.size == robot.nq:
            wp = wp[None, :]
        if wp.ndim != 2 or wp.shape[0] < 1 or wp.shape[1] != robot.nq:
            raise ValueError(f"waypoints must have shape (K >= 1, nq = {robot.nq}), got {wp.shape}")
        if not np.all(np.isfinite(wp)):
            bad = int(np.flatnonzero(~np.all(np.isfinite(wp), axis=1))[0])
            raise ValueError(f"waypoints[{bad}] is not finite: {wp[bad]}")
        for name, value, lo in (("speed", speed, 0.0), ("gain", gain, 0.0), ("window", window, 0.0)):
            if not (np.isfinite(value) and value > lo):
                raise ValueError(f"{name} must be a finite number > 0, got {value}")
        if not (np.isfinite(lookahead) and lookahead >= 0):
            raise ValueError(f"lookahead must be a finite number >= 0, got {lookahead}")
        if max_speed is not None and not (np.isfinite(max_speed) and max_speed > 0):
            raise ValueError(f"max_speed must be > 0 or None, got {max_speed}")
        self.robot = robot
        self._model = model
        self.waypoints = wp
        seg = np.array([np.linalg.norm(pin.difference(model, wp[k], wp[k + 1])) for k in range(len(wp) - 1)])
        self._s = np.concatenate([[0.0], np.cumsum(seg)])
        self.length = float(self._s[-1])
        if times is None:
            self.times = self._s / float(speed)
        else:
            ts = np.asarray(times, dtype=float)
            if ts.shape != (len(wp),):
                raise ValueError(f"times must have one entry per waypoint ({len(wp)}), got shape {ts.shape}")
            if not (np.all(np.isfinite(ts)) and ts[0] == 0.0 and np.all(np.diff(ts) > 0)):
                raise ValueError(f"times must start at 0 and increase strictly, got {ts.tolist()}")
            self.times = ts
        self.duration = float(self.times[-1])
        self.goal = wp[-1].copy()
        self.gain = float(gain)
        self.lookahead = float(lookahead)
        self.window = float(window)
        self.max_speed = max_speed
        self.progress = 0.0

    def reset(self) -> None:
        """Progress back to the start of the path."""
        self.progress = 0.0

    def at(self, s: float) -> np.ndarray:
        """The path point at arc length ``s`` (clipped to [0, length])."""
        s = min(max(float(s), 0.0), self.length)
        k = int(np.clip(np.searchsorted(self._s, s, side="right") - 1, 0, max(len(self._s) - 2, 0)))
        if len(self._s) == 1 or self._s[k + 1] <= self._s[k]:
            return self.waypoints[min(k, len(self.waypoints) - 1)].copy()
        a = (s - self._s[k]) / (self._s[k + 1] - self._s[k])
        return pin.interpolate(self._model, self.waypoints[k], self.waypoints[k + 1], float(a))

    def reference(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        """(q_ref(t), q̇_ref(t)) of the time-parametrised path (held at the end after ``duration``)."""
        t = float(t)
        if len(self.times) == 1 or t >= self.duration:
            return self.goal.copy(), np.zeros(self.robot.nv)
        t = max(t, 0.0)
        k = int(np.searchsorted(self.times, t, side="right") - 1)
        dt = self.times[k + 1] - self.times[k]
        a = (t - self.times[k]) / dt
        step = pin.difference(self._model, self.waypoints[k], self.waypoints[k + 1])
        return pin.interpolate(self._model, self.waypoints[k], self.waypoints[k + 1], float(a)), step / dt

    def _project(self, q: np.ndarray) -> float:
        """Arc length of the path point nearest to q in [progress, progress + window]."""
        lo, hi = self.progress, min(self.progress + self.window, self.length)
        best_s, best_d = lo, np.inf
        k0 = int(np.clip(np.searchsorted(self._s, lo, side="right") - 1, 0, max(len(self._s) - 2, 0)))
        for k in range(k0, len(self._s) - 1):
            s0, s1 = self._s[k], self._s[k + 1]
            if s0 > hi:
                break
            if s1 <= s0:
                continue
            a_qk = pin.difference(self._model, self.waypoints[k], q)
            d = pin.difference(self._model, self.waypoints[k], self.waypoints[k + 1])
            a = float(np.clip(a_qk @ d / (d @ d), (max(lo, s0) - s0) / (s1 - s0), (min(hi, s1) - s0) / (s1 - s0)))
            dist = float(np.linalg.norm(a_qk - a * d))
            if dist < best_d:
                best_s, best_d = s0 + a * (s1 - s0), dist
        return best_s

    def _cap(self, u: np.ndarray) -> np.ndarray:
        if self.max_speed is not None and u.size:
            m = float(np.max(np.abs(u)))
            if m > self.max_speed:
                u = u * (self.max_speed / m)
        return u

    def __call__(self, q: np.ndarray, t: float | None = None) -> np.ndarray:
        """u_d(q) (progress tracking) or u_d(q, t) (time tracking); see the class docstring."""
        q = np.asarray(q, dtype=float)
        if q.shape != (self.robot.nq,):
            raise ValueError(f"q has shape {q.shape}, expected ({self.robot.nq},)")
        if t is not None:
            q_ref, v_ref = self.reference(t)
            return self._cap(v_ref + self.gain * pin.difference(self._model, q, q_ref))
        self.progress = max(self.progress, self._project(q))
        q_ref = self.at(self.progress + self.lookahead)
        return self._cap(self.gain * pin.difference(self._model, q, q_ref))
