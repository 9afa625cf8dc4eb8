"""Shared pieces of the paper's scenarios (point robot, planar arm, drones).

Every scenario module (:mod:`.point`, :mod:`.planar_arm`, :mod:`.drones`) builds a
:class:`PaperScenario` from the public API only (robot, scene, distance field, the CBF-QP
and CCBF-QP controllers, the nominal controller, start and goal) and exposes
``scenario(**kw) -> PaperScenario`` and ``run(circulation, **kw) -> Trajectory``.

:func:`outcome_row` / :func:`outcome_table` turn trajectories into the outcome table of
``docs/paper.md`` (status, time to goal, min D, min distance, final error, wall time).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ..control.filter import CCBFController
from ..field import DistanceField
from ..nominal import GoalPotential
from ..robot import Robot
from ..scene import Scene
from ..simulate import Trajectory, simulate

__all__ = ["DemoScenario", "PaperScenario", "outcome_row", "outcome_table"]


@dataclass
class PaperScenario:
    """One of the paper's experiments, ready to simulate.

    Attributes:
        name:
            Short name (``"point"``, ``"planar_arm"``, ``"drones"``).
        robot, scene, field:
            The robot, its obstacles and the distance field D(q).
        ccbf, cbf:
            CCBF-QP (paper eq. 2, with the circulation row) and CBF-QP (eq. 1) controllers on
            the same field, with the same α, Ω and input constraints.
        nominal:
            u_d(q) = −∇V(q).
        q0, goal:
            Start and goal configurations.
        dt, duration:
            Default Euler step and horizon of :meth:`run`.
        sim_options:
            Other default keyword arguments of :func:`~ccbf_manip.simulate.simulate`
            (goal tolerance, stuck detection).
        notes:
            Free-form facts about the set-up (parameter choices, conventions) for docs.
    """

    name: str
    robot: Robot
    scene: Scene
    field: DistanceField
    ccbf: CCBFController
    cbf: CCBFController
    nominal: GoalPotential
    q0: np.ndarray
    goal: np.ndarray
    dt: float
    duration: float
    # dataclasses.field: the attribute ``field`` above shadows the name in the class body
    sim_options: dict[str, Any] = dataclasses.field(default_factory=dict)
    notes: dict[str, Any] = dataclasses.field(default_factory=dict)

    def controller(self, circulation: bool = True) -> CCBFController:
        """The CCBF-QP controller (``circulation=True``) or the CBF-QP one."""
        return self.ccbf if circulation else self.cbf

    def run(
        self,
        circulation: bool = True,
        *,
        q0: np.ndarray | None = None,
        dt: float | None = None,
        duration: float | None = None,
        **options: Any,
    ) -> Trajectory:
        """Simulate q̇ = u(q) from ``q0`` (default: the scenario's start).

        Extra keyword arguments override :attr:`sim_options` and are passed to
        :func:`~ccbf_manip.simulate.simulate`.
        """
        ctrl = self.controller(circulation)
        ctrl.reset()  # a run does not depend on earlier runs (cold QP start, fresh policy)
        opts = {**self.sim_options, **options}
        traj = simulate(
            ctrl,
            self.nominal,
            self.q0 if q0 is None else np.asarray(q0, dtype=float),
            dt=self.dt if dt is None else dt,
            duration=self.duration if duration is None else duration,
            goal=self.goal,
            **opts,
        )
        traj.meta.update({"scenario": self.name, "circulation": bool(circulation)})
        return traj


@dataclass
class DemoScenario(PaperScenario):
    """A goal-reaching scenario built from a scene file (see the module docstring).

    Adds to :class:`PaperScenario`: ``title``, ``description``,
    ``viewer_options`` (camera, frame) and ``source`` (the file).
    """

    title: str = ""
    description: str = ""
    viewer_options: dict[str, Any] = dataclasses.field(default_factory=dict)
    source: Path | None = None

    def run(
        self, circulation: bool = True, *, progress: bool = False, callback: Callable | None = None, **options: Any
    ) -> Trajectory:
        """Simulate from the start; ``progress=True`` shows a tqdm bar (simulated time)."""
        bar = None
        cb = callback
        if progress:
            from tqdm import tqdm

            duration = options.get("duration") or self.duration
            bar = tqdm(
                total=round(duration, 2),
                desc=("CCBF-QP" if circulation else "CBF-QP ") + f" {self.name}",
                unit="s",
                leave=False,
                disable=None,
                bar_format="{l_bar}{bar}| {n:.1f}/{total:.0f} s sim [{elapsed}]",
            )

            def cb(k, t, q, u, info):
                if k % 25 == 0:
                    bar.n = round(t, 2)
                    bar.refresh()
                if callback is not None:
                    callback(k, t, q, u, info)

        try:
            traj = super().run(circulation, callback=cb, **options)
        finally:
            if bar is not None:
                bar.close()
        traj.meta["label"] = "CCBF-QP" if circulation else "CBF-QP"
        return traj


def outcome_row(label: str, traj: Trajectory) -> dict[str, Any]:
    """One row of the outcome table (see :func:`outcome_table`)."""
    s = traj.summary()
    return {
        "run": label,
        "status": s["status"],
        "time_to_goal": s["time_to_goal"],
        "min_D": s["min_D"],
        "min_distance": s["min_distance"],
        "final_error": s["final_error"],
        "wall_time": s["wall_time"],
        "steps": int(traj.t.size),
    }


def _fmt(v: Any, spec: str) -> str:
    if v is None:
        return "—"
    if isinstance(v, float) and not np.isfinite(v):
        return "—"
    return format(v, spec) if isinstance(v, (int, float, np.floating)) else str(v)


def outcome_table(rows: Sequence[dict[str, Any]]) -> str:
    """Markdown table of outcomes, one row per run.

    Columns: run, status, time to goal (s), min D, min distance (m), final error, wall time (s),
    steps.
    """
    head = "| run | status | time to goal (s) | min D | min distance (m) | final ‖q − q_g‖ | wall time (s) | steps |"
    sep = "|---|---|---:|---:|---:|---:|---:|---:|"
    lines = [head, sep]
    for r in rows:
        lines.append(
            f"| {r['run']} | {r['status']} | {_fmt(r['time_to_goal'], '.2f')} | {_fmt(r['min_D'], '.4f')} | "
            f"{_fmt(r['min_distance'], '.4f')} | {_fmt(r['final_error'], '.4f')} | {_fmt(r['wall_time'], '.2f')} | "
            f"{r['steps']} |"
        )
    return "\n".join(lines)
