"""Short look-ahead rollouts that score circulation candidates (:class:`AutoCirculation`).

At a band entry or a switch event, :class:`Lookahead` simulates, from the current q, the
closed loop q̇ = u_k(q) of a private CCBF-QP (paper eq. 2) with each candidate Ω_k held fixed,
for ``horizon`` seconds of forward Euler at ``dt``, and scores each rollout by the potential

::

    s_k = min_{0 ≤ j ≤ H} V(q_k(j·dt)) + w·V(q_k(H·dt)),

(the best V reached plus ``final_weight`` times where it ends: the best alone rewards a
rollout that dives in and then turns away; the end alone punishes a detour that has just
started; w = 1 was not tuned). A rollout that arrives (V < ½·tol²) stops and scores
−1 − (steps left), so an earlier arrival wins. The candidate with the lowest s_k is chosen
(ties: lowest index), so the choice is a deterministic function of q and the policy's state.

Horizon (measured on panda ``single``, seed 1, 40 scenes, 20 s, the entry over all
candidates): 1.5 s reaches 92.5 %, 3 s 97.5 %, 5 s 100 % — along a wrong side V often falls
for the first seconds before the arm turns away. Cost: at most ``len(candidates) · horizon/dt``
filter calls per event (6 × 500 for a 7-DoF arm; median 0.42 s per event on panda ``single``).

The private controllers share the caller's :class:`~ccbf_manip.field.DistanceField` (its
Pinocchio/Coal data are recomputed at every evaluation, so the caller's next call is
unaffected) and copy its α, β, velocity box and user rows; each has its own QP backend,
cold-started per rollout. A rollout never touches the caller's controller or policy state.
Moving obstacles are advanced during a rollout at their current world twist (constant
velocity: origin p0 + v·t, rotation exp(ω t)·R0, the :class:`~ccbf_manip.scene.Scene`
convention) and put back where they were afterwards, so a candidate is scored against where the
obstacles will be, not against the picture of the current instant (``predict_obstacles=False``
for the static picture).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np
import pinocchio as pin

__all__ = ["Lookahead"]


class Lookahead:
    """Scores candidate Ω by short fixed-Ω rollouts of the CCBF-QP.

    Args:
        nominal:
            u_d(q) used inside the rollouts (the caller's nominal controller).
        potential:
            V(q) the score uses.
        horizon:
            Simulated time per candidate (s).
        dt:
            Euler step of the rollouts (s).
        final_weight:
            w in the score (module docstring).
        goal_tolerance:
            tol: a rollout whose V falls below ½·tol² has arrived (V = ½‖q ⊖ q_g‖²: ‖q ⊖ q_g‖ < tol).
        predict_obstacles:
            Advance moving obstacles at their current twist during a rollout (module docstring).
    """

    def __init__(
        self,
        nominal: Callable[[np.ndarray], np.ndarray],
        potential: Callable[[np.ndarray], float],
        *,
        horizon: float = 5.0,
        dt: float = 0.01,
        final_weight: float = 1.0,
        goal_tolerance: float = 0.02,
        predict_obstacles: bool = True,
    ) -> None:
        if not callable(nominal) or not callable(potential):
            raise ValueError("nominal and potential must be callables of q")
        if not (horizon > 0 and dt > 0 and horizon >= dt):
            raise ValueError(f"horizon and dt must be > 0 with horizon >= dt, got {horizon}, {dt}")
        if not final_weight >= 0:
            raise ValueError(f"final_weight must be >= 0, got {final_weight}")
        self.nominal, self.potential = nominal, potential
        self.steps = round(horizon / dt)
        self.dt, self.final_weight = float(dt), float(final_weight)
        self.V_arrived = 0.5 * float(goal_tolerance) ** 2
        self.predict_obstacles = bool(predict_obstacles)
        self._ctrl: Any = None
        self.events = 0
        self.rollout_steps = 0

    def bind(self, controller: Any) -> None:
        """Take a private CCBF-QP from ``controller.rollout_copy()`` (same field, gains, box, user rows).

        The controller builds the copy, so this module never imports the filter (the filter
        imports the policies, which import this module).
        """
        self._ctrl = controller.rollout_copy()

    @property
    def bound(self) -> bool:
        """Whether :meth:`bind` has been called."""
        return self._ctrl is not None

    def _moving(self) -> list[tuple[str, pin.SE3, np.ndarray]]:
        """(name, pose, twist) of the scene's obstacles with a non-zero twist."""
        scene = getattr(self._ctrl.field, "scene", None)
        if not self.predict_obstacles or scene is None:
            return []
        return [(o.name, o.pose.copy(), np.array(o.velocity)) for o in scene if np.any(o.velocity)]

    def score(self, q: np.ndarray, omega: np.ndarray) -> float:
        """S for one candidate Ω from q (lower is better; see the module docstring)."""
        ctrl = self._ctrl
        if ctrl is None:
            raise RuntimeError("Lookahead.score: bind(controller) first (CCBFController does it)")
        moving = self._moving()
        if not moving:
            return self._score(ctrl, q, omega, [])
        scene = ctrl.field.scene
        try:
            return self._score(ctrl, q, omega, moving)
        finally:  # the caller's world is untouched
            for name, pose, twist in moving:
                scene.set_pose(name, pose, velocity=twist)

    def _advance(self, moving: list[tuple[str, pin.SE3, np.ndarray]], t: float) -> None:
        scene = self._ctrl.field.scene
        for name, pose, twist in moving:
            R = pin.exp3(twist[3:] * t) @ pose.rotation
            scene.set_pose(name, pin.SE3(R, pose.translation + twist[:3] * t), velocity=twist)

    def _score(self, ctrl: Any, q: np.ndarray, omega: np.ndarray, moving: list) -> float:
        ctrl.omega = omega  # FixedOmega, validated once per event
        ctrl.reset()
        model = ctrl.robot.model
        q = np.array(q, dtype=float)
        V = float(self.potential(q))
        best = V
        for j in range(self.steps):
            if moving:
                self._advance(moving, j * self.dt)
            u, info = ctrl.filter(q, np.asarray(self.nominal(q), dtype=float))
            if info.status == "fallback" and not np.all(np.isfinite(u)):
                return math.inf
            q = pin.integrate(model, q, u * self.dt)
            V = float(self.potential(q))
            self.rollout_steps += 1
            if V < self.V_arrived:
                return -1.0 - (self.steps - j)
            best = min(best, V)
        return best + self.final_weight * V

    def choose(self, q: np.ndarray, candidates: Sequence[np.ndarray], indices: Sequence[int]) -> tuple[int, np.ndarray]:
        """(best index among ``indices``, scores of those indices in order)."""
        self.events += 1
        sc = np.array([self.score(q, candidates[k]) for k in indices])
        return int(indices[int(np.argmin(sc))]), sc

    def __repr__(self) -> str:
        return f"Lookahead(steps={self.steps}, dt={self.dt}, final_weight={self.final_weight})"
