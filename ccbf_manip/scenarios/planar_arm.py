r"""The 4-DoF planar manipulator of the paper (§V-A, Figs. 2–4).

Set-up, parameter by parameter as printed in the paper:

* robot ``planar_4dof``: four revolute joints about z, links 0.70 m × 0.15 m, joint limits
  ±360° (joint 1) and ±120° (joints 2–4);
* obstacle: a circle of radius 0.5 m centred at (1.5, 1.3) m, modelled as a long
  :class:`~ccbf_manip.scene.Cylinder` with axis z (the arm lives in the plane z = 0);
* F_i: the **squared** link–circle distances (m², ``squared=True``) and the joint-limit
  terms 0.02·(q_i − q_min,i), 0.02·(q_max,i − q_i) with q in degrees, i.e. a gain of
  0.02·180/π per radian; m = 4 + 8 = 12;
* softmin h = 0.04, margin δ = 0.15; α(D) = −0.5 D, β(D) = 0.6 − 2.25 D;
* V(q) = Σ 0.4·|q_i − q_g,i|^1.5 (:class:`~ccbf_manip.nominal.GoalPotential`
  ``gain=0.4, power=1.5``); |u_i| ≤ 1 (the A μ ≥ b rows, ``velocity_limit=1.0``);
* from the horizontal configuration q = 0 to the vertical one q_g = (π/2, 0, 0, 0).

Sign convention (see ``docs/paper.md``)
---------------------------------------
The paper defines N = ∇D/‖∇D‖ (D grows along N, i.e. N points away from the obstacle)
and T = ΩN, and so does this toolkit. Under exactly these definitions the Ω *printed* in
the paper (:func:`~ccbf_manip.omega.paper_arm_omega`) does **not** reach the goal in our
reproduction: the arm keeps circulating around the C-space obstacle (``"timeout"``, final
error ≈ 2.5 rad after 60 s and after 200 s). Its negative −Ω (= Ωᵀ, also skew-symmetric and
orthonormal; it is what one gets by reading the row vector Tᵀ as NᵀΩ) reaches the goal.
The scenario therefore defaults to ``omega="negated"`` (−Ω); ``omega="printed"`` gives the
literal matrix. A change of world handedness cannot explain the difference: mirroring
the world maps q ↦ −q, N ↦ −N, μ ↦ −μ and leaves Tᵀμ unchanged.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from ..control.filter import CCBFController
from ..control.gains import LinearAlpha, LinearBeta
from ..field import DistanceField
from ..nominal import GoalPotential
from ..omega import check_omega, paper_arm_omega
from ..robot import load_robot
from ..scene import Cylinder, Scene
from ..simulate import Trajectory
from .paper import PaperScenario

__all__ = [
    "CIRCLE_CENTER",
    "CIRCLE_RADIUS",
    "JOINT_LIMIT_GAIN",
    "Q_GOAL",
    "Q_START",
    "arm_omega",
    "joint_positions",
    "run",
    "scenario",
]

CIRCLE_CENTER = (1.5, 1.3)
CIRCLE_RADIUS = 0.5
Q_START = np.zeros(4)
Q_GOAL = np.array([math.pi / 2, 0.0, 0.0, 0.0])
#: 0.02 per degree, expressed per radian.
JOINT_LIMIT_GAIN = 0.02 * 180.0 / math.pi
LINK_LENGTH = 0.70


def arm_omega(omega: str | np.ndarray = "negated") -> np.ndarray:
    """Ω for the arm.

    ``"negated"`` (−Ω of the paper, the convergent default), ``"printed"`` (the paper's matrix
    as printed) or an explicit 4 × 4 matrix.
    """
    if isinstance(omega, str):
        if omega == "printed":
            return paper_arm_omega()
        if omega == "negated":
            return -paper_arm_omega()
        raise ValueError(f"omega must be 'negated', 'printed' or a 4x4 matrix, got {omega!r}")
    return check_omega(omega, 4)


def scenario(
    *,
    omega: str | np.ndarray = "negated",
    dt: float = 0.01,
    duration: float = 40.0,
) -> PaperScenario:
    """Build the §V-A experiment (see the module docstring for every parameter).

    Args:
        omega:
            See :func:`arm_omega`.
        dt:
            Default Euler step (s) of :meth:`PaperScenario.run`.
        duration:
            Default horizon (s) of :meth:`PaperScenario.run`.
    """
    robot = load_robot("planar_4dof")
    scene = Scene(
        [
            Cylinder(
                "circle",
                CIRCLE_RADIUS,
                10.0,
                pose=[CIRCLE_CENTER[0], CIRCLE_CENTER[1], 0.0],
                color=(0.2, 0.2, 0.2, 1.0),
            ),
        ]
    )
    field = DistanceField(robot, scene, smoothing=0.04, margin=0.15, squared=True, joint_limit_gain=JOINT_LIMIT_GAIN)
    W = arm_omega(omega)
    common: dict[str, Any] = dict(
        omega=W, alpha=LinearAlpha(0.5), velocity_limit=1.0, barrier_rate="normalized", guard=False, approach_speed=None
    )
    ccbf = CCBFController(field, beta=LinearBeta(0.6, 2.25), circulation=True, goal=Q_GOAL, **common)
    cbf = CCBFController(field, beta=LinearBeta(0.6, 2.25), circulation=False, **common)
    nominal = GoalPotential(Q_GOAL, gain=0.4, power=1.5)
    notes = {
        "omega": omega if isinstance(omega, str) else "custom",
        "m": field.m,
        "h": 0.04,
        "delta": 0.15,
        "alpha": "-0.5 D",
        "beta": "0.6 - 2.25 D",
        "V": "sum 0.4 |q_i - q_g,i|^1.5",
        "velocity_limit": 1.0,
    }
    return PaperScenario(
        name="planar_arm",
        robot=robot,
        scene=scene,
        field=field,
        ccbf=ccbf,
        cbf=cbf,
        nominal=nominal,
        q0=Q_START.copy(),
        goal=Q_GOAL.copy(),
        dt=dt,
        duration=duration,
        sim_options={"goal_tolerance": 1e-2, "stuck_speed": 1e-3, "stuck_time": 1.0},
        notes=notes,
    )


def run(circulation: bool = True, *, omega: str | np.ndarray = "negated", **kw) -> Trajectory:
    """Build the scenario and simulate it (``kw``: ``dt``, ``duration``, ``q0``, simulate options)."""
    sc_kw = {k: kw.pop(k) for k in ("dt", "duration") if k in kw}
    return scenario(omega=omega, **sc_kw).run(circulation, **kw)


def joint_positions(q: np.ndarray) -> np.ndarray:
    """Planar positions (5 × 2) of the base, the three inner joints and the tip.

    Closed form for the planar chain (every link 0.70 m); it matches Pinocchio's forward
    kinematics of ``planar_4dof`` (checked in the tests).
    """
    q = np.asarray(q, dtype=float)
    ang = np.cumsum(q)
    pts = np.zeros((5, 2))
    pts[1:, 0] = np.cumsum(LINK_LENGTH * np.cos(ang))
    pts[1:, 1] = np.cumsum(LINK_LENGTH * np.sin(ang))
    return pts
