r"""Solvability oracle: OMPL RRT-Connect in joint space on the benchmark's collision model.

A scene counts against a reactive controller only if a planner finds a path. The oracle plans
with OMPL (the ``ompl`` wheel, 2.x nanobind bindings) on exactly the collision model of the
benchmark field (:func:`~ccbf_manip.escape.suites.build_problem`): a configuration is valid when
every robot–obstacle and self pair the field uses is farther apart than the clearance
(2 cm, the δ = h ln m + 0.02 of the suites) and the joints are inside their limits.

State space: ℝⁿᵛ with coordinates v, q = q_neutral ⊕ v (``pinocchio.integrate``): for revolute
and prismatic joints v is the joint value (bounds: the joint limits), for continuous joints
(cos, sin) it is the angle in [−π, π] (the wrap-around is not modelled, so the oracle can only
miss paths, never invent one). Edges are checked every :data:`RESOLUTION` rad (joint-space
norm), which moves a link point by at most ~RESOLUTION × reach ≈ 1 cm for a 1 m arm: below
the clearance.

"Not found" within the budget is evidence, not proof, of unsolvability (RRT-Connect is only
probabilistically complete); the report lists such scenes separately.
"""

from __future__ import annotations

import time
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np
import pinocchio as pin

from .._optional import require
from .motion_check import advance_check, joint_reach, pair_rates
from .suites import CLEARANCE, Problem, SceneSpec, build_problem

__all__ = ["RESOLUTION", "OracleResult", "plan", "plan_path", "solvable"]

#: Edge validity-checking step (rad, joint-space norm).
RESOLUTION = 0.01


@dataclass
class OracleResult:
    """Outcome of one planning query.

    Attributes:
        found:
            An exact solution path was found within the budget.
        time:
            Planner wall time (s, OMPL's own measurement).
        path_length:
            Joint-space length of the path after OMPL's shortcutting (≤ 0.5 s, not part of ``time``),
            NaN when none was found.
        checks:
            Number of state-validity checks.
        start_valid, goal_valid:
            Whether start and goal pass the validity check.
    """

    found: bool
    time: float
    path_length: float
    checks: int
    start_valid: bool
    goal_valid: bool

    def to_dict(self) -> dict:
        """JSON-able dict."""
        return asdict(self)


class _Validity:
    """Validity of q = q_neutral ⊕ v: min pair distance > clearance, within joint limits."""

    def __init__(self, prob: Any, clearance: float) -> None:
        self.field = prob.field
        # pair distances alone (no Jacobian rows): ~3x cheaper than evaluate() where available
        self._distances = getattr(prob.field, "pair_distances", None)
        self.model = prob.robot.model
        self.neutral = pin.neutral(self.model)
        self.lower, self.upper = prob.robot.lower, prob.robot.upper
        self.clearance = clearance
        self.n = prob.robot.nv
        self.checks = 0

    def to_q(self, v: np.ndarray) -> np.ndarray:
        return pin.integrate(self.model, self.neutral, v)

    def q_valid(self, q: np.ndarray) -> bool:
        self.checks += 1
        if not (np.all(q >= self.lower - 1e-9) and np.all(q <= self.upper + 1e-9)):
            return False
        if self._distances is not None:
            d = self._distances(q)
            return bool(d.size == 0 or float(np.min(d)) > self.clearance)
        return bool(self.field.evaluate(q, full_jacobian=False).min_distance > self.clearance)

    def slack(self, v: np.ndarray) -> np.ndarray | None:
        """Pair distances − clearance at q_neutral ⊕ v (``None`` outside the joint limits); one check."""
        q = self.to_q(v)
        self.checks += 1
        if not (np.all(q >= self.lower - 1e-9) and np.all(q <= self.upper + 1e-9)):
            return None
        if self._distances is not None:
            return np.asarray(self._distances(q), dtype=float) - self.clearance
        return np.array([float(self.field.evaluate(q, full_jacobian=False).min_distance) - self.clearance])

    def __call__(self, state) -> bool:
        return self.q_valid(self.to_q(np.array([state[i] for i in range(self.n)])))


def _certified_validator(ob: Any, si: Any, check: _Validity, rates: np.ndarray, n: int) -> Any:
    """An OMPL motion validator that walks edges by :func:`~.motion_check.advance_check`."""

    class _Certified(ob.MotionValidator):
        def checkMotion(self, s1, s2) -> bool:
            a = np.array([s1[i] for i in range(n)])
            b = np.array([s2[i] for i in range(n)])
            return advance_check(check.slack, a, b, rates, RESOLUTION)

    return _Certified(si)


def _bounds(prob: Any, to_v) -> tuple[np.ndarray, np.ndarray]:
    model = prob.robot.model
    lo, hi = np.full(model.nv, -np.pi), np.full(model.nv, np.pi)
    for j in range(1, model.njoints):
        iq, iv = model.idx_qs[j], model.idx_vs[j]
        if model.nqs[j] == 1 and model.nvs[j] == 1:
            a, b = model.lowerPositionLimit[iq], model.upperPositionLimit[iq]
            if np.isfinite(a) and np.isfinite(b) and b - a < 1e9:
                lo[iv], hi[iv] = a, b
    return lo, hi


def plan(prob: Problem, *, time_limit: float = 3.0, clearance: float = CLEARANCE, seed: int | None = 0) -> OracleResult:
    """Plan from ``prob.start`` to ``prob.goal`` with RRT-Connect for at most ``time_limit`` s.

    See :func:`plan_path` (which also returns the path) for the parameters.
    """
    return plan_path(prob, time_limit=time_limit, clearance=clearance, seed=seed)[0]


def plan_path(
    prob: Any,
    *,
    time_limit: float = 3.0,
    clearance: float = CLEARANCE,
    seed: int | None = 0,
    max_checks: int | None = None,
    planner_range: float | None = None,
    certified_edges: bool = True,
) -> tuple[OracleResult, np.ndarray | None]:
    """RRT-Connect from ``prob.start`` to ``prob.goal``: the result and the shortcut path (K, nq) or None.

    Args:
        prob:
            A built problem: ``robot``, ``field``, ``start``, ``goal`` (a suite scene,
            :func:`~ccbf_manip.escape.suites.build_problem`, or an MBM problem).
        time_limit:
            Planner budget (s).
        max_checks:
            Also stop after this many state-validity checks: a budget that does not depend on how
            loaded the machine is (the time limit alone gives a busy machine fewer tries).
        clearance:
            Minimum pair distance of a valid state (m).
        planner_range:
            RRT-Connect's maximum extension (rad, joint-space norm); ``None``: OMPL's default
            (a fifth of the space's extent, ≈ 3 rad for a 7-joint arm).
        certified_edges:
            Check edges by conservative advancement (:mod:`~ccbf_manip.escape.motion_check`:
            steps of max(certified by the clearance, :data:`RESOLUTION`)) instead of OMPL's
            fixed :data:`RESOLUTION` steps; off (or a robot with joints other than revolute
            and prismatic): OMPL's discrete check.
        seed:
            OMPL's random seed (set for the process before the first query only; OMPL ignores
            later calls), ``None`` to leave it.
    """
    if not time_limit > 0:
        raise ValueError(f"time_limit must be > 0, got {time_limit}")
    require("ompl", extra="escape", needed_by="the OMPL oracle (ccbf_manip.escape.oracle)")
    from ompl import base as ob
    from ompl import geometric as og
    from ompl import util as ou

    ou.setLogLevel(ou.LogLevel.LOG_NONE)
    if seed is not None:
        _seed_once(ou, int(seed))
    check = _Validity(prob, clearance)
    model = prob.robot.model
    v_start = pin.difference(model, check.neutral, prob.start)
    v_goal = pin.difference(model, check.neutral, prob.goal)
    start_ok, goal_ok = check.q_valid(prob.start), check.q_valid(prob.goal)
    if not (start_ok and goal_ok):
        return OracleResult(False, 0.0, float("nan"), check.checks, start_ok, goal_ok), None
    n = model.nv
    space = ob.RealVectorStateSpace(n)
    bounds = ob.RealVectorBounds(n)
    lo, hi = _bounds(prob, None)
    for i in range(n):
        bounds.setLow(i, float(min(lo[i], v_start[i], v_goal[i])))
        bounds.setHigh(i, float(max(hi[i], v_start[i], v_goal[i])))
    space.setBounds(bounds)
    ss = og.SimpleSetup(space)
    ss.setStateValidityChecker(check)
    si = ss.getSpaceInformation()
    si.setStateValidityCheckingResolution(RESOLUTION / space.getMaximumExtent())
    # held objects are robot geometry outside collision_model: no certificate for them
    certify = certified_edges and not getattr(prob.robot, "attached", None)
    reach = joint_reach(model, prob.robot.collision_model) if certify else None
    if reach is not None:
        rates = pair_rates(prob.field, model) if check._distances is not None else None
        validator = _certified_validator(ob, si, check, reach if rates is None else rates, n)
        si.setMotionValidator(validator)
    start, goal = space.allocState(), space.allocState()
    for i in range(n):
        start[i] = float(v_start[i])
        goal[i] = float(v_goal[i])
    ss.setStartAndGoalStates(start, goal)
    planner = og.RRTConnect(si)
    if planner_range is not None:
        if not planner_range > 0:
            raise ValueError(f"planner_range must be > 0, got {planner_range}")
        planner.setRange(float(planner_range))
    ss.setPlanner(planner)
    if max_checks is None:
        ss.solve(float(time_limit))
    else:
        budget = int(max_checks)
        ss.solve(
            ob.plannerOrTerminationCondition(
                ob.timedPlannerTerminationCondition(float(time_limit)),
                ob.PlannerTerminationCondition(lambda: check.checks >= budget),
            )
        )
    found = bool(ss.haveExactSolutionPath())
    elapsed = float(ss.getLastPlanComputationTime())
    length = float("nan")
    path = None
    if found:  # shortcut the path (not counted in the planning time) for a comparable length
        ss.simplifySolution(min(0.5, float(time_limit)))
        sol = ss.getSolutionPath()
        length = float(sol.length())
        states = [sol.getState(k) for k in range(sol.getStateCount())]
        path = np.array([check.to_q(np.array([st[i] for i in range(n)])) for st in states])
    return OracleResult(found, elapsed, length, check.checks, start_ok, goal_ok), path


_SEEDED: list[int] = []


def _seed_once(ou, seed: int) -> None:
    if not _SEEDED:
        ou.RNG.setSeed(max(1, seed))
        _SEEDED.append(seed)


def solvable(spec: SceneSpec, *, time_limit: float = 3.0, clearance: float = CLEARANCE) -> OracleResult:
    """Build ``spec`` and :func:`plan` it (what a runner task calls)."""
    t0 = time.perf_counter()
    res = plan(build_problem(spec), time_limit=time_limit, clearance=clearance)
    if not np.isfinite(res.time):
        res.time = time.perf_counter() - t0
    return res
