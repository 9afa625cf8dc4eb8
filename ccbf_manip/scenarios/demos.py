r"""Demos on example-robot-data arms, and the "filter any velocity" teleoperation loop.

Each goal-reaching demo is a TOML scene file shipped next to this module
(``ccbf_manip/scenarios/*.toml``); ``ccbf-manip demo NAME`` and
``ccbf-manip run FILE.toml`` load them with :func:`load_scenario`. In every one the plain
CBF-QP (paper eq. 1) stops at a spurious equilibrium against the obstacle and the CCBF-QP
(eq. 2) reaches the goal; ``tests/test_demos.py`` checks both outcomes headless, and
:func:`robustness` re-runs them from perturbed starts.

Scene file format (every section but ``[[obstacle]]`` is optional unless noted)::

    [demo]                      # name, title, description (free text)
    [robot]                     # required: name = "panda" (registry) or urdf = "file.urdf"
                                # srdf, package_dirs, locked_joints, collision = "convex"
                                # disable_collisions = [["linkA", "linkB"], ...]
    [start]  q = [...]          # required (size nq)
    [goal]   q = [...]          # required (size nq)
    [field]                     # smoothing h, margin δ or clearance (δ = h ln m + clearance),
                                # self_collision, joint_limits, joint_limit_gain, squared
    [controller]                # alpha = η (α(D) = −η D), beta = [a, b] (β(D) = a − b D),
                                # velocity_limit = "urdf" | number | [..], omega_pairs = [[i, j], ...],
                                # omega_sign = ±1, circulation = true
    [nominal]                   # gain c, power p (V = Σ c|e_i|^p), saturation (‖u_d‖∞ cap)
    [simulation]                # dt, duration, goal_tolerance, stuck_speed, stuck_time
    [viewer]                    # camera = [x, y, z], frame = "tool0"
    [[obstacle]]                # see ccbf_manip.scene (sphere, box, cylinder, capsule, mesh)

Parameter choices common to the demos (documented per file):

* softmin h = 0.01 m with δ = h ln m + clearance, so that D > 0 guarantees every distance
  > ``clearance`` (2 cm) — the bound min F ≥ softmin − h ln m of paper §IV-A;
* α(D) = −η D with η = 1 s⁻¹;
* β(D) = a − b D with a = 0.5 rad/s (< r, the smallest URDF velocity limit, Assumption 1-7)
  and b chosen so that β crosses zero at about half of D(q_g), hence β(D(q_g)) < 0 — the
  controller checks both;
* u_d = −∇V for V = ½‖q − q_g‖² (gain 0.5, power 2), saturated at 1 rad/s;
* default Ω (:func:`~ccbf_manip.omega.default_omega`): joint pairs (1,2), (3,4), (5,6); for
  panda (n = 7, odd, §IV-C) the last joint is in the kernel of Ω.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Mapping

import numpy as np
import pinocchio as pin

from ..exceptions import ScenarioFormatError
from ..controller import CCBFController, LinearAlpha, LinearBeta
from ..distance import DistanceField
from ..nominal import GoalPotential
from ..omega import default_omega, omega_from_pairs
from ..robot import Robot, load_robot
from ..scene import Box, Scene, Sphere
from ..simulate import Trajectory
from .paper import PaperScenario, outcome_row, outcome_table

try:  # Python >= 3.11
    import tomllib
except ModuleNotFoundError:  # pragma: no cover
    import tomli as tomllib  # type: ignore[no-redef]

__all__ = [
    "DEMOS", "DEFAULT_DEMO", "DemoScenario", "ScenarioFormatError", "demo_names", "demo_path", "load_demo",
    "load_scenario", "compare", "robustness", "teleop", "TeleopResult", "outcome_row", "outcome_table",
]

HERE = Path(__file__).resolve().parent

#: Goal-reaching demos: name -> TOML file next to this module.
DEMOS: dict[str, str] = {
    "panda_wall": "panda_wall.toml",
    "ur5_pillar": "ur5_pillar.toml",
    "z1_wall": "z1_wall.toml",
}
#: The demo run by ``ccbf-manip demo`` without a name.
DEFAULT_DEMO = "panda_wall"
#: Demos that are not goal-reaching scene files (see :func:`teleop`).
SPECIAL_DEMOS = {"teleop": "filter any velocity: a scripted teleoperation signal through the filter at 100 Hz"}


@dataclass
class DemoScenario(PaperScenario):
    """A goal-reaching scenario built from a scene file (see the module docstring).

    Adds to :class:`~ccbf_manip.scenarios.paper.PaperScenario`: ``title``, ``description``,
    ``viewer_options`` (camera, frame) and ``source`` (the file).
    """

    title: str = ""
    description: str = ""
    viewer_options: dict[str, Any] = field(default_factory=dict)
    source: Path | None = None

    def run(self, circulation: bool = True, *, progress: bool = False, callback: Callable | None = None,
            **options: Any) -> Trajectory:
        """Simulate from the start; ``progress=True`` shows a tqdm bar (simulated time)."""
        bar = None
        cb = callback
        if progress:
            from tqdm import tqdm

            duration = options.get("duration") or self.duration
            bar = tqdm(total=round(duration, 2), desc=("CCBF-QP" if circulation else "CBF-QP ") + f" {self.name}",
                       unit="s", leave=False, disable=None, bar_format="{l_bar}{bar}| {n:.1f}/{total:.0f} s sim [{elapsed}]")

            def cb(k, t, q, u, info):  # noqa: ANN001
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


# ----------------------------------------------------------------------------------------
# loading
# ----------------------------------------------------------------------------------------
_SECTIONS = {
    "demo": {"name", "title", "description"},
    "robot": {"name", "urdf", "srdf", "package_dirs", "locked_joints", "collision", "posture", "disable_collisions"},
    "start": {"q"},
    "goal": {"q"},
    "field": {"smoothing", "margin", "clearance", "self_collision", "joint_limits", "joint_limit_gain", "squared"},
    "controller": {"alpha", "beta", "velocity_limit", "omega_pairs", "omega_sign", "circulation"},
    "nominal": {"gain", "power", "saturation"},
    "simulation": {"dt", "duration", "goal_tolerance", "stuck_speed", "stuck_time"},
    "viewer": {"camera", "frame"},
    "obstacle": None,  # checked by ccbf_manip.scene
}


def demo_names() -> list[str]:
    """Names accepted by ``ccbf-manip demo``."""
    return list(DEMOS) + list(SPECIAL_DEMOS)


def demo_path(name: str) -> Path:
    """The scene file of a goal-reaching demo."""
    if name not in DEMOS:
        raise KeyError(f"unknown demo '{name}'; demos: {', '.join(demo_names())}")
    return HERE / DEMOS[name]


def load_demo(name: str, **overrides: Any) -> DemoScenario:
    """Load a demo by name (see :data:`DEMOS`); ``overrides`` as in :func:`load_scenario`."""
    return load_scenario(demo_path(name), **overrides)


def _fail(src: str, section: str, key: str | None, msg: str) -> ScenarioFormatError:
    where = f"[{section}]" + (f" {key}" if key else "")
    return ScenarioFormatError(f"{src}: {where}: {msg}")


def _vector(src, section, key, value, n: int | None = None) -> np.ndarray:
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise _fail(src, section, key, f"must be a list of numbers, got {value!r}") from None
    if arr.ndim != 1 or (n is not None and arr.size != n) or not np.all(np.isfinite(arr)):
        exp = f" of {n} finite numbers" if n is not None else " of finite numbers"
        raise _fail(src, section, key, f"must be a list{exp}, got {value!r}")
    return arr


def _number(src, section, key, value, *, positive: bool = True) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise _fail(src, section, key, f"must be a number, got {value!r}")
    if positive and not value > 0:
        raise _fail(src, section, key, f"must be > 0, got {value!r}")
    return float(value)


def load_scenario(source: str | Path | Mapping[str, Any], *, base_dir: str | Path | None = None,
                  duration: float | None = None, **overrides: Any) -> DemoScenario:
    """Build a :class:`DemoScenario` from a scene file (or an already-parsed mapping).

    Parameters
    ----------
    source:
        A TOML file path, or a mapping with the same structure.
    base_dir:
        Directory for relative paths in a mapping (URDF, meshes); a file's own directory
        otherwise.
    duration:
        Override ``[simulation] duration``.
    overrides:
        ``section__key=value`` overrides, e.g. ``controller__beta=[0.4, 8.0]``.

    Raises
    ------
    ScenarioFormatError
        Unknown sections or keys, wrong types, missing start/goal, bad sizes — naming the file,
        the section and the key. Obstacle errors come from :class:`~ccbf_manip.scene.Scene`
        with a line number. Assumption checks of the controller (β(0) < r, β(D(q_g)) < 0)
        raise ValueError with the values involved.
    """
    if isinstance(source, Mapping):
        data = {k: (dict(v) if isinstance(v, Mapping) else v) for k, v in source.items()}
        src = "<scenario>"
        base = Path(base_dir) if base_dir is not None else Path.cwd()
        scene = Scene.from_dict(data, base_dir=base) if data.get("obstacle") else Scene()
        path = None
    else:
        path = Path(source)
        if not path.is_file():
            raise FileNotFoundError(f"scene file not found: {path}")
        src = str(path)
        try:
            data = tomllib.loads(path.read_text(encoding="utf-8"))
        except tomllib.TOMLDecodeError as exc:
            raise ScenarioFormatError(f"{src}: invalid TOML: {exc}") from None
        base = path.parent
        scene = Scene.from_file(path) if data.get("obstacle") else Scene()
    for key, value in overrides.items():
        if "__" not in key:
            raise TypeError(f"unexpected override {key!r}; use section__key=value")
        sec, k = key.split("__", 1)
        data.setdefault(sec, {})[k] = value
    for sec, value in data.items():
        if sec not in _SECTIONS:
            raise ScenarioFormatError(f"{src}: unknown section [{sec}]; known: {', '.join(sorted(_SECTIONS))}")
        allowed = _SECTIONS[sec]
        if allowed is None:
            continue
        if not isinstance(value, Mapping):
            raise ScenarioFormatError(f"{src}: [{sec}] must be a table")
        bad = sorted(set(value) - allowed)
        if bad:
            raise _fail(src, sec, bad[0], f"unknown key; allowed: {', '.join(sorted(allowed))}")
    for sec in ("robot", "start", "goal"):
        if sec not in data:
            raise ScenarioFormatError(f"{src}: missing required section [{sec}]")

    robot = _load_robot(src, data["robot"], base)
    q0 = _vector(src, "start", "q", data["start"].get("q"), robot.nq)
    goal = _vector(src, "goal", "q", data["goal"].get("q"), robot.nq)
    q0 = robot.check_configuration(q0, name=f"{src}: [start] q")
    goal = robot.check_configuration(goal, name=f"{src}: [goal] q")

    fopt = dict(data.get("field", {}))
    h = _number(src, "field", "smoothing", fopt.get("smoothing", 0.01))
    field_kw = dict(
        smoothing=h,
        self_collision=bool(fopt.get("self_collision", True)),
        joint_limits=bool(fopt.get("joint_limits", True)),
        squared=bool(fopt.get("squared", False)),
    )
    if "joint_limit_gain" in fopt:
        field_kw["joint_limit_gain"] = _number(src, "field", "joint_limit_gain", fopt["joint_limit_gain"])
    if "margin" in fopt and "clearance" in fopt:
        raise _fail(src, "field", "margin", "give margin or clearance, not both")
    dfield = DistanceField(robot, scene, **field_kw)  # δ = h ln m by default
    if "margin" in fopt or "clearance" in fopt:
        margin = (float(fopt["margin"]) if "margin" in fopt
                  else h * math.log(dfield.m) + _number(src, "field", "clearance", fopt["clearance"], positive=False))
        dfield = DistanceField(robot, scene, margin=margin, **field_kw)

    copt = dict(data.get("controller", {}))
    eta = _number(src, "controller", "alpha", copt.get("alpha", 1.0))
    beta = copt.get("beta", [0.5, None])
    if not isinstance(beta, (list, tuple)) or len(beta) != 2:
        raise _fail(src, "controller", "beta", f"must be [a, b] (β(D) = a − b·D), got {beta!r}")
    a = _number(src, "controller", "beta", beta[0])
    Dg = dfield(goal).D
    b = _number(src, "controller", "beta", beta[1]) if beta[1] is not None else a / (0.5 * Dg) if Dg > 0 else None
    if b is None:
        raise _fail(src, "controller", "beta", f"D(q_goal) = {Dg:.4g} ≤ 0: the goal is not collision-free")
    vlim = copt.get("velocity_limit", "urdf")
    if isinstance(vlim, list):
        vlim = _vector(src, "controller", "velocity_limit", vlim, robot.nv)
    if "omega_pairs" in copt:
        try:
            omega = omega_from_pairs(robot.nv, [tuple(p) for p in copt["omega_pairs"]])
        except (TypeError, ValueError) as exc:
            raise _fail(src, "controller", "omega_pairs", str(exc)) from None
    else:
        omega = default_omega(robot.nv)
    sign = copt.get("omega_sign", 1)
    if sign not in (1, -1):
        raise _fail(src, "controller", "omega_sign", f"must be 1 or -1, got {sign!r}")
    omega = sign * omega
    ctrl_kw = dict(omega=omega, alpha=LinearAlpha(eta), beta=LinearBeta(a, b), velocity_limit=vlim)
    ccbf = CCBFController(dfield, circulation=True, goal=goal, **ctrl_kw)
    cbf = CCBFController(dfield, circulation=False, goal=goal, **ctrl_kw)

    nopt = dict(data.get("nominal", {}))
    sat = nopt.get("saturation", 1.0)
    nominal = GoalPotential(
        goal,
        gain=_number(src, "nominal", "gain", nopt.get("gain", 0.5)),
        power=_number(src, "nominal", "power", nopt.get("power", 2.0)),
        saturation=None if sat in (None, False, 0) else _number(src, "nominal", "saturation", sat),
        robot=robot,
    )
    sopt = dict(data.get("simulation", {}))
    dt = _number(src, "simulation", "dt", sopt.pop("dt", 0.01))
    dur = _number(src, "simulation", "duration", sopt.pop("duration", 20.0)) if duration is None else float(duration)
    sim_options = {k: _number(src, "simulation", k, v) for k, v in sopt.items()}
    sim_options.setdefault("goal_tolerance", 0.02)

    demo = dict(data.get("demo", {}))
    vopt = dict(data.get("viewer", {}))
    if "camera" in vopt:
        vopt["camera"] = _vector(src, "viewer", "camera", vopt["camera"], 3).tolist()
    name = str(demo.get("name", path.stem if path else "scenario"))
    notes = {"h": h, "margin": dfield.margin, "m": dfield.m, "eta": eta, "beta": (a, b), "D_goal": Dg,
             "D_start": dfield(q0).D, "velocity_limit": vlim, "omega_pairs": copt.get("omega_pairs", "default"),
             "self_collision": field_kw["self_collision"]}
    return DemoScenario(
        name=name, robot=robot, scene=scene, field=dfield, ccbf=ccbf, cbf=cbf, nominal=nominal, q0=q0, goal=goal,
        dt=dt, duration=dur, sim_options=sim_options, notes=notes, title=str(demo.get("title", name)),
        description=str(demo.get("description", "")), viewer_options=vopt, source=path,
    )


def _load_robot(src: str, ropt: Mapping[str, Any], base: Path) -> Robot:
    if ("name" in ropt) == ("urdf" in ropt):
        raise _fail(src, "robot", None, "give exactly one of name (a registered robot) and urdf (a file)")
    kw: dict[str, Any] = {}
    for key in ("locked_joints", "collision", "posture"):
        if key in ropt:
            kw[key] = ropt[key]
    if "package_dirs" in ropt:
        kw["package_dirs"] = [str((base / p)) for p in ropt["package_dirs"]]
    if "srdf" in ropt:
        kw["srdf"] = str(base / ropt["srdf"])
    target = ropt["name"] if "name" in ropt else str(base / ropt["urdf"])
    robot = load_robot(target, **kw)
    for pair in ropt.get("disable_collisions", []):
        if not (isinstance(pair, list) and len(pair) == 2 and all(isinstance(p, str) for p in pair)):
            raise _fail(src, "robot", "disable_collisions", f"entries must be [link, link], got {pair!r}")
        frames = {f.name for f in robot.model.frames}
        unknown = [p for p in pair if p not in frames]
        if unknown:
            raise _fail(src, "robot", "disable_collisions", f"unknown link(s) {unknown}")
        robot.disabled_pairs.add(frozenset(pair))
    return robot


# ----------------------------------------------------------------------------------------
# running
# ----------------------------------------------------------------------------------------
def compare(sc: DemoScenario, *, progress: bool = False, duration: float | None = None,
            callbacks: Mapping[str, Callable] | None = None) -> dict[str, Trajectory]:
    """Run the CBF-QP and the CCBF-QP from the same start: ``{"CBF-QP": traj, "CCBF-QP": traj}``."""
    callbacks = callbacks or {}
    out = {}
    for circ, label in ((False, "CBF-QP"), (True, "CCBF-QP")):
        out[label] = sc.run(circ, progress=progress, duration=duration, callback=callbacks.get(label))
    return out


def robustness(sc: DemoScenario, *, n: int = 5, amplitude: float = 0.1, seed: int = 0,
               duration: float | None = None, progress: bool = False) -> list[dict[str, Any]]:
    """Re-run both controllers from ``n`` starts q0 ⊕ δ, δ uniform in [−amplitude, amplitude]ⁿᵛ.

    Returns one row per start: the perturbation and each controller's outcome row.
    """
    rng = np.random.default_rng(seed)
    rows = []
    for i in range(n):
        dq = rng.uniform(-amplitude, amplitude, sc.robot.nv)
        q = pin.integrate(sc.robot.model, sc.q0, dq)
        q = np.clip(q, sc.robot.lower, sc.robot.upper) if sc.robot.nq == sc.robot.nv else q
        row = {"start": i, "dq": dq}
        for circ, label in ((False, "CBF-QP"), (True, "CCBF-QP")):
            tr = sc.run(circ, q0=q, duration=duration, progress=progress)
            row[label] = outcome_row(label, tr)
        rows.append(row)
    return rows


# ----------------------------------------------------------------------------------------
# "filter any velocity": a scripted teleoperation signal through the filter
# ----------------------------------------------------------------------------------------
@dataclass
class TeleopResult:
    """Outcome of :func:`teleop`.

    Attributes
    ----------
    trajectory:
        The run (``u_nominal`` is the operator's signal, ``u`` the filtered command;
        ``meta["obstacle_poses"]`` the moving obstacle's poses, for replay and HTML export).
    rate:
        Loop rate (Hz); ``achieved_rate``: steps per second of wall time.
    max_step_time:
        Longest ``filter`` call (s); ``overruns``: ``filter`` calls that took longer than 1/rate.
    modified:
        Fraction of steps where the filter changed the command (‖u − u_d‖ > 1e-6).
    max_loop_time:
        Longest whole step (s): operator, ``filter``, viewer, integration; the sleep excluded.
        The budget is 1/rate.
    paced:
        Whether the loop slept to each 1/rate tick (``realtime``); unpaced it runs as fast as it can.
    """

    trajectory: Trajectory
    rate: float
    achieved_rate: float
    max_step_time: float
    mean_step_time: float
    overruns: int
    modified: float
    max_loop_time: float = float("nan")
    paced: bool = False


#: The operator's tool-position reference (m) at t = 0, 2, 4, ... s (linear in between):
#: down beside the crate, straight through it, up, over it, down onto it, back.
TELEOP_WAYPOINTS = np.array([
    [0.42, -0.36, 0.35],
    [0.45, -0.30, 0.22],
    [0.48, 0.30, 0.22],
    [0.48, 0.30, 0.45],
    [0.50, 0.00, 0.45],
    [0.50, 0.00, 0.20],
    [0.42, -0.36, 0.35],
])
TELEOP_SEGMENT = 2.0


def teleop_reference(t: float) -> np.ndarray:
    """The operator's hand (leader device) position at time t: :data:`TELEOP_WAYPOINTS`."""
    s = min(max(t / TELEOP_SEGMENT, 0.0), len(TELEOP_WAYPOINTS) - 1.0)
    i = min(int(s), len(TELEOP_WAYPOINTS) - 2)
    return TELEOP_WAYPOINTS[i] + (s - i) * (TELEOP_WAYPOINTS[i + 1] - TELEOP_WAYPOINTS[i])


def teleop_signal(t: float, p_tool: np.ndarray, *, gain: float = 3.0, vmax: float = 0.25) -> np.ndarray:
    """The scripted operator: a tool velocity (m/s) towards the reference, saturated at ``vmax``.

    v = sat(gain·(p_ref(t) − p_tool)). The reference goes straight through the crate: the
    operator knows nothing about obstacles.
    """
    v = gain * (teleop_reference(t) - np.asarray(p_tool, dtype=float))
    n = float(np.linalg.norm(v))
    return v if n <= vmax else v * (vmax / n)


def teleop_scene() -> Scene:
    """A crate on a table in front of the panda, and a ball that drifts slowly past."""
    return Scene([
        Box("table", (0.8, 1.2, 0.04), pose=[0.55, 0.0, 0.08], color=(0.55, 0.45, 0.35, 1.0)),
        Box("crate", (0.16, 0.16, 0.22), pose=[0.5, 0.0, 0.21], color=(0.85, 0.33, 0.25, 1.0)),
        Sphere("ball", 0.07, pose=ball_pose(0.0), color=(0.95, 0.75, 0.1, 1.0)),
    ])


def ball_pose(t: float) -> np.ndarray:
    """Pose (4 × 4) of the drifting ball at time t (at most 0.09 m/s)."""
    M = np.eye(4)
    M[:3, 3] = [0.32 + 0.15 * math.cos(2 * math.pi * t / 10.0), 0.42, 0.52]
    return M


def teleop(
    *,
    duration: float = 12.0,
    rate: float = 100.0,
    circulation: bool = False,
    viewer=None,
    realtime: bool | None = None,
    progress: bool = False,
    robot: Robot | None = None,
    scene: Scene | None = None,
) -> TeleopResult:
    """"Filter any velocity": wrap a controller that knows nothing about obstacles.

    A scripted operator commands a tool velocity (:func:`teleop_signal`), turned into joint
    velocities by damped least squares, u_d = Jᵀ(JJᵀ + λ²I)⁻¹ v. Each step of 1/``rate``
    (100 Hz): read q, compute u_d, ``u, info = controller.filter(q, u_d)``, send u (here:
    integrate q ⊕ u/rate), stream to the viewer. A ball moves with
    :meth:`Scene.set_pose` at each step; the distance field and the viewer follow it.

    ``scene`` (default :func:`teleop_scene`) may be shared with a :class:`~ccbf_manip.viewer.Viewer`:
    the ball moves in the viewer too.

    ``circulation=False`` (default) is the plain CBF-QP safety filter: with no goal there is
    no spurious equilibrium to escape, and with circulation on the robot keeps moving along
    T while β(D) > 0 even when the operator lets go. ``realtime`` (default: when a viewer is
    given) paces the loop at ``rate``: each step sleeps to the next 1/rate tick of wall time
    (absolute ticks, so late steps do not accumulate drift); unpaced, the loop runs as fast as
    it can with the same time step. :class:`TeleopResult` reports the achieved rate and the
    worst step time against the 1/rate budget.
    """
    robot = robot or load_robot("panda")
    scene = teleop_scene() if scene is None else scene  # must contain "ball" (moved each step)
    field_ = DistanceField(robot, scene, smoothing=0.01, self_collision=True)
    field_ = DistanceField(robot, scene, smoothing=0.01, self_collision=True,
                           margin=0.01 * math.log(field_.m) + 0.02)
    ctrl = CCBFController(field_, alpha=LinearAlpha(2.0), beta=LinearBeta(0.3, 10.0), circulation=circulation,
                          velocity_limit=1.0)
    q = np.array([-0.7, 0.0, 0.0, -2.0, 0.0, 2.0, 0.785])  # hand at (0.42, -0.36, 0.35), beside the crate
    tool = robot.model.getFrameId("panda_hand_tcp")
    data = robot.model.createData()
    dt = 1.0 / rate
    steps = int(round(duration * rate))
    realtime = (viewer is not None) if realtime is None else realtime
    T, Q, U, UD, DD, MD, CL, FS, poses = [], [], [], [], [], [], [], [], []
    times = []
    max_loop = 0.0
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=steps, desc="teleop loop", unit="step", leave=False, disable=None)
    start = time.perf_counter()
    for k in range(steps + 1):
        t_step = time.perf_counter()
        t = k * dt
        scene.set_pose("ball", ball_pose(t))
        # operator -> joint velocity (knows nothing about obstacles)
        pin.forwardKinematics(robot.model, data, q)
        pin.updateFramePlacement(robot.model, data, tool)
        J = pin.computeFrameJacobian(robot.model, data, q, tool, pin.LOCAL_WORLD_ALIGNED)[:3]
        v = teleop_signal(t, data.oMf[tool].translation)
        ud = J.T @ np.linalg.solve(J @ J.T + 0.05**2 * np.eye(3), v)
        t0 = time.perf_counter()
        u, info = ctrl.filter(q, ud)
        times.append(time.perf_counter() - t0)
        ev = info.evaluation
        T.append(t); Q.append(q.copy()); U.append(u); UD.append(ud); DD.append(info.D)
        MD.append(ev.min_distance if ev is not None else np.nan)
        CL.append(ev.closest if ev is not None else ""); FS.append(info.status)
        poses.append({"ball": ball_pose(t)})
        if viewer is not None:
            viewer.display(q, info)
        if bar is not None and k % 20 == 0:
            bar.update(min(20, steps - bar.n))
        q = pin.integrate(robot.model, q, u * dt)
        max_loop = max(max_loop, time.perf_counter() - t_step)
        if realtime:
            delay = start + (k + 1) * dt - time.perf_counter()
            if delay > 0:
                time.sleep(delay)
    wall = time.perf_counter() - start
    if bar is not None:
        bar.close()
    traj = Trajectory(
        t=np.array(T), q=np.array(Q), u=np.array(U), u_nominal=np.array(UD), D=np.array(DD),
        min_distance=np.array(MD), closest=CL, filter_status=FS, status="timeout", time_to_goal=None,
        final_error=float("nan"), wall_time=wall, goal=None,
        meta={"label": "teleop (CCBF-QP)" if circulation else "teleop (CBF-QP)", "obstacle_poses": poses,
              "scenario": "teleop"},
    )
    traj.status = "done"
    st = np.array(times)
    modified = float(np.mean(np.linalg.norm(traj.u - traj.u_nominal, axis=1) > 1e-6))
    return TeleopResult(traj, rate, len(T) / wall, float(st.max()), float(st.mean()), int(np.sum(st > dt)), modified,
                        max_loop_time=max_loop, paced=bool(realtime))
