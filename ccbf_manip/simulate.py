"""Closed-loop simulation of q̇ = u (paper Assumption 1-8).

:func:`simulate` integrates the filtered command with ``pinocchio.integrate`` (explicit
Euler on the configuration manifold, with a guarded step that is halved where a full
step would cross D = 0; see ``max_halvings``) and classifies the outcome:

* ``"reached"`` — ‖q ⊖ q_g‖ < ``goal_tolerance``;
* ``"stuck"`` — ‖u‖ < ``stuck_speed`` for ``stuck_time`` seconds away from the goal:
  a spurious equilibrium (paper Theorem 3);
* ``"timeout"`` — neither within ``duration``.

Moving obstacles: ``obstacle_motion={"ball": fn}`` with ``fn(t) -> (pose, twist)``
moves obstacle ``"ball"`` of the controller's scene (``controller.field.scene``) to ``pose``
with world twist ``twist`` ([v; ω] or 3 linear components, :meth:`Scene.set_pose`) before
each filter call at time t. The filter sees the twist through ∂D/∂t; the
:class:`Trajectory` records the poses (``obstacle_poses``, also ``meta["obstacle_poses"]``
as the viewer and ``save_html`` read it) and twists (``meta["obstacle_velocities"]``).
"""

from __future__ import annotations

import time
import warnings
from collections import Counter
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import pinocchio as pin

__all__ = ["ObstacleMotion", "Trajectory", "simulate"]

#: ``fn(t) -> (pose, twist)``: an obstacle's pose (anything :func:`~ccbf_manip.scene.poses.as_se3`
#: accepts) and world twist ([v; ω] or 3 linear components) at time t.
ObstacleMotion = Callable[[float], tuple[Any, Any]]


@dataclass
class Trajectory:
    """A recorded closed-loop run.

    Attributes:
        t, q, u, u_nominal, D, min_distance:
            Time stamps (K,), configurations (K, nq), commands (K, nv), nominal commands,
            D(q) and the true minimum geometric distance at each step.
        closest:
            Label of the smallest F_i at each step.
        filter_status:
            ``FilterInfo.status`` at each step.
        status:
            ``"reached"``, ``"stuck"`` or ``"timeout"``.
        time_to_goal:
            Time at which the goal was reached (None otherwise).
        final_error:
            ‖q ⊖ q_g‖ at the end.
        wall_time:
            Seconds spent simulating.
    """

    t: np.ndarray
    q: np.ndarray
    u: np.ndarray
    u_nominal: np.ndarray
    D: np.ndarray
    min_distance: np.ndarray
    closest: list[str]
    filter_status: list[str]
    status: str
    time_to_goal: float | None
    final_error: float
    wall_time: float
    goal: np.ndarray | None = None
    meta: dict = field(default_factory=dict)

    @property
    def obstacle_poses(self) -> list[dict[str, np.ndarray]] | None:
        """Per step ``{name: 4×4 pose}`` of the moved obstacles (``meta["obstacle_poses"]``), or None."""
        return self.meta.get("obstacle_poses")

    def summary(self) -> dict:
        """Status, time to goal, min D, min distance, final error, wall time, statuses."""
        return {
            "status": self.status,
            "time_to_goal": self.time_to_goal,
            "min_D": float(np.min(self.D)) if self.D.size else float("nan"),
            "min_distance": float(np.min(self.min_distance)) if self.min_distance.size else float("nan"),
            "final_error": self.final_error,
            "wall_time": self.wall_time,
            "filter_status": dict(Counter(self.filter_status)),
        }


def simulate(
    controller,
    nominal: Callable[[np.ndarray], np.ndarray],
    q0: np.ndarray,
    *,
    dt: float = 0.01,
    duration: float = 20.0,
    goal: np.ndarray | None = None,
    goal_tolerance: float = 1e-2,
    stuck_speed: float = 1e-3,
    stuck_time: float = 1.0,
    stop_at_goal: bool = True,
    callback: Callable | None = None,
    max_halvings: int = 4,
    obstacle_motion: Mapping[str, ObstacleMotion] | None = None,
) -> Trajectory:
    """Integrate q̇ = u(q), u = controller.filter(q, nominal(q)).

    Args:
        controller:
            A :class:`~ccbf_manip.control.filter.CCBFController` (anything with ``filter`` and
            ``robot``).
        nominal:
            u_d(q); its ``goal`` attribute is used when ``goal`` is not given.
        q0:
            Initial configuration.
        dt:
            Euler step (s).
        duration:
            Horizon (s).
        goal:
            Goal configuration of the outcome (default: ``nominal.goal``, if any).
        stop_at_goal:
            End the run when the goal is reached.
        goal_tolerance:
            Outcome threshold ‖q ⊖ q_g‖ of "reached" (see the module docstring).
        stuck_speed:
            Outcome threshold: speeds below it count as standing still (module docstring).
        stuck_time:
            Outcome threshold: standing still this long away from the goal is "stuck" (s).
        callback:
            Called as ``callback(k, t, q, u, info)`` after each step (e.g. a viewer).
        max_halvings:
            Guarded Euler step. The barrier row holds in continuous time; a full Euler step
            can still cross D = 0 where N turns quickly (softmin creases: N alternating
            between two nearly active terms). When a step could reach the boundary
            (D < 4·‖∇D‖·‖u‖·h), D is evaluated at the end point; if it is negative and below
            D(q), the step h is halved (up to ``max_halvings`` times, h ≥ dt/2^max_halvings)
            and the controller is re-run from the intermediate point at the next iteration.
            ``0`` is plain fixed-step Euler.
        obstacle_motion:
            ``{name: fn}``, ``fn(t) -> (pose, twist)``: obstacles moved before each filter call
            (module docstring). Unknown names raise ``ValueError`` before the run.
    """
    if not (dt > 0 and duration > 0):
        raise ValueError(f"dt and duration must be > 0, got dt={dt}, duration={duration}")
    robot = controller.robot
    model = robot.model
    q = robot.check_configuration(q0, name="q0").copy()
    goal = getattr(nominal, "goal", None) if goal is None else np.asarray(goal, dtype=float)
    if goal is not None and getattr(controller, "circulation", False):
        try:
            controller.check_assumptions(goal=goal)
        except ValueError as exc:
            warnings.warn(f"simulate: {exc}", RuntimeWarning, stacklevel=2)
    motion = _check_motion(controller, obstacle_motion)
    poses: list[dict[str, np.ndarray]] = []
    twists: list[dict[str, np.ndarray]] = []
    T, Q, U, UD, DD, MD, CL, FS = [], [], [], [], [], [], [], []
    status, t_goal = "timeout", None
    slow_time, t, k = 0.0, 0.0, 0
    start = time.perf_counter()
    while True:
        err = float(np.linalg.norm(pin.difference(model, goal, q))) if goal is not None else np.inf
        if goal is not None and err < goal_tolerance and t_goal is None:
            t_goal = t
            status = "reached"
        if motion:
            _move_obstacles(controller.field.scene, motion, t, poses, twists)
        ud = np.asarray(nominal(q), dtype=float)
        u, info = controller.filter(q, ud)
        ev = info.evaluation
        T.append(t)
        Q.append(q.copy())
        U.append(u)
        UD.append(ud)
        DD.append(info.D)
        MD.append(ev.min_distance if ev is not None else np.nan)
        CL.append(ev.closest if ev is not None else "")
        FS.append(str(info.status))
        if callback is not None:
            callback(k, t, q, u, info)
        if status == "reached" and stop_at_goal:
            break
        if t >= duration - 1e-9 * dt:
            break
        h = min(dt, duration - t)
        q_next, h = _guarded_step(controller, model, q, u, info, h, dt / 2.0 ** max(0, int(max_halvings)))
        slow_time = slow_time + h if np.linalg.norm(u) < stuck_speed else 0.0
        if slow_time >= stuck_time - 1e-9 * dt and status != "reached":
            status = "stuck"
            break
        q, t, k = q_next, t + h, k + 1
    final = float(np.linalg.norm(pin.difference(model, goal, q))) if goal is not None else float("nan")
    meta = {"obstacle_poses": poses, "obstacle_velocities": twists} if motion else {}
    return Trajectory(
        t=np.array(T),
        q=np.array(Q),
        u=np.array(U),
        u_nominal=np.array(UD),
        D=np.array(DD),
        min_distance=np.array(MD),
        closest=CL,
        filter_status=FS,
        status=status,
        time_to_goal=t_goal,
        final_error=final,
        wall_time=time.perf_counter() - start,
        goal=goal,
        meta=meta,
    )


def _check_motion(controller, obstacle_motion: Mapping[str, ObstacleMotion] | None) -> dict[str, ObstacleMotion]:
    """The ``obstacle_motion`` mapping, checked against the controller's scene."""
    if not obstacle_motion:
        return {}
    scene = getattr(getattr(controller, "field", None), "scene", None)
    if scene is None:
        raise ValueError("obstacle_motion: the controller's distance field has no scene")
    for name, fn in obstacle_motion.items():
        if name not in scene:
            raise ValueError(f"obstacle_motion: no obstacle named {name!r} in the scene; known: {scene.names}")
        if not callable(fn):
            raise ValueError(f"obstacle_motion[{name!r}] must be a callable t -> (pose, twist)")
    return dict(obstacle_motion)


def _move_obstacles(scene, motion: Mapping[str, ObstacleMotion], t: float, poses: list, twists: list) -> None:
    """Apply ``fn(t) -> (pose, twist)`` of every moved obstacle; record what was applied."""
    for name, fn in motion.items():
        pose, twist = fn(t)
        scene.set_pose(name, pose, velocity=twist)
    poses.append({name: scene[name].pose.homogeneous.copy() for name in motion})
    twists.append({name: scene[name].velocity.copy() for name in motion})


def _guarded_step(controller, model, q, u, info, h: float, h_min: float):
    """One Euler step q ⊕ u·h, halved while it would cross into D < min(D(q), 0)."""
    q_next = pin.integrate(model, q, u * h)
    D0 = info.D
    gnorm = float(np.linalg.norm(info.evaluation.gradient)) if info.evaluation is not None else 0.0
    if not (np.isfinite(D0) and D0 < 4.0 * gnorm * float(np.linalg.norm(u)) * h):
        return q_next, h
    while h > h_min * (1 + 1e-9):
        D1 = controller.field.evaluate(q_next, full_jacobian=False).D
        if not (D1 < 0.0 and D1 < D0):
            break
        h *= 0.5
        q_next = pin.integrate(model, q, u * h)
    return q_next, h
