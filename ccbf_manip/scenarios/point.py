r"""The planar point robot of the paper's Fig. 1: CBF-QP vs CCBF-QP vector fields.

Set-up (the paper gives only "a smooth rectangle-like obstacle, goal [1, 0]ᵀ, a nominal
controller that points towards the goal, disregarding A μ ≥ b"; the numbers below are
ours):

* robot ``point_2d`` (prismatic x, y; a 1 cm collision sphere), so the 2-D case runs
  through the same Pinocchio/Coal path as an arm;
* obstacle: a rounded box (:class:`~ccbf_manip.scene.Box` with ``rounding``), 1.0 m × 1.6 m,
  corner radius 0.25 m, centred at the origin, long in z;
* D = the Euclidean sphere–box distance (one term: no joint-limit terms, so the softmin is
  the distance itself and δ = h ln 1 = 0);
* nominal u_d = −(p − p_g) scaled so that ‖u_d‖∞ ≤ 1 (:class:`GoalPotential` with
  ``saturation=1``): it always points at the goal and ‖∇V‖ stays bounded (Assumption 1-4);
* **no** A μ ≥ b (``velocity_limit=None``), as in the paper's Fig. 1;
* α(D) = −0.5 D, β(D) = 0.5 − 1.5 D (circulation active within D < 1/3 m;
  β(D(p_g)) = β(0.49) < 0), Ω = Ω₂ = [[0, 1], [−1, 0]] (clockwise, the default pairing).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from ..control.filter import CCBFController
from ..control.gains import LinearAlpha, LinearBeta
from ..field import DistanceField
from ..nominal import GoalPotential
from ..omega import default_omega
from ..robot import load_robot
from ..scene import Box, Scene
from ..simulate import Trajectory
from .paper import PaperScenario

__all__ = [
    "GOAL",
    "OBSTACLE_ROUNDING",
    "OBSTACLE_SIZE",
    "GridResult",
    "run",
    "run_grid",
    "scenario",
    "spurious_points",
    "start_grid",
    "vector_field",
]

GOAL = np.array([1.0, 0.0])
OBSTACLE_SIZE = (1.0, 1.6)
OBSTACLE_ROUNDING = 0.25


def scenario(
    *,
    beta: tuple[float, float] = (0.5, 1.5),
    alpha: float = 0.5,
    omega: np.ndarray | None = None,
    dt: float = 0.05,
    duration: float = 30.0,
) -> PaperScenario:
    """Build the Fig. 1 set-up (see the module docstring).

    Args:
        beta:
            (a, b) of β(D) = a − b D.
        alpha:
            η of α(D) = −η D.
        omega:
            2 × 2 Ω (default Ω₂, clockwise circulation).
        dt:
            Default Euler step (s).
        duration:
            Default horizon (s).
    """
    robot = load_robot("point_2d")
    scene = Scene(
        [
            Box(
                "rect",
                (OBSTACLE_SIZE[0], OBSTACLE_SIZE[1], 10.0),
                rounding=OBSTACLE_ROUNDING,
                color=(0.2, 0.2, 0.2, 1.0),
            )
        ]
    )
    field = DistanceField(robot, scene, smoothing=0.01, joint_limits=False)
    W = default_omega(2) if omega is None else omega
    common: dict[str, Any] = dict(
        omega=W,
        alpha=LinearAlpha(alpha),
        velocity_limit=None,
        barrier_rate="normalized",
        guard=False,
        approach_speed=None,
    )
    ccbf = CCBFController(field, beta=LinearBeta(*beta), circulation=True, goal=GOAL, **common)
    cbf = CCBFController(field, circulation=False, **common)
    nominal = GoalPotential(GOAL, gain=0.5, power=2.0, saturation=1.0)
    return PaperScenario(
        name="point",
        robot=robot,
        scene=scene,
        field=field,
        ccbf=ccbf,
        cbf=cbf,
        nominal=nominal,
        q0=np.array([-2.5, 0.3]),
        goal=GOAL.copy(),
        dt=dt,
        duration=duration,
        sim_options={"goal_tolerance": 1e-2, "stuck_speed": 1e-3, "stuck_time": 1.0},
        notes={
            "alpha": f"-{alpha} D",
            "beta": f"{beta[0]} - {beta[1]} D",
            "velocity_limit": None,
            "nominal": "-(p - p_g), |.|_inf <= 1",
        },
    )


def run(circulation: bool = True, **kw) -> Trajectory:
    """Build the scenario and simulate from ``q0`` (default (−2.5, 0.3), behind the obstacle)."""
    sc_kw = {k: kw.pop(k) for k in ("dt", "duration", "beta", "alpha", "omega") if k in kw}
    return scenario(**sc_kw).run(circulation, **kw)


def start_grid(nx: int = 13, ny: int = 11, *, xlim=(-3.0, 3.0), ylim=(-2.5, 2.5)) -> np.ndarray:
    """Start points on an ``nx × ny`` grid (k × 2), row-major in y."""
    xs, ys = np.linspace(xlim[0], xlim[1], nx), np.linspace(ylim[0], ylim[1], ny)
    return np.array([(x, y) for y in ys for x in xs])


@dataclass
class GridResult:
    """Outcome of every grid start for one controller.

    ``status[k]`` is ``"collision"`` for starts with D ≤ 0 (not simulated), else the
    trajectory status; ``paths[k]`` the (K × 2) path (None when not simulated).
    """

    starts: np.ndarray
    status: list[str]
    paths: list
    min_D: np.ndarray
    final: np.ndarray

    @property
    def free(self) -> np.ndarray:
        """Per run: collision-free."""
        return np.array([s != "collision" for s in self.status])

    @property
    def reached(self) -> np.ndarray:
        """Per run: reached the goal."""
        return np.array([s == "reached" for s in self.status])

    def fraction(self) -> float:
        """Reached / collision-free starts."""
        return float(self.reached.sum() / max(1, self.free.sum()))


def run_grid(sc: PaperScenario, starts: np.ndarray, circulation: bool, **kw) -> GridResult:
    """Simulate from every start (skipping starts inside the obstacle region D ≤ 0)."""
    status: list[str] = []
    paths: list[np.ndarray | None] = []
    mins: list[float] = []
    final: list[np.ndarray] = []
    for p in starts:
        if sc.field(p).D <= 0:
            status.append("collision")
            paths.append(None)
            mins.append(np.nan)
            final.append(np.full(2, np.nan))
            continue
        tr = sc.run(circulation, q0=p, **kw)
        status.append(tr.status)
        paths.append(tr.q)
        mins.append(float(np.min(tr.D)))
        final.append(tr.q[-1])
    return GridResult(np.asarray(starts), status, paths, np.array(mins), np.array(final))


def vector_field(sc: PaperScenario, circulation: bool, xs: np.ndarray, ys: np.ndarray):
    """u(q) of the CBF-QP / CCBF-QP on the grid ``xs × ys`` (NaN where D ≤ 0)."""
    ctrl = sc.controller(circulation)
    X, Y = np.meshgrid(xs, ys)
    U = np.full(X.shape, np.nan)
    V = np.full(X.shape, np.nan)
    for a in range(X.shape[0]):
        for b in range(X.shape[1]):
            q = np.array([X[a, b], Y[a, b]])
            if sc.field(q).D <= 0:
                continue
            u, _ = ctrl.filter(q, sc.nominal(q))
            U[a, b], V[a, b] = u
    return X, Y, U, V


def spurious_points(result: GridResult, *, decimals: int = 2) -> np.ndarray:
    """Distinct end points of the stuck runs (the spurious attractive points)."""
    ends = [f for f, s in zip(result.final, result.status) if s == "stuck"]
    if not ends:
        return np.zeros((0, 2))
    return np.unique(np.round(np.array(ends), decimals), axis=0)
