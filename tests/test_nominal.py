"""Nominal controllers u_d = −∇V (paper Assumption 1-4)."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
from contract.fd import central_differences

import ccbf_manip as cm
from ccbf_manip import GoalPotential


def _fd_grad(V, q, s=1e-6):
    return central_differences(V, q, s)


@pytest.mark.parametrize("power,gain", [(2.0, 0.5), (1.5, 0.4), (3.0, [0.1, 0.2, 0.3, 0.4])])
def test_u_is_minus_gradient_of_V(power, gain):
    goal = np.array([0.1, -0.2, 0.3, 0.0])
    pot = GoalPotential(goal, gain=gain, power=power)
    rng = np.random.default_rng(0)
    for _ in range(10):
        q = goal + rng.normal(size=4)
        np.testing.assert_allclose(pot(q), -_fd_grad(pot.potential, q), atol=1e-6)
    np.testing.assert_array_equal(pot(goal), 0.0)
    assert pot.potential(goal) == 0.0


def test_quadratic_is_minus_error():
    goal = np.array([1.0, 2.0])
    pot = GoalPotential(goal, gain=0.5, power=2.0)
    q = np.array([0.0, 0.5])
    np.testing.assert_allclose(pot(q), goal - q)
    assert pot.potential(q) == pytest.approx(0.5 * np.sum((q - goal) ** 2))


def test_paper_arm_potential():
    """§V-A: V = Σ 0.4 |q_i − q_g,i|^1.5."""
    goal = np.array([np.pi / 2, 0, 0, 0])
    pot = GoalPotential(goal, gain=0.4, power=1.5)
    q = np.zeros(4)
    assert pot.potential(q) == pytest.approx(0.4 * (np.pi / 2) ** 1.5)
    np.testing.assert_allclose(pot(q), [0.4 * 1.5 * (np.pi / 2) ** 0.5, 0, 0, 0])


def test_saturation():
    pot = GoalPotential(np.zeros(3), saturation=0.5)
    u = pot(np.array([10.0, -5.0, 1.0]))
    assert np.abs(u).max() == pytest.approx(0.5)
    np.testing.assert_allclose(u / np.linalg.norm(u), -np.array([10.0, -5.0, 1.0]) / np.linalg.norm([10, -5, 1]))
    np.testing.assert_allclose(pot(np.array([0.1, 0.0, 0.0])), [-0.1, 0, 0])  # below the limit: unchanged


def test_with_robot_uses_manifold_difference(get_robot):
    robot = get_robot("planar_4dof")
    goal = robot.q0 + 0.3
    pot = GoalPotential(goal, robot=robot)
    np.testing.assert_allclose(pot(robot.q0), [0.3] * 4)
    with pytest.raises(ValueError, match="goal"):
        GoalPotential(np.zeros(3), robot=robot)


def test_bad_arguments():
    with pytest.raises(ValueError, match="power"):
        GoalPotential(np.zeros(2), power=0.5)
    with pytest.raises(ValueError, match="gain"):
        GoalPotential(np.zeros(2), gain=0.0)
    with pytest.raises(ValueError, match="saturation"):
        GoalPotential(np.zeros(2), saturation=-1.0)
    with pytest.raises(ValueError, match="goal"):
        GoalPotential(np.array([np.nan, 0.0]))


# ---------------------------------------------------------------------------------------------
# PathFollower
# ---------------------------------------------------------------------------------------------
def _panda_path(robot):
    start = robot.q0.copy()
    goal = pin.integrate(robot.model, start, np.array([1.6, 0.3, 0.0, 0.4, 0.0, -0.3, 0.0]))
    return np.array([start, pin.interpolate(robot.model, start, goal, 0.5), goal])


def test_path_follower_errors_name_the_argument(get_robot):
    robot = get_robot("panda")
    wp = _panda_path(robot)
    with pytest.raises(ValueError, match="waypoints must have shape"):
        cm.PathFollower(wp[:, :3], robot)
    with pytest.raises(ValueError, match=r"waypoints\[1\] is not finite"):
        cm.PathFollower(np.vstack([wp[0], np.full(7, np.nan)]), robot)
    with pytest.raises(ValueError, match="times must start at 0 and increase"):
        cm.PathFollower(wp, robot, times=[0.0, 2.0, 1.0])
    with pytest.raises(ValueError, match="times must have one entry per waypoint"):
        cm.PathFollower(wp, robot, times=[0.0, 1.0])
    with pytest.raises(ValueError, match="gain must be"):
        cm.PathFollower(wp, robot, gain=0.0)
    with pytest.raises(ValueError, match="robot must be"):
        cm.PathFollower(wp, None)
    with pytest.raises(TypeError):
        cm.PathFollower(wp, robot, None)  # options are keyword-only


def test_path_follower_time_parametrisation(get_robot):
    robot = get_robot("panda")
    wp = _panda_path(robot)
    f = cm.PathFollower(wp, robot, times=[0.0, 1.0, 3.0], gain=1.0, max_speed=None)
    q_ref, v_ref = f.reference(0.5)
    assert np.allclose(q_ref, pin.interpolate(robot.model, wp[0], wp[1], 0.5))
    assert np.allclose(v_ref, pin.difference(robot.model, wp[0], wp[1]))
    assert np.allclose(f.reference(10.0)[0], wp[-1]) and not f.reference(10.0)[1].any()
    # on the reference, the command is the feed-forward velocity
    assert np.allclose(f(q_ref, 0.5), v_ref)
    # default timing: arc length / speed
    g = cm.PathFollower(wp, robot, speed=0.5)
    assert np.isclose(g.duration, g.length / 0.5)


def test_path_follower_progress_is_monotone_and_reaches_the_goal(get_robot):
    robot = get_robot("panda")
    wp = _panda_path(robot)
    f = cm.PathFollower(wp, robot)
    ctrl = cm.CCBFController(cm.DistanceField(robot), circulation=False)
    traj = cm.simulate(ctrl, f, wp[0], duration=10.0)
    assert traj.status == "reached"
    assert np.isclose(f.progress, f.length, atol=0.05)
    f.reset()
    assert f.progress == 0.0
    # progress does not run ahead of a robot that is held back
    f(wp[0])
    assert f.progress < 0.01


def test_filter_keeps_a_planned_path_safe_when_an_obstacle_moves_onto_it(get_robot):
    """A path planned in an empty world; a ball moves onto it mid-execution."""
    robot = get_robot("panda")
    wp = _panda_path(robot)
    follower = cm.PathFollower(wp, robot)
    data = robot.model.createData()
    pin.framesForwardKinematics(robot.model, data, follower.at(0.75 * follower.length))
    target = np.array(data.oMf[robot.model.nframes - 1].translation)
    parked = target + np.array([0.0, 0.0, 0.8])

    def ball(t):
        s = float(np.clip((t - 0.3) / 0.5, 0.0, 1.0))
        v = (target - parked) / 0.5 if 0.0 < t - 0.3 < 0.5 else np.zeros(3)
        return pin.SE3(np.eye(3), parked + s * (target - parked)), v

    def scene():
        return cm.Scene([cm.Sphere("ball", radius=0.07, pose=pin.SE3(np.eye(3), parked))])

    # without the filter the arm runs through the ball (the test can fail)
    field = cm.DistanceField(robot, scene())
    q, blind = wp[0].copy(), np.inf
    for k in range(600):
        pose, v = ball(k * 0.01)
        field.scene.set_pose("ball", pose, velocity=v)
        blind = min(blind, field.evaluate(q, full_jacobian=False).min_distance)
        q = pin.integrate(robot.model, q, follower(q) * 0.01)
    assert blind < 0.0
    # through the CBF-QP it stays clear of it
    follower.reset()
    ctrl = cm.CCBFController(cm.DistanceField(robot, scene()), circulation=False)
    traj = cm.simulate(ctrl, follower, wp[0], duration=6.0, obstacle_motion={"ball": ball})
    assert np.min(traj.min_distance) > 0.0
    assert "ball" in traj.closest[-1]  # what holds it back is the ball
