r"""Five drones in 3-D, n = 15 (paper §V-B, Figs. 5–8).

Set-up as printed in the paper:

* robot ``drones5``: five velocity-controlled points, q = [p₁; …; p₅] ∈ ℝ¹⁵, each a sphere
  of radius r = 0.25 m; the URDF's joint limits are the 6 m × 6 m × 3 m box shrunk by r,
  so the 30 joint-limit terms (gain 1, metres) are the paper's 30 box-limit terms;
* 10 primitive obstacles: 3 spheres, 3 cylinders, 4 boxes — three "trees" (a cylinder trunk
  and a sphere crown) and a cross-shaped wall (4 boxes); the layout is ours (the paper
  gives none) and is chosen so that every straight path to a set-point is blocked;
* drone–obstacle terms: 5 × 10 Coal distances; drone–drone terms: vertical cylinders of
  radius r and infinite height, d_ij = ‖(p_i − p_j)_xy‖ − 2r (a
  :class:`~ccbf_manip.terms.callable.CustomTerm`, 10 rows; Coal self-collision is off);
  m = 50 + 10 + 30 = 90;
* h = 0.01, δ = 0.13, α(D) = −0.5 D, β(D) = 0.9 − 6 D, V = ½ Σ‖p_i − p_g,i‖²
  (:class:`GoalPotential` ``gain=0.5, power=2``), no A μ ≥ b (``velocity_limit=None``);
* Ω = [e₂, −e₁, e₄, −e₃, …, e₁₄, −e₁₃, 0]ᵀ (:func:`~ccbf_manip.omega.drone_omega`), used
  literally: the circulation row is Tᵀμ ≥ β(D) with T = ΩN unnormalised
  (``normalize_tangent=False``).

What Ω does here: with q = (x₀, y₀, z₀, x₁, …) it pairs (x₀, y₀), (z₀, x₁), (y₁, z₁),
(x₂, y₂), (z₂, x₃), (y₃, z₃), (x₄, y₄) and leaves z₄ alone. Drones 0, 2 and 4 therefore
circulate in the horizontal plane (a face whose normal is −y sends them towards −x),
drones 1 and 3 in their vertical (y, z) plane (the same face sends them up, over the
obstacle); the cross pairs (z₀, x₁), (z₂, x₃) couple the height of one drone to the x
motion of the next. The layout puts tall obstacles in front of drones 0, 2, 4 and
lower ones in front of drones 1, 3 accordingly.
"""

from __future__ import annotations

from itertools import combinations
from typing import Any

import numpy as np

from ..control.filter import CCBFController
from ..control.gains import LinearAlpha, LinearBeta
from ..field import DistanceField
from ..nominal import GoalPotential
from ..omega import drone_omega
from ..robot import load_robot
from ..scene import Box, Cylinder, Obstacle, Scene, Sphere
from ..simulate import Trajectory
from ..terms.callable import CustomTerm
from .paper import PaperScenario

__all__ = ["BOX", "GOAL", "N_DRONES", "RADIUS", "START", "interdrone_term", "obstacles", "positions", "run", "scenario"]

N_DRONES = 5
RADIUS = 0.25
#: The workspace (world box the drones' spheres must stay in).
BOX = (np.array([-3.0, -3.0, 0.0]), np.array([3.0, 3.0, 3.0]))

#: Lanes (x) of the drones: 1 | 0 | 3 | 2 | 4 from west to east (see :func:`obstacles`).
_LANES = np.array([-1.0, -2.3, 1.4, 0.0, 2.3])
START = np.column_stack([_LANES, np.full(5, -2.3), np.full(5, 1.0)])
GOAL = np.column_stack([_LANES, np.full(5, 2.3), np.full(5, 1.0)])

_DARK = (0.1, 0.1, 0.1, 1.0)


def obstacles() -> list:
    """The ten obstacles: three trees (trunk cylinder + crown sphere) and a wall of 4 boxes.

    Every drone flies along +y and every straight path is blocked:

    * drone 1 (lane x = −2.3, circulates in its (y, z) plane): the notch between trees 0 and 1,
      whose trunks are too close for a drone to pass; it climbs over the crowns;
    * drone 0 (lane −1.0, horizontal circulation): the tall wall box ``wall_w``; it passes at
      the west end;
    * drone 3 (lane 0.0, (y, z) circulation): the cross (a post and a bar, seen from the
      front a "+"), 1.9 m high; it climbs over;
    * drone 2 (lane 1.4, horizontal): the tall wall box ``wall_e``; it passes at the west end;
    * drone 4 (lane 2.3, horizontal): tree 2 near the east boundary.
    """
    obs: list[Obstacle] = []
    trees = [  # (x, y, trunk height, crown radius)
        (-2.7, -0.6, 1.3, 0.45),
        (-1.9, -0.6, 1.3, 0.45),
        (2.6, -0.8, 1.4, 0.4),
    ]
    for k, (x, y, hgt, rc) in enumerate(trees):
        obs.append(Cylinder(f"trunk{k}", 0.15, hgt, pose=[x, y, hgt / 2], color=_DARK))
        obs.append(Sphere(f"crown{k}", rc, pose=[x, y, hgt + 0.55 * rc], color=_DARK))
    obs += [
        Box("wall_w", (0.9, 0.3, 2.4), pose=[-0.85, 0.6, 1.2], color=_DARK),
        Box("wall_e", (0.8, 0.3, 2.4), pose=[1.45, 0.6, 1.2], color=_DARK),
        Box("cross_post", (0.3, 0.3, 1.9), pose=[0.0, -0.3, 0.95], color=_DARK),
        Box("cross_bar", (1.1, 0.3, 0.8), pose=[0.0, -0.3, 1.0], color=_DARK),
    ]
    return obs


def interdrone_term(n_drones: int = N_DRONES, radius: float = RADIUS) -> CustomTerm:
    """Drone–drone distances as vertical infinite cylinders: d_ij = ‖(p_i − p_j)_xy‖ − 2r.

    Jacobian: ∂d_ij/∂p_i = (e, 0), ∂d_ij/∂p_j = (−e, 0) with e the unit horizontal vector
    from p_j to p_i (zero when the two axes coincide, where d is not differentiable).
    """
    pairs = list(combinations(range(n_drones), 2))
    labels = tuple(f"drone{i} | drone{j} (vertical cylinders)" for i, j in pairs)
    ii = np.array([i for i, _ in pairs])
    jj = np.array([j for _, j in pairs])
    rows = np.arange(len(pairs))

    def fn(q: np.ndarray):
        P = np.asarray(q, dtype=float).reshape(n_drones, 3)
        d = P[ii, :2] - P[jj, :2]
        r = np.hypot(d[:, 0], d[:, 1])
        e = np.divide(d, r[:, None], out=np.zeros_like(d), where=r[:, None] > 0)
        J = np.zeros((len(pairs), 3 * n_drones))
        for c in range(2):
            J[rows, 3 * ii + c] = e[:, c]
            J[rows, 3 * jj + c] = -e[:, c]
        return r - 2.0 * radius, J

    return CustomTerm(labels, fn, geometric=True)


def scenario(
    *,
    start: np.ndarray | None = None,
    goal: np.ndarray | None = None,
    obstacle_list: list | None = None,
    normalize_tangent: bool = False,
    dt: float = 0.005,
    duration: float = 30.0,
) -> PaperScenario:
    """Build the §V-B experiment (see the module docstring).

    Args:
        start:
            5 × 3 start positions (default :data:`START`).
        goal:
            5 × 3 goal positions (default :data:`GOAL`).
        obstacle_list:
            Obstacles (default :func:`obstacles`).
        normalize_tangent:
            ``False`` (default) is the paper's literal row Tᵀμ ≥ β(D) with the singular Ω;
            ``True`` uses T/‖T‖ (see :class:`~ccbf_manip.control.filter.CCBFController`).
        duration:
            Default horizon (s).
        dt:
            Default Euler step (s). dt = 0.005 s: with 0.01 s the explicit Euler step
            is too coarse for the sharp softmin (h = 0.01 m at speeds up to 4.6 m/s): N flips
            between the terms of two drones every step and D drifts to ≈ −0.5 (the CBF-QP run
            then tunnels through the walls and "reaches"). With 0.005 s and 0.002 s D stays > 0
            and the outcomes agree.
    """
    robot = load_robot("drones5")
    scene = Scene(obstacle_list if obstacle_list is not None else obstacles())
    field = DistanceField(
        robot,
        scene,
        smoothing=0.01,
        margin=0.13,
        self_collision=False,
        joint_limits=True,
        joint_limit_gain=1.0,
        terms=[interdrone_term()],
    )
    q0 = np.asarray(START if start is None else start, dtype=float).reshape(-1)
    qg = np.asarray(GOAL if goal is None else goal, dtype=float).reshape(-1)
    common: dict[str, Any] = dict(
        omega=drone_omega(15),
        alpha=LinearAlpha(0.5),
        velocity_limit=None,
        normalize_tangent=normalize_tangent,
        barrier_rate="normalized",
        guard=False,
        approach_speed=None,
    )
    ccbf = CCBFController(field, beta=LinearBeta(0.9, 6.0), circulation=True, goal=qg, **common)
    cbf = CCBFController(field, circulation=False, **common)
    nominal = GoalPotential(qg, gain=0.5, power=2.0)
    return PaperScenario(
        name="drones",
        robot=robot,
        scene=scene,
        field=field,
        ccbf=ccbf,
        cbf=cbf,
        nominal=nominal,
        q0=q0,
        goal=qg,
        dt=dt,
        duration=duration,
        sim_options={"goal_tolerance": 1e-2, "stuck_speed": 1e-3, "stuck_time": 1.0},
        notes={
            "m": field.m,
            "h": 0.01,
            "delta": 0.13,
            "alpha": "-0.5 D",
            "beta": "0.9 - 6 D",
            "normalize_tangent": normalize_tangent,
        },
    )


def run(circulation: bool = True, **kw) -> Trajectory:
    """Build the scenario and simulate it (``kw``: ``dt``, ``duration``, ``q0``, simulate options)."""
    sc_kw = {k: kw.pop(k) for k in ("dt", "duration", "start", "goal", "obstacle_list", "normalize_tangent") if k in kw}
    return scenario(**sc_kw).run(circulation, **kw)


def positions(q: np.ndarray) -> np.ndarray:
    """Drone positions (5 × 3) from a configuration (or (K, 5, 3) from K configurations)."""
    q = np.asarray(q, dtype=float)
    return q.reshape(q.shape[:-1] + (N_DRONES, 3))
