"""Closed-loop rollouts: the CBF-QP gets stuck in front of a wide obstacle, the CCBF-QP
goes around it (paper Fig. 1, Theorem 3)."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

from ccbf_manip import CCBFController, DistanceField, GoalPotential, LinearBeta, simulate
from ccbf_manip.scene import Box, Scene

START = np.array([-1.0, 0.05])
GOAL = np.array([1.0, 0.0])


@pytest.fixture(scope="module")
def wall_field(get_robot):
    robot = get_robot("point_2d")
    wall = Box("wall", size=(0.4, 1.6, 0.2), pose=[0, 0, 0], rounding=0.05)
    return DistanceField(robot, Scene([wall]))


def _run(field, circulation, **kw):
    ctrl = CCBFController(field, circulation=circulation, goal=GOAL)
    nominal = GoalPotential(GOAL, robot=field.robot)
    return simulate(ctrl, nominal, START, dt=0.01, duration=20.0, **kw)


def test_cbf_gets_stuck_ccbf_reaches(wall_field):
    cbf = _run(wall_field, circulation=False)
    ccbf = _run(wall_field, circulation=True)

    assert cbf.status == "stuck"
    assert cbf.time_to_goal is None
    # stuck at the spurious equilibrium in front of the wall (x < wall face at -0.2)
    assert cbf.q[-1, 0] < -0.2 and abs(cbf.q[-1, 1]) < 0.05
    assert cbf.final_error > 1.0
    assert np.linalg.norm(cbf.u[-1]) < 1e-3

    assert ccbf.status == "reached"
    assert ccbf.time_to_goal is not None and ccbf.time_to_goal < 20.0
    assert ccbf.final_error < 1e-2
    # it went around the wall (|y| beyond the half-height 0.8 at some point)
    assert np.abs(ccbf.q[:, 1]).max() > 0.8

    for traj in (cbf, ccbf):
        assert traj.D.min() > -1e-3
        assert traj.min_distance.min() > -1e-3
        assert set(traj.filter_status) == {"ok"}
        k = traj.t.size
        assert traj.q.shape == (k, 2) and traj.u.shape == (k, 2) and traj.u_nominal.shape == (k, 2)
        assert traj.D.shape == (k,) and len(traj.closest) == k
        assert np.all(np.abs(traj.u) <= 1.0 + 1e-6)  # URDF velocity limits
        np.testing.assert_allclose(np.diff(traj.t), 0.01)
        s = traj.summary()
        assert s["status"] == traj.status and s["min_D"] == pytest.approx(traj.D.min())


def test_timeout_and_callback(wall_field):
    calls = []
    traj = _run(wall_field, circulation=True, callback=lambda k, t, q, u, info: calls.append((k, t)))
    assert calls[0] == (0, 0.0) and len(calls) == traj.t.size
    short = simulate(CCBFController(wall_field, goal=GOAL), GoalPotential(GOAL), START, dt=0.01, duration=0.5)
    assert short.status == "timeout" and short.t[-1] == pytest.approx(0.5)
    # Euler integration: q_{k+1} = q_k + u_k dt
    np.testing.assert_allclose(short.q[1:], short.q[:-1] + 0.01 * short.u[:-1], atol=1e-12)


def test_bad_arguments(wall_field):
    ctrl = CCBFController(wall_field)
    with pytest.raises(ValueError, match="dt"):
        simulate(ctrl, GoalPotential(GOAL), START, dt=0.0)
    with pytest.raises(ValueError, match="q0"):
        simulate(ctrl, GoalPotential(GOAL), np.zeros(3))


def test_simulate_warns_when_the_goal_breaks_beta_assumption(get_robot):
    """β(D(q_g)) ≥ 0 means the robot can never stop at its goal (Assumption 1-7)."""
    robot = get_robot("point_2d")
    scene = Scene([Box("wall", size=(0.4, 1.6, 0.2), pose=[0.0, 0.0, 0.0], rounding=0.05)])
    field = DistanceField(robot, scene, joint_limits=False, smoothing=0.01)
    goal = np.array([0.3, 0.0])  # 10 cm from the wall: inside a wide circulation band
    nominal = GoalPotential(goal, gain=0.5, power=2)
    wide = CCBFController(field, velocity_limit=1.0, beta=LinearBeta(0.6, 4.0))
    with pytest.warns(RuntimeWarning, match=r"beta\(D\(q_goal\)\).*never stop"):
        simulate(wide, nominal, np.array([1.0, 0.0]), dt=0.05, duration=0.2)
    default = CCBFController(field, velocity_limit=1.0)  # β = 0.5 − 10 D: zero at D = 0.05
    with warnings.catch_warnings():
        warnings.simplefilter("error", RuntimeWarning)
        tr = simulate(default, nominal, np.array([1.0, 0.0]), dt=0.05, duration=10.0)
    assert tr.status == "reached"


def test_default_beta_lets_panda_stop_at_its_reference_posture(get_robot):
    """Panda's self-collision pairs keep D below ~0.12 everywhere; the default β must be
    negative there or the arm would circulate forever (it did with β = 0.6 − 4 D)."""
    robot = get_robot("panda")
    field = DistanceField(robot, None, self_collision=True)
    ctrl = CCBFController(field, velocity_limit=1.0)
    ctrl.check_assumptions(goal=robot.q0)  # raises if β(D(q0)) ≥ 0
    with pytest.raises(ValueError, match="beta"):
        CCBFController(field, velocity_limit=1.0, beta=LinearBeta(0.6, 4.0), goal=robot.q0)


def test_obstacle_motion_moves_the_scene_and_records_poses(get_robot):
    """simulate(..., obstacle_motion=...): the scene follows fn(t) before each
    filter call, the filter sees the twist (∂D/∂t), the trajectory records the poses."""
    robot = get_robot("point_2d")
    from ccbf_manip.scene import Sphere

    scene = Scene([Sphere("ball", 0.2, pose=[1.0, 0.0, 0.0])])
    ctrl = CCBFController(DistanceField(robot, scene, joint_limits=False), circulation=False, velocity_limit=1.0)
    seen = []

    def ball(t):
        return [1.0 - 0.4 * t, 0.0, 0.0], [-0.4, 0.0, 0.0]

    def cb(k, t, q, u, info):
        seen.append((t, scene["ball"].pose.translation[0], info.evaluation.dD_dt))

    tr = simulate(ctrl, lambda q: np.zeros(2), np.zeros(2), dt=0.05, duration=1.0, stuck_time=np.inf,
                  obstacle_motion={"ball": ball}, callback=cb)  # fmt: skip
    assert len(tr.obstacle_poses) == len(tr.t) == len(seen)
    xs = np.array([p["ball"][0, 3] for p in tr.obstacle_poses])
    np.testing.assert_allclose(xs, 1.0 - 0.4 * tr.t, atol=1e-12)
    np.testing.assert_allclose([x for _, x, _ in seen], xs)
    assert all(dd < 0 for _, _, dd in seen)  # approaching
    np.testing.assert_allclose(tr.meta["obstacle_velocities"][0]["ball"], [-0.4, 0, 0, 0, 0, 0])
    assert tr.obstacle_poses is tr.meta["obstacle_poses"]  # what the viewer reads
    with pytest.raises(ValueError, match=r"obstacle_motion.*'crate'"):
        simulate(ctrl, lambda q: np.zeros(2), np.zeros(2), obstacle_motion={"crate": ball})
