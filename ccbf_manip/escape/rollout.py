r"""One closed-loop rollout of one controller on one scene (what a runner task executes).

Controllers (the demos' parameters, ``ccbf_manip/scenarios/*.toml``):

* ``"cbf"`` — CBF-QP (paper eq. 1);
* ``"ccbf"`` — CCBF-QP (eq. 2) with the default Ω (:func:`ccbf_manip.default_omega`);
* ``"ccbf_auto"`` — CCBF-QP with ``omega="auto"``
  (:class:`ccbf_manip.control.policies.AutoCirculation`).

All with α(D) = −D, β(D) = 0.5 − 10 D, the URDF velocity limits, u_d = −(q − q_g) capped at
1 rad/s (V = ½‖q ⊖ q_g‖²), dt = 0.01 s, goal tolerance 0.02, stuck = ‖u‖ < 1e-3 for 1 s.
A run *penetrates* when the true minimum geometric distance of any pair drops below 0.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pinocchio as pin

import ccbf_manip as cm

from .suites import Problem, SceneSpec, build_problem

__all__ = ["CONTROLLERS", "DT", "make_controller", "run_rollout"]

#: Controller names and labels.
CONTROLLERS: dict[str, str] = {"cbf": "CBF-QP", "ccbf": "CCBF-QP", "ccbf_auto": "CCBF-QP auto"}
DT = 0.01
ALPHA = cm.LinearAlpha(1.0)
BETA = cm.LinearBeta(0.5, 10.0)


def _nominal(prob: Problem) -> cm.GoalPotential:
    return cm.GoalPotential(prob.goal, gain=0.5, power=2.0, saturation=1.0, robot=prob.robot)


def make_controller(name: str, prob: Problem, nominal: cm.GoalPotential):
    """The controller ``name`` (see :data:`CONTROLLERS`) on the scene's field."""
    opts: dict[str, Any] = {"alpha": ALPHA, "beta": BETA, "velocity_limit": "urdf"}
    n = prob.robot.nv
    if name == "cbf":
        return cm.CCBFController(prob.field, omega=cm.default_omega(n), circulation=False, **opts)
    if name == "ccbf":
        return cm.CCBFController(prob.field, omega=cm.default_omega(n), circulation=True, goal=prob.goal, **opts)
    if name == "ccbf_auto":
        return cm.CCBFController(prob.field, omega="auto", circulation=True, goal=prob.goal, **opts)
    raise ValueError(f"controller must be one of {sorted(CONTROLLERS)}, got {name!r}")


def _path_length(model: pin.Model, q: np.ndarray) -> float:
    return float(sum(np.linalg.norm(pin.difference(model, q[k], q[k + 1])) for k in range(len(q) - 1)))


def run_rollout(spec: SceneSpec | dict[str, Any], controller: str, *, duration: float | None = None) -> dict[str, Any]:
    """Simulate ``controller`` on ``spec``; a JSON-able result row.

    Keys: ``key``, ``index``, ``controller``, ``status`` (reached / stuck / timeout),
    ``penetration`` (bool), ``time_to_goal`` (s or None), ``path_length`` (joint space, rad),
    ``min_distance`` (m), ``min_D``, ``final_error``, ``steps``, ``wall_time`` (s),
    ``fallbacks`` (filter calls with status ``"fallback"``), ``switches`` (auto only).
    """
    if isinstance(spec, dict):
        spec = SceneSpec.from_dict(spec)
    prob = build_problem(spec)
    nominal = _nominal(prob)
    ctrl = make_controller(controller, prob, nominal)
    traj = cm.simulate(
        ctrl,
        nominal,
        prob.start,
        dt=DT,
        duration=spec.duration if duration is None else duration,
        goal=prob.goal,
        goal_tolerance=0.02,
        stuck_speed=1e-3,
        stuck_time=1.0,
    )
    md = float(np.nanmin(traj.min_distance)) if traj.min_distance.size else math.nan
    state = getattr(ctrl, "policy", None)
    switches = int(state.state.get("switches", 0)) if state is not None else 0
    return {
        "key": spec.key,
        "index": spec.index,
        "controller": controller,
        "status": traj.status,
        "penetration": bool(md < 0.0),
        "time_to_goal": traj.time_to_goal,
        "path_length": _path_length(prob.robot.model, traj.q),
        "min_distance": md,
        "min_D": float(np.min(traj.D)),
        "final_error": float(traj.final_error),
        "steps": int(traj.t.size),
        "wall_time": float(traj.wall_time),
        "fallbacks": int(sum(s == "fallback" for s in traj.filter_status)),
        "switches": switches,
    }
