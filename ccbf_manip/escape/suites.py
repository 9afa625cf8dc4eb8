r"""Generated, seeded escape benchmark scenes.

A scene is a :class:`SceneSpec`: plain numbers and strings (robot name, start and goal
configurations, obstacle tables in the TOML scene-file format of :mod:`ccbf_manip.scene`),
so that it pickles cheaply to a Dask worker, which builds the Pinocchio/Coal objects itself
(:func:`build_problem`).

Every scene of every suite is a reaching motion whose *straight joint-space path* from start
to goal q(s) = q_s ⊕ s (q_g ⊖ q_s) runs the robot into the obstacles, built from the hand
positions p(s) along that path:

* ``single`` — one obstacle across the path at p(s), s ~ U(0.35, 0.65): a wall segment across
  dp/ds, a pillar from the floor or a sphere (sizes of the demos' wall and pillar);
* ``clutter`` — three smaller obstacles at p(0.3), p(0.5), p(0.7) (jittered);
* ``shelf`` — two open box cells (bottom, top, two sides, back; the opening faces the robot
  base), one around the start hand position and one around the goal hand position: reach out
  of one cell and into the other;
* ``passage`` — a finite wall across the hand path at p(s) (normal along dp/ds) with a slot
  centred at p(s), narrower than the straight path needs (the straight path collides).

Validity of every scene (rejection sampling, :data:`MAX_ATTEMPTS` tries per scene):
D(q_s) ≥ :data:`START_MIN_D` and D(q_g) ≥ :data:`GOAL_MIN_D` for the benchmark field
(h = 0.01, δ = h ln m + 0.02, so D > 0 ⇒ every distance > 2 cm; D(q_g) ≥ 0.06 gives
β(D(q_g)) = 0.5 − 10·0.06 < 0, Assumption 1-7), the hand moves at least
:data:`MIN_HAND_TRAVEL` (scaled per robot), and the straight path reaches D < 0 somewhere.

Scene ``i`` of ``(robot, suite, seed)`` depends only on those four values (its own
``numpy.random.SeedSequence``), never on how many scenes are generated or where.
"""

from __future__ import annotations

import functools
import math
import zlib
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np
import pinocchio as pin

import ccbf_manip as cm

from ..exceptions import ConfigurationError, SceneError

__all__ = [
    "GOAL_MIN_D",
    "MAX_ATTEMPTS",
    "MIN_HAND_TRAVEL",
    "ROBOTS",
    "START_MIN_D",
    "SUITES",
    "Problem",
    "RobotSetup",
    "SceneSpec",
    "build_problem",
    "generate_scene",
    "generate_suite",
    "robot_for",
    "straight_path_min_D",
]

#: Suites and what they test (see the module docstring).
SUITES: dict[str, str] = {
    "single": "one obstacle across the straight joint path",
    "clutter": "three obstacles along the straight joint path",
    "shelf": "reach out of one open box cell and into another",
    "passage": "a wall with a slot narrower than the straight path needs",
}
#: D(q_start) lower bound (m above the 2 cm clearance).
START_MIN_D = 0.03
#: D(q_goal) lower bound: β(D(q_g)) = 0.5 − 10·0.06 = −0.1 < 0 (Assumption 1-7).
GOAL_MIN_D = 0.06
#: Minimum hand displacement start → goal (m, times the robot's ``size_scale``).
MIN_HAND_TRAVEL = 0.3
#: Rejection-sampling budget per scene.
MAX_ATTEMPTS = 400
#: Softmin smoothing h and clearance of the benchmark field (the demos' values).
SMOOTHING = 0.01
CLEARANCE = 0.02


@dataclass(frozen=True)
class RobotSetup:
    """How the suites sample one robot.

    Attributes:
        home:
            Configuration (size nq) around which starts and goals are sampled; ``None``: the
            robot's ``q0`` (SRDF posture).
        disable_collisions:
            Extra link pairs removed from self-collision: pairs one joint apart whose distance
            barely changes (measured over 100 perturbed home postures; e.g. kinova link_3–link_5
            stays at 0.072 m), which would pin D below β's zero crossing.
        hand_frame:
            Frame whose origin is "the hand" (``None``: the model's last frame).
        yaw_range:
            Joint 0 (base yaw) offset of start/goal from home, uniform in ±yaw_range.
        amplitude:
            Offset of the other joints from home, uniform in ±amplitude (rad).
        self_collision:
            Whether the field has robot–robot pairs.
        planar:
            The robot lives in the plane z = 0: obstacles are prisms along z.
        size_scale:
            Obstacle sizes and distances are multiplied by this.
        slot:
            Width range (m) of the ``passage`` slot.
        approach_axis:
            Axis (``"x"``, ``"y"``, ``"z"``) of the hand frame along which the tool points (the
            ``shelf`` cells open against it); ``None``: the direction from three joints up.
        cell_back:
            Distance (m, × scale) from the hand to the back plate of a ``shelf`` cell.
        free_sampling:
            Sample start and goal uniformly in ``[-free_sampling, free_sampling]`` on every
            coordinate instead of around ``home`` (point robot).
    """

    home: tuple[float, ...] | None
    disable_collisions: tuple[tuple[str, str], ...] = ()
    hand_frame: str | None = None
    yaw_range: float = 1.4
    amplitude: float = 0.5
    self_collision: bool = True
    planar: bool = False
    size_scale: float = 1.0
    free_sampling: float | None = None
    slot: tuple[float, float] = (0.05, 0.12)
    approach_axis: str | None = None
    cell_back: float = 0.15


#: Robots the suites know (registry names).
ROBOTS: dict[str, RobotSetup] = {
    # the demos' postures (scenarios/*.toml) with base yaw 0
    "ur5": RobotSetup((0.0, -1.2, 1.5, -1.9, -1.57, 0.0), (("wrist_1_link", "ee_link"),), hand_frame="tool0"),
    "panda": RobotSetup((0.0, 0.3, 0.0, -1.9, 0.0, 2.2, 0.785), hand_frame="panda_hand_tcp", approach_axis="z"),
    "z1": RobotSetup(
        (0.0, 1.5, -0.8, -0.5, 0.0, 0.0),
        (("link04", "link06"), ("link00", "link02"), ("link04", "gripperStator"), ("link03", "link06")),
        cell_back=0.3,
    ),
    "xarm7": RobotSetup((0.0, 0.3, 0.0, 1.4, 0.0, 1.1, 0.0), (("link2", "link4"),), hand_frame="link_eef"),
    "kinova": RobotSetup(
        None,
        (
            ("j2s6s200_link_3", "j2s6s200_link_5"),
            ("j2s6s200_link_4", "j2s6s200_link_6"),
            ("j2s6s200_link_base", "j2s6s200_link_2"),
        ),
    ),
    "planar_4dof": RobotSetup(
        (0.0, 0.0, 0.0, 0.0),
        hand_frame="tip",
        yaw_range=math.pi,
        amplitude=1.2,
        self_collision=False,
        planar=True,
        size_scale=2.5,
        slot=(0.1, 0.25),
    ),
    "point_2d": RobotSetup(
        None,
        hand_frame="point",
        self_collision=False,
        planar=True,
        size_scale=4.0,
        free_sampling=2.0,
        slot=(0.02, 0.05),
    ),
}


@dataclass
class SceneSpec:
    """One benchmark scene: plain data, picklable and JSON-able.

    Attributes:
        robot, suite, index, seed:
            Where it comes from (:func:`generate_scene` rebuilds it from these).
        start, goal:
            Configurations (size nq).
        obstacles:
            Obstacle tables in the scene-file format (``type``, ``name``, ``position``, ``rpy``,
            shape keys), as accepted by :meth:`ccbf_manip.Scene.from_dict`.
        duration:
            Simulated horizon (s).
        attempts:
            Rejection-sampling draws it took.
    """

    robot: str
    suite: str
    index: int
    seed: int
    start: list[float]
    goal: list[float]
    obstacles: list[dict[str, Any]] = field(default_factory=list)
    duration: float = 20.0
    attempts: int = 1

    def to_dict(self) -> dict[str, Any]:
        """A JSON-able dict (inverse: :meth:`from_dict`)."""
        return asdict(self)

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> SceneSpec:
        """Rebuild from :meth:`to_dict` output."""
        return cls(**data)

    @property
    def key(self) -> str:
        """``robot/suite/seed/index``: unique per scene."""
        return f"{self.robot}/{self.suite}/{self.seed}/{self.index}"


@dataclass
class Problem:
    """The Pinocchio/Coal objects of one scene, built in the process that runs it."""

    spec: SceneSpec
    robot: cm.Robot
    scene: cm.Scene
    field: cm.DistanceField
    start: np.ndarray
    goal: np.ndarray


# ----------------------------------------------------------------------------------------
# building (per process)
# ----------------------------------------------------------------------------------------
def _setup(robot: str) -> RobotSetup:
    if robot not in ROBOTS:
        raise ConfigurationError(f"robot must be one of {sorted(ROBOTS)} for the escape suites, got {robot!r}")
    return ROBOTS[robot]


@functools.cache
def robot_for(name: str) -> cm.Robot:
    """The robot with the suite's extra disabled pairs, loaded once per process."""
    setup = _setup(name)
    robot = cm.load_robot(name)
    for a, b in setup.disable_collisions:
        robot.disabled_pairs.add(frozenset((a, b)))
    return robot


def benchmark_field(robot: cm.Robot, scene: cm.Scene, *, self_collision: bool) -> cm.DistanceField:
    """The demos' field: h = 0.01, δ = h ln m + 0.02 (D > 0 ⇒ every distance > 2 cm, paper §IV-A)."""
    probe = cm.DistanceField(robot, scene, smoothing=SMOOTHING, self_collision=self_collision)
    margin = SMOOTHING * math.log(probe.m) + CLEARANCE
    return cm.DistanceField(robot, scene, smoothing=SMOOTHING, self_collision=self_collision, margin=margin)


def build_problem(spec: SceneSpec) -> Problem:
    """Robot (cached per process), scene, benchmark field, start and goal of ``spec``."""
    robot = robot_for(spec.robot)
    scene = cm.Scene.from_dict({"obstacle": spec.obstacles}) if spec.obstacles else cm.Scene()
    dfield = benchmark_field(robot, scene, self_collision=_setup(spec.robot).self_collision)
    start = robot.check_configuration(np.asarray(spec.start, dtype=float), name="spec.start")
    goal = robot.check_configuration(np.asarray(spec.goal, dtype=float), name="spec.goal")
    return Problem(spec, robot, scene, dfield, start, goal)


def straight_path_min_D(dfield: cm.DistanceField, start: np.ndarray, goal: np.ndarray, *, samples: int = 41) -> float:
    """Min over s ∈ [0, 1] (``samples`` points) of D(q_s ⊕ s (q_g ⊖ q_s))."""
    model = dfield.robot.model
    return min(dfield(pin.interpolate(model, start, goal, float(s))).D for s in np.linspace(0.0, 1.0, samples))


# ----------------------------------------------------------------------------------------
# sampling
# ----------------------------------------------------------------------------------------
def _scene_rng(robot: str, suite: str, seed: int, index: int) -> np.random.Generator:
    tag = zlib.crc32(f"{robot}/{suite}".encode())
    return np.random.default_rng(np.random.SeedSequence([int(seed), int(index), tag]))


def _in_limits(robot: cm.Robot, q: np.ndarray) -> bool:
    return bool(np.all(q >= robot.lower - 1e-12) and np.all(q <= robot.upper + 1e-12))


def _sample_pair(robot: cm.Robot, setup: RobotSetup, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """Start and goal: home ⊕ offsets, base yaws on either side (|Δyaw| ≥ 0.6·yaw_range)."""
    if setup.free_sampling is not None:
        a = setup.free_sampling
        return rng.uniform(-a, a, robot.nq), rng.uniform(-a, a, robot.nq)
    home = np.asarray(setup.home if setup.home is not None else robot.q0, dtype=float)
    out = []
    yaw_s = rng.uniform(-setup.yaw_range, setup.yaw_range)
    lo = 0.6 * setup.yaw_range
    gap = rng.uniform(lo, 2 * setup.yaw_range)
    yaw_g = yaw_s + gap if yaw_s + gap <= setup.yaw_range else yaw_s - gap
    for yaw in (yaw_s, yaw_g):
        dq = rng.uniform(-setup.amplitude, setup.amplitude, robot.nv)
        dq[0] = yaw
        out.append(pin.integrate(robot.model, home, dq))
    return out[0], out[1]


class _Kinematics:
    """Hand positions along the straight joint path."""

    def __init__(self, robot: cm.Robot, frame: str | None, axis: str | None = None) -> None:
        self.axis = axis
        self.model = robot.model
        self.data = robot.model.createData()
        self.fid = robot.model.getFrameId(frame) if frame is not None else robot.model.nframes - 1
        if self.fid >= robot.model.nframes:
            raise ConfigurationError(f"hand_frame {frame!r} is not a frame of robot {robot.name!r}")

    def hand(self, q: np.ndarray) -> np.ndarray:
        pin.framesForwardKinematics(self.model, self.data, q)
        return np.array(self.data.oMf[self.fid].translation)

    def approach(self, q: np.ndarray) -> np.ndarray:
        """How the arm reaches in.

        The hand frame's ``axis`` column if given, else the unit direction from the joint three
        joints above the hand to the hand.
        """
        pin.framesForwardKinematics(self.model, self.data, q)
        if self.axis is not None:
            return np.array(self.data.oMf[self.fid].rotation[:, "xyz".index(self.axis)])
        j = max(1, self.model.njoints - 3)
        d = np.array(self.data.oMf[self.fid].translation) - np.array(self.data.oMi[j].translation)
        n = float(np.linalg.norm(d))
        return d / n if n > 1e-9 else np.array([1.0, 0.0, 0.0])

    def along(self, start: np.ndarray, goal: np.ndarray, s: float) -> tuple[np.ndarray, np.ndarray]:
        """Hand position p(s) and unit direction dp/ds (finite difference)."""
        p = self.hand(pin.interpolate(self.model, start, goal, s))
        p2 = self.hand(pin.interpolate(self.model, start, goal, min(s + 0.02, 1.0)))
        p1 = self.hand(pin.interpolate(self.model, start, goal, max(s - 0.02, 0.0)))
        d = p2 - p1
        n = float(np.linalg.norm(d))
        return p, (d / n if n > 1e-9 else np.array([1.0, 0.0, 0.0]))


def _r(x: float) -> float:
    return round(float(x), 6)


def _vec(v: Any) -> list[float]:
    return [_r(x) for x in v]


def _blob(name: str, p: np.ndarray, rng: np.random.Generator, size: float, planar: bool) -> dict[str, Any]:
    """A sphere, box or vertical cylinder of characteristic radius ``size`` centred at p."""
    kinds = ("cylinder", "box") if planar else ("sphere", "box", "cylinder")
    kind = kinds[int(rng.integers(len(kinds)))]
    yaw = rng.uniform(-math.pi, math.pi)
    pos = _vec((p[0], p[1], 0.0) if planar else p)
    if kind == "sphere":
        return {"type": "sphere", "name": name, "radius": _r(size), "position": pos}
    if kind == "box":
        h = 2.0 if planar else 2 * size * rng.uniform(0.8, 1.4)
        return {
            "type": "box",
            "name": name,
            "size": _vec((1.6 * size, 1.6 * size, h)),
            "position": pos,
            "rpy": [0.0, 0.0, _r(yaw)],
        }
    length = 2.0 if planar else 2 * size * rng.uniform(1.0, 2.0)
    return {"type": "cylinder", "name": name, "radius": _r(size), "length": _r(length), "position": pos}


def _across(
    name: str, p: np.ndarray, d: np.ndarray, rng: np.random.Generator, scale: float, planar: bool
) -> dict[str, Any]:
    """One obstacle across the hand's motion ``d`` at p, like the demos' wall and pillar.

    A wall segment (thickness 4–10 cm, width 30–50 cm across d, height 30–60 cm), a pillar
    (vertical cylinder, radius 8–15 cm, from the floor to 10–30 cm above p) or a sphere
    (radius 12–20 cm), all × scale (planar robots: wall or cylinder, long in z).
    """
    kinds = ("wall", "pillar") if planar else ("wall", "pillar", "sphere")
    kind = kinds[int(rng.integers(len(kinds)))]
    if kind == "sphere":
        return {"type": "sphere", "name": name, "radius": _r(scale * rng.uniform(0.12, 0.2)), "position": _vec(p)}
    if kind == "pillar":
        r = scale * rng.uniform(0.08, 0.15)
        if planar:
            return {"type": "cylinder", "name": name, "radius": _r(r), "length": 2.0, "position": _vec((p[0], p[1], 0))}
        top = max(p[2], 0.0) + scale * rng.uniform(0.1, 0.3)
        return {
            "type": "cylinder",
            "name": name,
            "radius": _r(r),
            "length": _r(top),
            "position": _vec((p[0], p[1], top / 2)),
        }
    n = d.copy()
    n[2] = 0.0
    if np.linalg.norm(n) < 1e-9:
        n = np.array([1.0, 0.0, 0.0])
    R = _frame(n, np.array([0.0, 0.0, 1.0]))
    size = (
        scale * rng.uniform(0.04, 0.1),
        scale * rng.uniform(0.3, 0.5),
        2.0 if planar else scale * rng.uniform(0.3, 0.6),
    )
    return _plate(name, np.array([p[0], p[1], 0.0]) if planar else p, R, size)


def _plate(name: str, center: np.ndarray, R: np.ndarray, size: tuple[float, float, float]) -> dict[str, Any]:
    rpy = pin.rpy.matrixToRpy(R)
    return {"type": "box", "name": name, "size": _vec(size), "position": _vec(center), "rpy": _vec(rpy)}


def _frame(x: np.ndarray, up: np.ndarray) -> np.ndarray:
    """Rotation with first column x and third column as close to ``up`` as possible."""
    x = x / np.linalg.norm(x)
    z = up - (up @ x) * x
    if np.linalg.norm(z) < 1e-6:
        z = np.array([0.0, 1.0, 0.0]) - x[1] * x
    z = z / np.linalg.norm(z)
    return np.column_stack((x, np.cross(z, x), z))


def _cell(
    prefix: str, p: np.ndarray, approach: np.ndarray, rng: np.random.Generator, scale: float, planar: bool, back: float
) -> list[dict[str, Any]]:
    """An open box cell around the hand position p, open against the ``approach`` direction.

    Back plate ``back`` (× scale) beyond p along ``approach``; four side plates (two in the plane
    for a planar robot) around it; the opening faces the arm.
    """
    a = approach.copy()
    if planar:
        a[2] = 0.0
    if np.linalg.norm(a) < 1e-9:
        a = np.array([1.0, 0.0, 0.0])
    R = _frame(a, np.array([0.0, 0.0, 1.0]) if abs(a[2]) < 0.9 * np.linalg.norm(a) else np.array([1.0, 0.0, 0.0]))
    w, h, d = (scale * rng.uniform(0.4, 0.5), scale * rng.uniform(0.4, 0.5), scale * rng.uniform(0.2, 0.26))
    t = 0.02 * scale
    p = np.array([p[0], p[1], 0.0]) if planar else p
    ax, ay, az = R[:, 0], R[:, 1], R[:, 2]
    c = p + ax * (back * scale - d / 2)
    zlen = 2.0 if planar else h + t
    plates = [
        _plate(f"{prefix}_back", c + ax * (d / 2), R, (t, w + t, zlen)),
        _plate(f"{prefix}_left", c + ay * (w / 2), R, (d, t, zlen)),
        _plate(f"{prefix}_right", c - ay * (w / 2), R, (d, t, zlen)),
    ]
    if not planar:
        plates += [
            _plate(f"{prefix}_bottom", c - az * (h / 2), R, (d, w + t, t)),
            _plate(f"{prefix}_top", c + az * (h / 2), R, (d, w + t, t)),
        ]
    return plates


def _wall(
    p: np.ndarray, normal: np.ndarray, rng: np.random.Generator, scale: float, planar: bool, slot: tuple[float, float]
) -> list[dict[str, Any]]:
    """Two plates across ``normal`` at p leaving a slot centred at p, of width U(*slot) (m)."""
    up = np.array([0.0, 0.0, 1.0])
    n = normal.copy()
    if planar:
        n[2] = 0.0
        if np.linalg.norm(n) < 1e-9:
            n = np.array([1.0, 0.0, 0.0])
    R = _frame(n, up)
    ay = R[:, 1]
    gap = rng.uniform(*slot)
    width = scale * rng.uniform(0.25, 0.35)
    height = 2.0 if planar else scale * rng.uniform(0.4, 0.6)
    t = 0.03 * scale
    c = np.array([p[0], p[1], 0.0]) if planar else p
    off = gap / 2 + width / 2
    return [
        _plate("wall_left", c + ay * off, R, (t, width, height)),
        _plate("wall_right", c - ay * off, R, (t, width, height)),
    ]


def _obstacles(
    suite: str, kin: _Kinematics, start: np.ndarray, goal: np.ndarray, setup: RobotSetup, rng: np.random.Generator
) -> list[dict[str, Any]]:
    sc, planar = setup.size_scale, setup.planar
    if suite == "single":
        p, d = kin.along(start, goal, rng.uniform(0.35, 0.65))
        return [_across("obstacle", p, d, rng, sc, planar)]
    if suite == "clutter":
        out = []
        for k, s in enumerate((0.3, 0.5, 0.7)):
            p, _ = kin.along(start, goal, s + rng.uniform(-0.04, 0.04))
            p = p + sc * rng.normal(0.0, 0.03, 3) * (np.array([1, 1, 0]) if planar else 1.0)
            out.append(_blob(f"obstacle{k}", p, rng, sc * rng.uniform(0.08, 0.13), planar))
        return out
    if suite == "shelf":
        cells = []
        for tag, q in (("cellA", start), ("cellB", goal)):
            p, a = kin.hand(q), kin.approach(q)
            if setup.free_sampling is not None:  # a point has no arm: random opening
                ang = rng.uniform(-math.pi, math.pi)
                a = np.array([math.cos(ang), math.sin(ang), 0.0])
            cells += _cell(tag, p, a, rng, sc, planar, setup.cell_back)
        return cells
    if suite == "passage":
        p, d = kin.along(start, goal, rng.uniform(0.4, 0.6))
        return _wall(p, d, rng, sc, planar, setup.slot)
    raise ConfigurationError(f"suite must be one of {sorted(SUITES)}, got {suite!r}")


def default_duration(suite: str) -> float:
    """Simulated horizon per suite (s): 20 s for ``single``, 30 s otherwise."""
    return 20.0 if suite == "single" else 30.0


def generate_scene(
    robot: str, suite: str, *, seed: int = 0, index: int = 0, duration: float | None = None
) -> SceneSpec:
    """Scene ``index`` of ``(robot, suite, seed)`` (see the module docstring).

    Raises:
        ConfigurationError:
            Unknown ``robot`` or ``suite``.
        SceneError:
            No valid scene within :data:`MAX_ATTEMPTS` draws.
    """
    setup = _setup(robot)
    if suite not in SUITES:
        raise ConfigurationError(f"suite must be one of {sorted(SUITES)}, got {suite!r}")
    rob = robot_for(robot)
    kin = _Kinematics(rob, setup.hand_frame, setup.approach_axis)
    rng = _scene_rng(robot, suite, seed, index)
    free = benchmark_field(rob, cm.Scene(), self_collision=setup.self_collision)
    for attempt in range(1, MAX_ATTEMPTS + 1):
        start, goal = _sample_pair(rob, setup, rng)
        if not (_in_limits(rob, start) and _in_limits(rob, goal)):
            continue
        if free(start).D < START_MIN_D or free(goal).D < GOAL_MIN_D:
            continue
        if np.linalg.norm(kin.hand(goal) - kin.hand(start)) < MIN_HAND_TRAVEL * setup.size_scale:
            continue
        obstacles = _obstacles(suite, kin, start, goal, setup, rng)
        spec = SceneSpec(
            robot,
            suite,
            int(index),
            int(seed),
            _vec(start),
            _vec(goal),
            obstacles,
            default_duration(suite) if duration is None else float(duration),
            attempt,
        )
        prob = build_problem(spec)
        if prob.field(prob.start).D < START_MIN_D or prob.field(prob.goal).D < GOAL_MIN_D:
            continue
        if straight_path_min_D(prob.field, prob.start, prob.goal) >= 0.0:
            continue
        return spec
    raise SceneError(
        f"no valid {suite!r} scene for robot {robot!r} (seed {seed}, index {index}) in {MAX_ATTEMPTS} draws"
    )


def generate_suite(
    robot: str, suite: str, scenes: int, *, seed: int = 0, duration: float | None = None
) -> list[SceneSpec]:
    """Scenes 0 … ``scenes`` − 1 of ``(robot, suite, seed)`` (each independently seeded)."""
    if scenes < 1:
        raise ValueError(f"scenes must be >= 1, got {scenes}")
    return [generate_scene(robot, suite, seed=seed, index=i, duration=duration) for i in range(scenes)]
