r"""Demos on example-robot-data arms, and the "filter any velocity" teleoperation loop.

Each goal-reaching demo is a TOML scene file shipped next to this module
(``ccbf_manip/scenarios/*.toml``); ``ccbf-manip demo NAME`` and
``ccbf-manip run FILE.toml`` load them with :func:`load_scenario`. In every one the plain
CBF-QP (paper eq. 1) stops at a spurious equilibrium against the obstacle and the CCBF-QP
(eq. 2) reaches the goal; ``tests/scenarios/test_demos.py`` checks both outcomes headless, and
:func:`robustness` re-runs them from perturbed starts.

The scene file format is documented in :mod:`ccbf_manip.io.scenario_file`.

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
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin

from ..control.filter import CCBFController
from ..control.gains import LinearAlpha, LinearBeta
from ..exceptions import ScenarioFormatError
from ..field import DistanceField
from ..io.scenario_file import load_scenario
from ..robot import Robot, load_robot
from ..scene import Box, Scene, Sphere
from ..simulate import Trajectory
from .paper import DemoScenario, outcome_row, outcome_table

__all__ = [
    "DEFAULT_DEMO",
    "DEMOS",
    "DemoScenario",
    "ScenarioFormatError",
    "TeleopResult",
    "ball_velocity",
    "compare",
    "demo_names",
    "demo_path",
    "load_demo",
    "load_scenario",
    "outcome_row",
    "outcome_table",
    "robustness",
    "teleop",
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
SPECIAL_DEMOS = {
    "teleop": "filter any velocity: a scripted teleoperation signal through the filter at 100 Hz",
    "dodge": "a ball thrown at the panda's hand: CBF/CCBF with and without the velocity term (--sweep: speeds)",
    "cloud": "a panda that knows the world only as a depth camera's point cloud (a sliding box, a reaching arm)",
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


# ----------------------------------------------------------------------------------------
# loading: ccbf_manip.io.scenario_file (load_scenario and ScenarioFormatError are re-exported)
# ----------------------------------------------------------------------------------------
# ----------------------------------------------------------------------------------------
# running
# ----------------------------------------------------------------------------------------
def compare(
    sc: DemoScenario,
    *,
    progress: bool = False,
    duration: float | None = None,
    callbacks: Mapping[str, Callable] | None = None,
) -> dict[str, Trajectory]:
    """Run the CBF-QP and the CCBF-QP from the same start: ``{"CBF-QP": traj, "CCBF-QP": traj}``."""
    callbacks = callbacks or {}
    out = {}
    for circ, label in ((False, "CBF-QP"), (True, "CCBF-QP")):
        out[label] = sc.run(circ, progress=progress, duration=duration, callback=callbacks.get(label))
    return out


def robustness(
    sc: DemoScenario,
    *,
    n: int = 5,
    amplitude: float = 0.1,
    seed: int = 0,
    duration: float | None = None,
    progress: bool = False,
) -> list[dict[str, Any]]:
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

    Attributes:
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
TELEOP_WAYPOINTS = np.array(
    [
        [0.42, -0.36, 0.35],
        [0.45, -0.30, 0.22],
        [0.48, 0.30, 0.22],
        [0.48, 0.30, 0.45],
        [0.50, 0.00, 0.45],
        [0.50, 0.00, 0.20],
        [0.42, -0.36, 0.35],
    ]
)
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
    return Scene(
        [
            Box("table", (0.8, 1.2, 0.04), pose=[0.55, 0.0, 0.08], color=(0.55, 0.45, 0.35, 1.0)),
            Box("crate", (0.16, 0.16, 0.22), pose=[0.5, 0.0, 0.21], color=(0.85, 0.33, 0.25, 1.0)),
            Sphere("ball", 0.07, pose=ball_pose(0.0), color=(0.95, 0.75, 0.1, 1.0)),
        ]
    )


def ball_pose(t: float) -> np.ndarray:
    """Pose (4 × 4) of the drifting ball at time t (at most 0.09 m/s)."""
    M = np.eye(4)
    M[:3, 3] = [0.32 + 0.15 * math.cos(2 * math.pi * t / 10.0), 0.42, 0.52]
    return M


def ball_velocity(t: float) -> np.ndarray:
    """World twist [v; ω] of the drifting ball at time t (the derivative of :func:`ball_pose`)."""
    w = 2 * math.pi / 10.0
    return np.array([-0.15 * w * math.sin(w * t), 0.0, 0.0, 0.0, 0.0, 0.0])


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
    """Filter any velocity: wrap a controller that knows nothing about obstacles.

    A scripted operator commands a tool velocity (:func:`teleop_signal`), turned into joint
    velocities by damped least squares, u_d = Jᵀ(JJᵀ + λ²I)⁻¹ v. Each step of 1/``rate``
    (100 Hz): read q, compute u_d, ``u, info = controller.filter(q, u_d)``, send u (here:
    integrate q ⊕ u/rate), stream to the viewer. A ball moves with
    :meth:`Scene.set_pose` at each step, with its velocity: the distance field and the viewer
    follow it, and the filter's time-varying barrier row accounts for its motion (∂D/∂t).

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
    field_ = DistanceField(robot, scene, smoothing=0.01, self_collision=True, margin=0.01 * math.log(field_.m) + 0.02)
    ctrl = CCBFController(
        field_, alpha=LinearAlpha(2.0), beta=LinearBeta(0.3, 10.0), circulation=circulation, velocity_limit=1.0
    )
    q = np.array([-0.7, 0.0, 0.0, -2.0, 0.0, 2.0, 0.785])  # hand at (0.42, -0.36, 0.35), beside the crate
    tool = robot.model.getFrameId("panda_hand_tcp")
    data = robot.model.createData()
    dt = 1.0 / rate
    steps = round(duration * rate)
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
        scene.set_pose("ball", ball_pose(t), velocity=ball_velocity(t))  # the filter uses ∂D/∂t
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
        T.append(t)
        Q.append(q.copy())
        U.append(u)
        UD.append(ud)
        DD.append(info.D)
        MD.append(ev.min_distance if ev is not None else np.nan)
        CL.append(ev.closest if ev is not None else "")
        FS.append(str(info.status))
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
        t=np.array(T),
        q=np.array(Q),
        u=np.array(U),
        u_nominal=np.array(UD),
        D=np.array(DD),
        min_distance=np.array(MD),
        closest=CL,
        filter_status=FS,
        status="timeout",
        time_to_goal=None,
        final_error=float("nan"),
        wall_time=wall,
        goal=None,
        meta={
            "label": "teleop (CCBF-QP)" if circulation else "teleop (CBF-QP)",
            "obstacle_poses": poses,
            "scenario": "teleop",
        },
    )
    traj.status = "done"
    st = np.array(times)
    modified = float(np.mean(np.linalg.norm(traj.u - traj.u_nominal, axis=1) > 1e-6))
    return TeleopResult(
        traj,
        rate,
        len(T) / wall,
        float(st.max()),
        float(st.mean()),
        int(np.sum(st > dt)),
        modified,
        max_loop_time=max_loop,
        paced=bool(realtime),
    )
