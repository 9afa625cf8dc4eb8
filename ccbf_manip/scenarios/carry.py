"""A held box is part of the robot: the carry demo and the attached-box sweeps.

*Carry* (``ccbf-manip demo carry``): the panda picks a box from the table (left of a wall),
carries it over the wall and into a shelf on the other side. Three phases, one filter each:
approach (the box is an obstacle), descend (the box leaves the scene: it is being grasped),
carry (the box is attached to ``panda_hand_tcp`` where it is, ``robot.attach(box, frame, q=q)``).
Goals come from position-only IK; the nominal is the joint-space goal potential, whose straight
path runs the box through the wall; the CCBF-QP takes it over.

*Sweeps* (:func:`attached_sweep`): a random box held by the hand is driven by the goal potential
into an obstacle placed on its path (``kind="obstacle"``) or into the arm's own links
(``kind="self"``). Each scene runs twice: with the box attached, and with the same box invisible
to the filter (not attached, not an obstacle); both runs are measured with the attached robot's
pairs, every pair queried at every step.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..control import CCBFController, LinearAlpha
from ..field import DistanceField
from ..nominal import GoalPotential
from ..robot import Robot, load_robot
from ..scene import Box, Scene
from ..simulate import Trajectory, simulate
from .cells import hand_ik, true_min_distance

__all__ = ["TOOL", "CarryResult", "SweepOutcome", "attached_sweep", "carry", "carry_scene", "format_sweep"]

TOOL = "panda_hand_tcp"
CLEARANCE = 0.005  # m: D > 0 means every distance > 5 mm
BOX_SIZE = (0.04, 0.04, 0.12)


def _field(robot, scene) -> DistanceField:
    m = max(len(DistanceField(robot, scene, self_collision=True).labels), 2)
    return DistanceField(robot, scene, self_collision=True, margin=0.01 * math.log(m) + CLEARANCE)


def _controller(field: DistanceField, goal: np.ndarray, *, circulation: bool = True) -> CCBFController:
    return CCBFController(field, alpha=LinearAlpha(1.0), circulation=circulation, goal=goal)


def carry_scene() -> tuple[Scene, Box]:
    """Table, wall, shelf (obstacles) and the box to pick (returned separately, also in the scene)."""
    box = Box("box", BOX_SIZE, pose=[0.45, 0.35, BOX_SIZE[2] / 2], color=(0.95, 0.55, 0.15, 1.0))
    grey = (0.6, 0.6, 0.65, 1.0)
    wood = (0.55, 0.4, 0.25, 1.0)
    scene = Scene(
        [
            Box("table", (1.0, 1.6, 0.04), pose=[0.45, 0.0, -0.021], color=grey),
            Box("wall", (0.7, 0.04, 0.36), pose=[0.5, 0.05, 0.18], color=grey),
            Box("shelf_bottom", (0.3, 0.34, 0.02), pose=[0.55, -0.42, 0.18], color=wood),
            Box("shelf_top", (0.3, 0.34, 0.02), pose=[0.55, -0.42, 0.88], color=wood),
            Box("shelf_back", (0.02, 0.34, 0.72), pose=[0.71, -0.42, 0.53], color=wood),
            Box("shelf_side", (0.3, 0.02, 0.72), pose=[0.55, -0.6, 0.53], color=wood),
            box,
        ]
    )
    return scene, box


@dataclass
class CarryResult:
    """The three phases of the carry demo and what was measured."""

    phases: dict[str, Trajectory]
    box_min_distance: float  # m, true smallest distance of the attached box over the carry
    robot_min_distance: float  # m, true smallest distance of every pair over the three phases
    unattached_box_min_distance: float  # m, the same carry planned with the box invisible
    meta: dict = field(default_factory=dict)

    @property
    def ok(self) -> bool:
        """Every phase reached its goal and nothing touched."""
        return (
            all(t.status == "reached" for t in self.phases.values())
            and min(self.box_min_distance, self.robot_min_distance) > 0
        )


def carry(
    robot: Robot | None = None, *, dt: float = 0.02, duration: float = 20.0, circulation: bool = True
) -> CarryResult:
    """Run the carry demo (panda). ``robot`` is modified (the box is attached, then detached)."""
    robot = load_robot("panda") if robot is None else robot
    scene, box = carry_scene()
    top = box.pose.translation + [0.0, 0.0, BOX_SIZE[2] / 2]
    place = np.array([0.5, -0.42, 0.34])
    q_pre = hand_ik(robot, TOOL, top + [0.0, 0.0, 0.12], robot.q0)
    q_grasp = None if q_pre is None else hand_ik(robot, TOOL, top - [0.0, 0.0, 0.03], q_pre)
    q_place = None if q_grasp is None else hand_ik(robot, TOOL, place + [0.0, 0.0, 0.03], q_grasp)
    if q_pre is None or q_grasp is None or q_place is None:
        raise RuntimeError("carry: IK found no pre-grasp/grasp/place configuration")
    phases: dict[str, Trajectory] = {}
    dmin = math.inf
    opts: dict[str, Any] = {"dt": dt, "duration": duration, "circulation": circulation}
    f1 = _field(robot, scene)
    phases["approach"] = _reach(f1, robot.q0, q_pre, **opts)
    dmin = min(dmin, min(true_min_distance(f1, q) for q in phases["approach"].q))
    scene.remove("box")
    f2 = _field(robot, scene)
    phases["descend"] = _reach(f2, phases["approach"].q[-1], q_grasp, saturation=0.5, **opts)
    dmin = min(dmin, min(true_min_distance(f2, q) for q in phases["descend"].q))
    q2 = phases["descend"].q[-1]
    blind = _reach(f2, q2, q_place, **opts)  # the carry planned blind (box not attached), for comparison
    robot.attach(box, TOOL, q=q2)
    f3 = _field(robot, scene)
    phases["carry"] = _reach(f3, q2, q_place, **opts)
    held = _involves("box")
    box_min = min(true_min_distance(f3, q, held) for q in phases["carry"].q)
    blind_min = min(true_min_distance(f3, q, held) for q in blind.q)
    dmin = min(dmin, min(true_min_distance(f3, q) for q in phases["carry"].q))
    robot.detach("box", q=phases["carry"].q[-1])
    return CarryResult(phases, box_min, dmin, blind_min, {"blind_status": blind.status, "q_place": q_place})


def _reach(
    field: DistanceField, q_start: np.ndarray, q_goal: np.ndarray, *, dt: float, duration: float,
    circulation: bool = True, saturation: float = 1.0,
) -> Trajectory:  # fmt: skip
    """One CCBF-QP (or CBF-QP) run of the goal potential from ``q_start`` to ``q_goal``."""
    ctrl = _controller(field, q_goal, circulation=circulation)
    nominal = GoalPotential(q_goal, gain=1.0, saturation=saturation)
    return simulate(ctrl, nominal, q_start, dt=dt, duration=duration)


def _involves(name: str):
    return lambda label: name in label.split(" | ")


@dataclass(frozen=True)
class SweepOutcome:
    """One scene of :func:`attached_sweep`: the true smallest box distance with and without attaching."""

    seed: int
    kind: str
    attached_min: float
    invisible_min: float
    attached_status: str
    invisible_status: str
    #: the same box as a plain obstacle at its start pose: its distance to the hand holding it (< 0:
    #: the filter starts "in collision" with what it holds and pushes the hand off it)
    plain_start: float = math.nan


def attached_sweep(
    robot: Robot, count: int, *, kind: str = "obstacle", seed: int = 0, dt: float = 0.02, duration: float = 4.0
) -> list[SweepOutcome]:
    """``count`` random scenes (see the module docstring); ``robot`` is left without attachment."""
    if kind not in ("obstacle", "self"):
        raise ValueError(f"kind must be 'obstacle' or 'self', got {kind!r}")
    with warnings.catch_warnings():
        return _sweep(robot, count, kind, seed, dt, duration)


def _sweep(robot: Robot, count: int, kind: str, seed: int, dt: float, duration: float) -> list[SweepOutcome]:
    out: list[SweepOutcome] = []
    s = seed
    while len(out) < count and s < seed + 40 * count:
        rng = np.random.default_rng(s)
        s += 1
        size = tuple(rng.uniform([0.03, 0.03, 0.08], [0.08, 0.08, 0.25]))
        box = Box("held", size, color=(0.95, 0.55, 0.15, 1.0))
        pose = [0.0, 0.0, size[2] / 2 - 0.01]
        robot.attach(box, TOOL, pose=pose)
        try:
            problem = _problem(robot, rng, kind)
            if problem is None:
                continue
            q_start, q_goal, scene = problem
            if kind == "self":  # the goal is inside the arm on purpose: the goal checks' warnings are expected
                warnings.filterwarnings("ignore", message=".*(D\\(q_goal\\)|beta\\(D\\(q_goal\\)\\)).*")
            f_att = _field(robot, scene)
            att = _reach(f_att, q_start, q_goal, dt=dt, duration=duration)
            held = _involves("held")
            att_min = min(true_min_distance(f_att, q, held) for q in att.q)
            robot.detach("held")
            inv = _reach(_field(robot, scene), q_start, q_goal, dt=dt, duration=duration)
            robot.attach(box, TOOL, pose=pose)  # measure the invisible run with the box's pairs
            inv_min = min(true_min_distance(f_att, q, held) for q in inv.q)
            plain = _plain_start(robot, scene, q_start)
            out.append(SweepOutcome(s - 1, kind, att_min, inv_min, att.status, inv.status, plain))
        finally:
            if "held" in robot.attached:
                robot.detach("held")
    return out


def _plain_start(robot: Robot, scene: Scene | None, q: np.ndarray) -> float:
    """Distance between the robot (nothing attached) and the held box put in the scene at its pose at q."""
    record = robot.attached["held"]
    box = robot.detach("held", q=q)  # the same box, a plain obstacle where the hand holds it
    try:
        plain = Scene([*(list(scene) if scene is not None else []), box])
        return true_min_distance(DistanceField(robot, plain), q, _involves("held"))
    finally:
        robot.attach(record.obstacle, TOOL, pose=record.pose)


def _problem(robot: Robot, rng: np.random.Generator, kind: str):
    """(q_start, q_goal, scene) whose straight joint path drives the held box into something."""
    probe = _field(robot, None)
    held = _involves("held")
    for _ in range(50):
        q_start = robot.random_configuration(rng)
        if probe(q_start).D <= 0.02:
            continue
        if kind == "self":
            q_goal = robot.random_configuration(rng)
            if true_min_distance(probe, q_goal, held) >= -0.01:  # the box must end inside a link
                continue
            return q_start, q_goal, None
        q_goal = robot.random_configuration(rng)
        if probe(q_goal).D <= 0.02:
            continue
        q_mid = robot.integrate(q_start, 0.5 * _difference(robot, q_start, q_goal))
        data = robot.model.createData()
        import pinocchio as pin

        pin.framesForwardKinematics(robot.model, data, q_mid)
        centre = (data.oMf[robot.model.getFrameId(TOOL)] * robot.attached["held"].pose).translation
        if centre[2] < 0.1:
            continue
        scene = Scene([Box("block", tuple(rng.uniform(0.08, 0.2, 3)), pose=centre)])
        f = _field(robot, scene)
        if min(f(q_start).D, f(q_goal).D) <= 0.01:
            continue
        return q_start, q_goal, scene
    return None


def _difference(robot: Robot, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    import pinocchio as pin

    return pin.difference(robot.model, a, b)


def format_sweep(rows: list[SweepOutcome]) -> str:
    """Counts of scenes with a negative true box distance, attached vs invisible."""
    lines = [
        f"{'kind':9s} {'scenes':>6s} {'attached: hits':>15s} {'min d':>9s} {'invisible: hits':>16s} {'min d':>9s}"
        f" {'plain obstacle: d<0 at start':>29s}"
    ]
    for kind in ("obstacle", "self"):
        sel = [r for r in rows if r.kind == kind]
        if not sel:
            continue
        a = [r.attached_min for r in sel]
        b = [r.invisible_min for r in sel]
        lines.append(
            f"{kind:9s} {len(sel):6d} {sum(x < 0 for x in a):15d} {min(a) * 1e3:7.1f}mm {sum(x < 0 for x in b):16d} {min(b) * 1e3:7.1f}mm"
            f" {sum(r.plain_start < 0 for r in sel):29d}"
        )
    return "\n".join(lines)
