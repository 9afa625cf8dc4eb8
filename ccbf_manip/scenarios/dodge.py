r"""The "dodge" demo: a ball thrown at the panda's hand, with a time-varying barrier.

A sphere (radius 6 cm) flies in a straight line at constant speed through the hand's starting
position (the tool frame ``panda_hand_tcp``); the nominal command holds still (u_d = 0) or
holds the start pose (u_d = −k·(q ⊖ q₀), saturated: the arm is pushed away and comes back).
Each run is simulated with :func:`~ccbf_manip.simulate.simulate` and ``obstacle_motion`` at
dt = 5 ms, with four filters: the CBF-QP (paper eq. 1) and the CCBF-QP (eq. 2), each with
the velocity term ∂D/∂t of the moving obstacle (``obstacle_velocity=True``, the
time-varying barrier row of :mod:`ccbf_manip.control.filter`) and without it (the paper's
quasi-static filter).

Without the term, the barrier row Nᵀμ ≥ α(D) = −ηD lets the robot stand still while D > 0,
and once D < 0 it only pushes back at ‖μ‖ ≈ η|D|: a ball at v needs |D| ≈ v/η before the
robot moves as fast as the ball, so it penetrates. With the term the row asks for
Nᵀμ ≥ −ηD − ∂D/∂t/‖∇D‖: the robot's witness point recedes at least as fast as the ball
approaches once D reaches 0.

Parameters: softmin h = 0.01 m, δ = h ln m + 1 cm (D > 0 ⇒ every distance > 1 cm);
α(D) = −D (η = 1 s⁻¹); β(D) = 0.5 − 10 D; the URDF velocity box (2.175–2.61 rad/s); no
self-collision pairs (the ball is the only obstacle, so "min distance" is the hand–ball and
arm–ball distance); joint limits in D.

:func:`absorbable_speed` is the bound of the filter's docstring, Σ r_i |∂d/∂q_i| of the
closest robot–ball pair: the ball speed along n that the velocity box can always absorb at
that configuration. :func:`sweep` runs speeds × directions and reports, per filter, the
fraction of collision-free runs and, per direction, the first speed with an ``overwhelmed``
step and the first penetration.
"""

from __future__ import annotations

import math
from collections import Counter
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import pinocchio as pin

from ..control import CCBFController, LinearAlpha, LinearBeta
from ..field import DistanceField
from ..robot import Robot, load_robot
from ..scene import Scene, Sphere
from ..simulate import Trajectory, simulate

__all__ = [
    "DIRECTIONS",
    "FILTERS",
    "DodgeSetup",
    "absorbable_speed",
    "compare",
    "dodge",
    "format_sweep",
    "format_table",
    "outcome",
    "sweep",
]

#: Where the ball comes from (unit vector from the hand to the ball's start, world frame).
DIRECTIONS: dict[str, tuple[float, float, float]] = {
    "front": (1.0, 0.0, 0.0),
    "left": (0.0, 1.0, 0.0),
    "right": (0.0, -1.0, 0.0),
    "above": (0.0, 0.0, 1.0),
    "front-above": (1.0, 0.0, 1.0),
    "diagonal": (1.0, 1.0, 1.0),
}
#: The four filters of the table: label -> (circulation, obstacle_velocity).
FILTERS: dict[str, tuple[bool, bool]] = {
    "CBF-QP, quasi-static": (False, False),
    "CBF-QP + dD/dt": (False, True),
    "CCBF-QP, quasi-static": (True, False),
    "CCBF-QP + dD/dt": (True, True),
}
NOMINALS = ("zero", "home")
TOOL_FRAME = "panda_hand_tcp"
RADIUS = 0.06  # m
START_DISTANCE = 0.5  # m from the hand to the ball's centre at t = 0
OVERSHOOT = 0.15  # m the ball flies past the hand's start (2.5 radii), not on into the base, which cannot move
CLEARANCE = 0.01  # m: δ = h ln m + CLEARANCE


@dataclass
class DodgeSetup:
    """The robot, its start configuration q₀ and the tool position there."""

    robot: Robot
    q0: np.ndarray
    hand: np.ndarray

    @classmethod
    def panda(cls, robot: Robot | None = None) -> DodgeSetup:
        """The panda in its ready pose (``robot.q0``)."""
        robot = robot or load_robot("panda")
        q0 = robot.q0.copy()
        data = robot.model.createData()
        pin.framesForwardKinematics(robot.model, data, q0)
        hand = data.oMf[robot.model.getFrameId(TOOL_FRAME)].translation.copy()
        return cls(robot, q0, hand)


def _unit(direction: str | Sequence[float]) -> np.ndarray:
    if isinstance(direction, str):
        if direction not in DIRECTIONS:
            raise ValueError(f"direction: unknown '{direction}'; known: {', '.join(DIRECTIONS)}")
        direction = DIRECTIONS[direction]
    d = np.asarray(direction, dtype=float)
    n = float(np.linalg.norm(d))
    if d.shape != (3,) or not (math.isfinite(n) and n > 0):
        raise ValueError(f"direction must be a name or a non-zero 3-vector, got {direction!r}")
    return d / n


def _nominal(kind: str, setup: DodgeSetup) -> Callable[[np.ndarray], np.ndarray]:
    if kind == "zero":
        zero = np.zeros(setup.robot.nv)
        return lambda q: zero
    if kind == "home":

        def home(q: np.ndarray) -> np.ndarray:
            u = -2.0 * pin.difference(setup.robot.model, setup.q0, q)
            n = float(np.linalg.norm(u))
            return u if n <= 1.0 else u / n

        return home
    raise ValueError(f"nominal must be one of {NOMINALS}, got {kind!r}")


def _controller(setup: DodgeSetup, scene: Scene, *, circulation: bool, obstacle_velocity: bool) -> CCBFController:
    m = len(DistanceField(setup.robot, scene, smoothing=0.01).labels)
    field = DistanceField(setup.robot, scene, smoothing=0.01, margin=0.01 * math.log(m) + CLEARANCE)
    return CCBFController(
        field,
        alpha=LinearAlpha(1.0),
        beta=LinearBeta(0.5, 10.0),
        circulation=circulation,
        obstacle_velocity=obstacle_velocity,
    )


def dodge(
    *,
    speed: float = 0.6,
    direction: str | Sequence[float] = "front",
    circulation: bool = True,
    obstacle_velocity: bool = True,
    nominal: str = "zero",
    dt: float = 0.005,
    radius: float = RADIUS,
    setup: DodgeSetup | None = None,
    callback: Callable | None = None,
) -> Trajectory:
    """One throw of the ball at the hand; returns the trajectory.

    The ball starts :data:`START_DISTANCE` from the hand along ``direction`` and flies through
    the hand's start position at ``speed`` (m/s) until it is :data:`OVERSHOOT` past it
    (``meta["obstacle_poses"]`` animates the ball; ``meta["label"]`` names the filter).
    """
    if not (math.isfinite(speed) and speed > 0):
        raise ValueError(f"speed must be > 0 (m/s), got {speed}")
    setup = setup or DodgeSetup.panda()
    d = _unit(direction)
    start = setup.hand + START_DISTANCE * d
    scene = Scene([Sphere("ball", radius, pose=start, color=(0.95, 0.75, 0.1, 1.0))])
    ctrl = _controller(setup, scene, circulation=circulation, obstacle_velocity=obstacle_velocity)
    twist = np.concatenate((-speed * d, np.zeros(3)))

    def ball(t: float) -> tuple[np.ndarray, np.ndarray]:
        return start - (speed * t) * d, twist

    tr = simulate(
        ctrl,
        _nominal(nominal, setup),
        setup.q0,
        dt=dt,
        duration=(START_DISTANCE + OVERSHOOT) / speed,
        stuck_time=math.inf,  # holding still is the nominal behaviour here, not a failure
        callback=callback,
        obstacle_motion={"ball": ball},
    )
    label = next(k for k, v in FILTERS.items() if v == (bool(circulation), bool(obstacle_velocity)))
    tr.meta.update(label=label, scenario="dodge", speed=speed, direction=d.tolist(), nominal=nominal)
    return tr


def compare(**kwargs: Any) -> dict[str, Trajectory]:
    """The same throw with the four :data:`FILTERS`: ``{label: trajectory}``."""
    setup = kwargs.pop("setup", None) or DodgeSetup.panda()
    return {
        label: dodge(circulation=c, obstacle_velocity=v, setup=setup, **kwargs) for label, (c, v) in FILTERS.items()
    }


def outcome(tr: Trajectory) -> dict[str, Any]:
    """The outcome of one throw.

    Min distance (m), penetrated (min distance < 0), min D, steps per filter status, and for
    ``overwhelmed`` steps the pair most often closest and the largest D among them.
    """
    md = float(np.min(tr.min_distance))
    over = [k for k, s in enumerate(tr.filter_status) if s == "overwhelmed"]
    return {
        "min_distance": md,
        "penetrated": bool(md < 0.0),
        "min_D": float(np.min(tr.D)),
        "closest": tr.closest[int(np.argmin(tr.min_distance))],
        "status": dict(Counter(str(s) for s in tr.filter_status)),
        "overwhelmed_pair": Counter(tr.closest[k] for k in over).most_common(1)[0][0] if over else None,
        "overwhelmed_max_D": float(max(tr.D[k] for k in over)) if over else None,
    }


def format_table(runs: dict[str, Trajectory]) -> str:
    """The side-by-side table printed by ``ccbf-manip demo dodge``."""
    header = ("filter", "min distance (m)", "penetrated", "min D", "overwhelmed steps", "steps")
    rows = []
    for label, tr in runs.items():
        o = outcome(tr)
        rows.append(
            (label, f"{o['min_distance']:.4f}", "yes" if o["penetrated"] else "no", f"{o['min_D']:.4f}",
             o["status"].get("overwhelmed", 0), len(tr.t))
        )  # fmt: skip
    return _table(rows, header)


def absorbable_speed(setup: DodgeSetup, direction: str | Sequence[float], *, radius: float = RADIUS) -> float:
    """The approach speed along n that the velocity box can always absorb at contact (m/s).

    Σ r_i |∂d/∂q_i| of the closest robot–ball pair at q₀ with the ball touching the clearance
    (centre at hand + (radius + CLEARANCE)·direction); module docstring of
    :mod:`ccbf_manip.control.filter`.
    """
    d = _unit(direction)
    scene = Scene([Sphere("ball", radius, pose=setup.hand + (radius + CLEARANCE) * d)])
    field = DistanceField(setup.robot, scene, smoothing=0.01, joint_limits=False)
    ev = field.evaluate(setup.q0)
    k = int(np.argmin(ev.values))
    return float(np.abs(ev.jacobian[k]) @ setup.robot.velocity_limit)


def sweep(
    *,
    speeds: Sequence[float] = (0.1, 0.2, 0.4, 0.6, 0.8, 1.0, 1.4, 2.0, 3.0, 4.0, 6.0, 8.0, 12.0),
    directions: Sequence[str] = tuple(DIRECTIONS),
    nominal: str = "zero",
    dt: float = 0.005,
    setup: DodgeSetup | None = None,
    progress: Callable[[str], None] | None = None,
) -> list[dict[str, Any]]:
    """Every (speed, direction, filter): one row ``{speed, direction, filter, **outcome}``."""
    setup = setup or DodgeSetup.panda()
    rows = []
    for direction in directions:
        for speed in speeds:
            for label, (c, v) in FILTERS.items():
                tr = dodge(speed=speed, direction=direction, circulation=c, obstacle_velocity=v,
                           nominal=nominal, dt=dt, setup=setup)  # fmt: skip
                rows.append({"speed": float(speed), "direction": direction, "filter": label, **outcome(tr)})
                if progress is not None:
                    progress(f"{direction} {speed:g} m/s {label}: min distance {rows[-1]['min_distance']:.4f} m")
    return rows


def format_sweep(rows: list[dict[str, Any]], setup: DodgeSetup | None = None) -> str:
    """Two tables of the dodge study.

    The collision-free fraction per filter and speed; and per direction the box's absorbable
    speed at contact, the first speed with an ``overwhelmed`` step and the first penetration
    of each filter with the velocity term.
    """
    speeds = sorted({r["speed"] for r in rows})
    directions = list(dict.fromkeys(r["direction"] for r in rows))
    out = []
    header = ("filter", *[f"{s:g} m/s" for s in speeds], "all")
    table = []
    for label in FILTERS:
        mine = [r for r in rows if r["filter"] == label]
        cells = []
        for s in speeds:
            at = [r for r in mine if r["speed"] == s]
            cells.append(f"{sum(not r['penetrated'] for r in at)}/{len(at)}")
        cells.append(f"{100.0 * sum(not r['penetrated'] for r in mine) / max(len(mine), 1):.0f}%")
        table.append((label, *cells))
    out.append("collision-free runs (of the directions) per ball speed:")
    out.append(_table(table, header))

    def first(direction: str, label: str, key: Callable[[dict[str, Any]], bool]) -> str:
        hit = [r["speed"] for r in rows if r["direction"] == direction and r["filter"] == label and key(r)]
        return f"{min(hit):g}" if hit else f"> {max(speeds):g}"

    def overwhelmed(r: dict[str, Any]) -> bool:
        return r["status"].get("overwhelmed", 0) > 0

    table = []
    for direction in directions:
        box = f"{absorbable_speed(setup, direction):.2f}" if setup is not None else "—"
        cells = [direction, box]
        for label in ("CBF-QP + dD/dt", "CCBF-QP + dD/dt"):
            cells.append(first(direction, label, overwhelmed))
            cells.append(first(direction, label, lambda r: r["penetrated"]))
        hits = [r for r in rows if r["direction"] == direction and r["filter"] == "CBF-QP + dD/dt" and overwhelmed(r)]
        if hits:
            r0 = min(hits, key=lambda r: r["speed"])
            cells.append(f"{r0['overwhelmed_pair'].split(' | ')[0]}, D ≤ {r0['overwhelmed_max_D']:.2f}")
        else:
            cells.append("—")
        cells.append(first(direction, "CBF-QP, quasi-static", lambda r: r["penetrated"]))
        table.append(tuple(cells))
    header = ("direction", "box absorbs (m/s)", "CBF+dD/dt: 1st overwhelmed", "1st penetration",
              "CCBF+dD/dt: 1st overwhelmed", "1st penetration", "1st overwhelmed: pair, D",
              "CBF quasi-static: 1st penetration")  # fmt: skip
    out.append("")
    out.append("per direction (speeds in m/s; 'box absorbs' = Σ r_i|∂d/∂q_i| at q0 with the ball at the clearance):")
    out.append(_table(table, header))
    return "\n".join(out)


def _table(rows: Sequence[Sequence[Any]], header: Sequence[str]) -> str:
    cells = [[str(c) for c in header]] + [[str(c) for c in r] for r in rows]
    widths = [max(len(r[i]) for r in cells) for i in range(len(header))]
    lines = ["  ".join(c.ljust(w) for c, w in zip(r, widths, strict=True)).rstrip() for r in cells]
    lines.insert(1, "  ".join("-" * w for w in widths))
    return "\n".join(lines)
