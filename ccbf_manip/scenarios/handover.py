"""Two arms in one cell: the handover suite and the hands-at-each-other sweep.

The cell is one combined robot (:func:`ccbf_manip.combine.combine`, registry cells
``dual_panda`` and ``dual_ur5``) and one filter over both arms' joints.

*Handover (swap) problems.* Two points p₁, p₂ are drawn in the shared space, ±``spread``
(0.2 m) from the midpoint of the two hands at q0 along the axis between the two bases, jittered
across it (±10 cm horizontally, ±15 cm vertically). Arm A starts with its hand at p₁ (its own
side) and must reach p₂, arm B the reverse: the hands swap places and the arms end crossed.
Position-only IK per arm (:func:`~ccbf_manip.scenarios.cells.hand_ik`); start and goal must be
collision free (D > 1 cm), which most draws are not (crossed arms collide): about one seed in
fifty gives a problem. The nominal is the joint-space goal potential towards the swapped
configuration, so both straight paths run through the same space at the same time.

*Hands at each other.* Each hand is driven straight at the other hand
(:class:`~ccbf_manip.scenarios.cells.HandNominal`): a nominal through the other arm. The check is
the true inter-robot distance (every inter-robot pair queried) at every step.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from ..control import CCBFController, LinearAlpha
from ..field import DistanceField
from ..nominal import GoalPotential
from ..simulate import Trajectory, simulate
from .cells import HandNominal, arm_columns, frame_position, hand_ik, true_min_distance

__all__ = [
    "CELL_HANDS",
    "FILTERS",
    "HandoverProblem",
    "cell_controller",
    "format_reach_table",
    "handover_problems",
    "hands_at_each_other",
    "reach_rates",
]

#: Hand frame of each arm of the registered cells (prefix → frame without prefix).
CELL_HANDS: dict[str, tuple[tuple[str, str], tuple[str, str]]] = {
    "dual_panda": (("left_", "panda_hand_tcp"), ("right_", "panda_hand_tcp")),
    "dual_ur5": (("left_", "tool0"), ("right_", "tool0")),
}
#: The three filters of the reach table: label → ``(circulation, omega)``.
FILTERS: dict[str, tuple[bool, str | None]] = {
    "CBF-QP": (False, None),
    "CCBF-QP": (True, None),
    'CCBF-QP, omega="auto"': (True, "auto"),
}
CLEARANCE = 0.01  # m: D > 0 means every distance > 1 cm (δ = h ln m + CLEARANCE)


@dataclass(frozen=True)
class HandoverProblem:
    """One swap: start and goal configurations of the combined robot, the two points, the seed."""

    q_start: np.ndarray
    q_goal: np.ndarray
    points: tuple[np.ndarray, np.ndarray]
    seed: int


def _hands(robot, hands: Sequence[tuple[str, str]] | None) -> list[tuple[str, str]]:
    pairs = CELL_HANDS.get(robot.name) if hands is None else hands
    if pairs is None:
        raise ValueError(f"hands: robot '{robot.name}' is not a registered cell; pass hands=[(prefix, frame), ...]")
    return [(p, p + f) for p, f in pairs]


def cell_field(robot, scene=None) -> DistanceField:
    """The distance field of a cell: self-collision on (every inter-robot pair), h = 1 cm, 1 cm clearance."""
    m = len(DistanceField(robot, scene, self_collision=True).labels)
    return DistanceField(robot, scene, self_collision=True, margin=0.01 * math.log(m) + CLEARANCE)


def cell_controller(field: DistanceField, *, circulation: bool = True, omega: str | None = None, goal=None):
    """The filter of the suites: α(D) = −D, the default β (it adapts to the goal), the URDF velocity box."""
    return CCBFController(field, alpha=LinearAlpha(1.0), circulation=circulation, omega=omega, goal=goal)


def handover_problems(
    robot, count: int, *, seed: int = 0, hands: Sequence[tuple[str, str]] | None = None, spread: float = 0.2,
    field: DistanceField | None = None,
) -> list[HandoverProblem]:  # fmt: skip
    """``count`` swap problems (see the module docstring), seeds ``seed``, ``seed + 1``, ..."""
    (pa, fa), (pb, fb) = _hands(robot, hands)
    cols = [arm_columns(robot, pa), arm_columns(robot, pb)]
    field = field or cell_field(robot)
    centre = (frame_position(robot, fa, robot.q0) + frame_position(robot, fb, robot.q0)) / 2
    axis = _base_axis(robot, pa, pb)
    out: list[HandoverProblem] = []
    s = seed
    while len(out) < count and s < seed + 100 * count:
        rng = np.random.default_rng(s)
        s += 1
        jitter = rng.uniform([-0.1, -0.1, -0.15], [0.1, 0.1, 0.15], size=(2, 3))
        jitter -= axis * (jitter @ axis)[:, None]  # the offset along the base axis is ±spread exactly
        p1 = centre + spread * axis + jitter[0]  # arm A's side
        p2 = centre - spread * axis + jitter[1]  # arm B's side
        qs = _solve(robot, [(fa, p1, cols[0]), (fb, p2, cols[1])])
        qg = _solve(robot, [(fa, p2, cols[0]), (fb, p1, cols[1])])  # swapped: the arms cross
        if qs is None or qg is None or min(field(qs).D, field(qg).D) <= CLEARANCE:
            continue
        out.append(HandoverProblem(qs, qg, (p1, p2), s - 1))
    return out


def _solve(robot, tasks) -> np.ndarray | None:
    q = robot.q0.copy()
    for frame, target, cols in tasks:
        q = hand_ik(robot, frame, target, q, columns=cols)
        if q is None:
            return None
    return q


def _base_axis(robot, pa: str, pb: str) -> np.ndarray:
    """Unit vector from arm B's first joint to arm A's (the axis between the two bases)."""
    data = robot.model.createData()
    import pinocchio as pin

    pin.forwardKinematics(robot.model, data, robot.q0)
    first = [next(j for j in range(1, robot.model.njoints) if robot.model.names[j].startswith(p)) for p in (pa, pb)]
    v = data.oMi[first[0]].translation - data.oMi[first[1]].translation
    return v / np.linalg.norm(v)


def reach_rates(
    robot, problems: Sequence[HandoverProblem], *, duration: float = 15.0, dt: float = 0.02,
    filters: Sequence[str] = tuple(FILTERS), progress: Callable[[str], None] | None = None,
) -> dict[str, dict[str, float]]:  # fmt: skip
    """Per filter: reach rate, stuck rate, median time to goal and the smallest true distance."""
    field = cell_field(robot)
    out: dict[str, dict[str, float]] = {}
    for label in filters:
        circulation, omega = FILTERS[label]
        reached, stuck, times, dmin = 0, 0, [], math.inf
        for p in problems:
            ctrl = cell_controller(field, circulation=circulation, omega=omega, goal=p.q_goal)
            tr = simulate(ctrl, GoalPotential(p.q_goal, gain=1.0, saturation=1.0), p.q_start, dt=dt, duration=duration)
            reached += tr.status == "reached"
            stuck += tr.status == "stuck"
            if tr.time_to_goal is not None:
                times.append(tr.time_to_goal)
            dmin = min(dmin, float(np.nanmin(tr.min_distance)))
        out[label] = {
            "reach": reached / max(len(problems), 1),
            "stuck": stuck / max(len(problems), 1),
            "median_time": float(np.median(times)) if times else math.nan,
            "min_distance": dmin,
        }
        if progress is not None:
            progress(f"{label}: reached {reached}/{len(problems)}")
    return out


def format_reach_table(rates: dict[str, dict[str, float]], *, n: int, robot: str) -> str:
    """The reach-rate table as printed by the demo and the benchmark."""
    lines = [
        f"handover suite — {robot}, {n} swap problems",
        f"{'filter':26s} {'reach':>7s} {'stuck':>7s} {'t_goal':>8s} {'min d':>9s}",
    ]
    for label, r in rates.items():
        lines.append(
            f"{label:26s} {r['reach']:7.0%} {r['stuck']:7.0%} {r['median_time']:7.2f}s {r['min_distance'] * 1e3:7.1f}mm"
        )
    return "\n".join(lines)


def hands_at_each_other(
    robot, q_start: np.ndarray, *, duration: float = 4.0, dt: float = 0.02, hands=None, field: DistanceField | None = None,
    circulation: bool = True,
) -> tuple[Trajectory, float]:  # fmt: skip
    """Drive each hand straight at the other; returns the run and the smallest true inter-robot distance."""
    (pa, fa), (pb, fb) = _hands(robot, hands)
    field = field or cell_field(robot)
    nominal = HandNominal(robot, [fa, fb], [fb, fa], [arm_columns(robot, pa), arm_columns(robot, pb)])
    ctrl = cell_controller(field, circulation=circulation)
    tr = simulate(ctrl, nominal, q_start, dt=dt, duration=duration, stop_at_goal=False)
    inter = _inter_robot(pa, pb)
    dmin = min(true_min_distance(field, q, inter) for q in tr.q)
    return tr, dmin


def _inter_robot(pa: str, pb: str) -> Callable[[str], bool]:
    def keep(label: str) -> bool:
        a, b = label.split(" | ")
        return (a.startswith(pa) and b.startswith(pb)) or (a.startswith(pb) and b.startswith(pa))

    return keep
