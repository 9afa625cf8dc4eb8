r"""∂D/∂t of moving obstacles: the field's time derivative against central
differences in time, and its sign.

A finite difference in time moves every obstacle along its twist: position c ± v·s,
rotation exp(±ω s)·R (world-frame angular velocity), at fixed q. Coal runs at tolerance
1e-10, so with s = 1e-5 the FD noise is ~1e-5 at worst; observed agreement ≤ 2e-10 on the
panda (sphere and rotating box, plain and squared terms). Rows where a witness feature
switches within the step (FD(s) and FD(2s) disagree by > 1e-5) are skipped, at most 10 %.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from ccbf_manip import DistanceField
from ccbf_manip.scene import Box, Scene, Sphere

STEP = 1e-5
ATOL = 1e-6
Q = np.array([0.0, -0.3, 0.0, -2.0, 0.0, 1.8, 0.785])


def _hand(robot, q):
    data = robot.model.createData()
    pin.framesForwardKinematics(robot.model, data, q)
    return data.oMf[robot.model.getFrameId("panda_hand_tcp")].translation.copy()


def _scene(hand):
    box_pose = pin.SE3(pin.rpy.rpyToMatrix(0.3, -0.2, 0.5), hand + np.array([0.25, 0.05, 0.02]))
    return Scene(
        [Sphere("ball", 0.06, pose=hand + np.array([0.0, 0.2, 0.0])), Box("box", (0.1, 0.2, 0.3), pose=box_pose)]
    )


TWISTS = {"ball": np.array([0.1, -0.6, 0.2, 0.3, 0.0, -0.2]), "box": np.array([-0.3, 0.1, 0.05, 0.4, -0.7, 1.1])}


def _moved(field, scene, poses, s):
    for name, tw in TWISTS.items():
        P = poses[name]
        scene.set_pose(name, pin.SE3(pin.exp3(tw[3:] * s) @ P.rotation, P.translation + tw[:3] * s))
    return field.evaluate(Q, full_jacobian=True)


@pytest.mark.parametrize("squared", [False, True])
def test_time_derivative_matches_central_difference_in_time(get_robot, squared):
    robot = get_robot("panda")
    scene = _scene(_hand(robot, Q))
    field = DistanceField(robot, scene, squared=squared, distance_scale=2.0, self_collision=True, tolerance=1e-10)
    for name, tw in TWISTS.items():
        scene.set_velocity(name, tw[:3], tw[3:])
    ev = field.evaluate(Q, full_jacobian=True)
    poses = {o.name: o.pose.copy() for o in scene}
    fd = {}
    for s in (STEP, 2 * STEP):
        plus, minus = _moved(field, scene, poses, s), _moved(field, scene, poses, -s)
        fd[s] = ((plus.values - minus.values) / (2 * s), (plus.D - minus.D) / (2 * s))
    _moved(field, scene, poses, 0.0)
    reliable = np.abs(fd[STEP][0] - fd[2 * STEP][0]) <= 1e-5
    assert reliable.mean() >= 0.9
    np.testing.assert_allclose(ev.dF_dt[reliable], fd[STEP][0][reliable], atol=ATOL)
    assert ev.dD_dt == pytest.approx(fd[STEP][1], abs=ATOL)
    assert ev.dD_dt == pytest.approx(float(ev.weights @ ev.dF_dt), abs=1e-15)
    # the obstacles do move the distances, self pairs and joint limits do not depend on time
    assert np.abs(ev.dF_dt).max() > 0.1
    obstacle_rows = np.array([lab.endswith(("| ball", "| box")) for lab in ev.labels])
    assert np.all(ev.dF_dt[~obstacle_rows] == 0.0)


@pytest.fixture()
def ball_field(get_robot):
    robot = get_robot("panda")
    hand = _hand(robot, Q)
    scene = Scene([Sphere("ball", 0.06, pose=hand + np.array([0.2, 0.0, 0.0]))])
    return DistanceField(robot, scene, joint_limits=False), scene


def test_approaching_obstacle_gives_negative_time_derivative(ball_field):
    field, scene = ball_field
    static = field.evaluate(Q, full_jacobian=False)
    assert static.dD_dt == 0.0 and not static.dF_dt.any()
    scene.set_velocity("ball", [-0.5, 0.0, 0.0])  # towards the hand (the ball is in front, +x)
    toward = field.evaluate(Q, full_jacobian=False)
    scene.set_velocity("ball", [0.5, 0.0, 0.0])
    away = field.evaluate(Q, full_jacobian=False)
    assert toward.dD_dt < -0.1 and away.dD_dt > 0.1
    assert toward.dD_dt == pytest.approx(-away.dD_dt, rel=1e-12)
    # the closest pair is nearly head-on: ∂d/∂t ≈ −0.5 m/s
    k = int(np.argmin(toward.values))
    assert -0.5 <= toward.dF_dt[k] < -0.4
    # a velocity change alone (no pose change) leaves D and ∇D untouched
    assert toward.D == static.D
    np.testing.assert_array_equal(toward.gradient, static.gradient)


def test_builtin_terms_are_time_varying_terms(ball_field):
    from ccbf_manip.terms import Term, TimeVaryingTerm

    field, _ = ball_field
    for term in field.term_list:
        assert isinstance(term, Term) and isinstance(term, TimeVaryingTerm)


def test_velocity_set_after_an_evaluation_is_seen():
    """The obstacle twists are cached per scene version: a later set_velocity must show up."""
    import ccbf_manip as cm

    robot = cm.load_robot("planar_4dof")
    scene = cm.Scene([cm.Sphere("ball", radius=0.2, pose=[1.0, 0.6, 0.0])])
    field = cm.DistanceField(robot, scene)
    q = np.array([0.3, 0.2, -0.1, 0.0])
    assert field.evaluate(q, full_jacobian=False).dD_dt == 0.0
    scene.set_velocity("ball", (-0.5, -0.3, 0.0))
    moving = field.evaluate(q, full_jacobian=False).dD_dt
    assert moving < 0.0
    scene.set_velocity("ball", (0.0, 0.0, 0.0))
    assert field.evaluate(q, full_jacobian=False).dD_dt == 0.0
