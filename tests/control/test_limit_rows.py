"""ccbf_manip.control.limit_rows: a goal on a joint limit moves that limit from D to QP rows."""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest

import ccbf_manip as cm
from ccbf_manip.control import GoalWarning
from ccbf_manip.control.limit_rows import LimitRows

JOINT = "panda_joint7"


def _setup(get_robot):
    robot = get_robot("panda")
    scene = cm.Scene([cm.Sphere("ball", 0.05, pose=[0.7, 0.5, 0.9])])
    j = robot.model.getJointId(JOINT)
    iq, iv = robot.model.idx_qs[j], robot.model.idx_vs[j]
    goal = robot.q0.copy()
    goal[iq] = robot.model.upperPositionLimit[iq]  # an IK solution at the limit
    return robot, scene, goal, iq, iv


def test_a_goal_on_a_joint_limit_is_reached_through_limit_rows(get_robot):
    """With the limit in D (goal_limits="terms") D(q_g) ≤ 0, so no β can pass β(D(q_g)) < 0: a
    GoalWarning; as rows the goal is admitted, reached, and the joint never passes its limit."""
    robot, scene, goal, iq, _ = _setup(get_robot)
    hi = robot.model.upperPositionLimit[iq]
    nominal = cm.GoalPotential(goal, robot=robot)

    field = cm.DistanceField(robot, scene)
    with pytest.warns(GoalWarning, match=f"{JOINT} upper"):
        ctl = cm.CCBFController(field, goal=goal, goal_limits="terms")
    assert ctl.limit_rows == () and not field.released_joint_limits and field(goal).D <= 0
    with pytest.raises(ValueError, match="No beta can work"):
        cm.CCBFController(field, goal=goal, goal_limits="terms", beta=cm.LinearBeta())

    field = cm.DistanceField(robot, scene)
    m = field.m
    with warnings.catch_warnings():
        warnings.simplefilter("error", GoalWarning)
        ctl = cm.CCBFController(field, goal=goal)
    assert ctl.limit_rows == (JOINT,) and field.released_joint_limits == {JOINT} and field.m == m - 2
    assert field(goal).D > 0 and ctl.beta(field(goal).D) < 0
    traj = cm.simulate(ctl, nominal, robot.q0, dt=0.01, duration=15.0, goal=goal, goal_tolerance=0.02)
    assert traj.status == "reached"
    assert float(np.max(np.asarray(traj.q)[:, iq])) <= hi + 1e-9


def test_limit_rows_hold_against_a_nominal_that_pushes_through_the_limit(get_robot):
    robot, scene, goal, iq, iv = _setup(get_robot)
    field = cm.DistanceField(robot, scene)
    other = cm.CCBFController(field)  # built before the release: picks the rows up at its next step
    ctl = cm.CCBFController(field, goal=goal)
    g = field.limits.gains[JOINT]
    q = goal.copy()
    q[iq] -= 0.01  # 1 cm·g from the limit
    ud = np.zeros(robot.nv)
    ud[iv] = 2.0
    for c in (ctl, other):
        u, info = c.filter(q, ud)
        assert info.status == "ok" and info.active["limits"]
        assert u[iv] <= -c.alpha(g * 0.01) / g + 1e-7  # Ḟ ≥ α(F) for F = g·(hi − q)
    assert other.limit_rows == (JOINT,)


def test_release_joint_limits_keeps_the_clearance_and_names_bad_joints(get_robot):
    robot = get_robot("panda")
    field = cm.DistanceField(robot, cm.Scene([cm.Sphere("ball", 0.05, pose=[0.7, 0.5, 0.9])]))
    field.margin = field.h * math.log(field.m) + 0.003
    labels = list(field.labels)
    field.release_joint_limits([JOINT])
    assert field.labels == [lab for lab in labels if not lab.startswith(JOINT + " ")]
    assert field.margin == pytest.approx(field.h * math.log(field.m) + 0.003)
    field.release_joint_limits([JOINT])  # idempotent
    assert len(field.labels) == len(labels) - 2
    with pytest.raises(ValueError, match=r"\['not_a_joint'\] are not 1-DoF joints with finite limits"):
        field.release_joint_limits(["not_a_joint"])
    with pytest.raises(cm.ConfigurationError, match="goal_limits must be 'rows' or 'terms'"):
        cm.CCBFController(field, goal_limits="drop")


def test_limit_rows_clip_never_asks_for_motion_and_stops_on_a_failing_alpha(get_robot):
    robot, _, goal, iq, iv = _setup(get_robot)
    rows = LimitRows(robot.model, [JOINT], {JOINT: 1.0}, np.full(robot.nv, 2.0))
    q = goal.copy()
    q[iq] -= 0.01
    alpha = cm.LinearAlpha(0.5)
    out = np.zeros(robot.nv)
    out[iv] = 1.0
    assert rows.clip(out, q, alpha)[iv] == pytest.approx(0.005)  # towards the limit: at most 0.5·0.01
    assert rows.clip(-out, q, alpha)[iv] == -1.0  # away from it: untouched
    assert not rows.clip(np.zeros(robot.nv), q, alpha).any()

    def broken(D: float) -> float:
        raise RuntimeError("alpha failed")

    assert rows.clip(out, q, broken)[iv] == 0.0
    q[iq] = goal[iq] + 0.02  # past the limit: α > 0 asks for motion back, the clip does not add it
    assert rows.clip(np.zeros(robot.nv), q, alpha)[iv] == 0.0 and rows.clip(out, q, alpha)[iv] == 0.0


def test_two_joints_on_their_limits_with_self_collision(get_robot):
    """ur5 with self-collision: a goal with two joints on opposite limits is admitted and reached;
    no joint passes a limit on the way (the corpus arms: 126 of 126 such goals admitted, 0 violations)."""
    robot = get_robot("ur5")
    m = robot.model
    goal = robot.q0.copy()
    picks = [("shoulder_pan_joint", "lower"), ("wrist_3_joint", "upper")]
    for name, side in picks:
        iq = m.idx_qs[m.getJointId(name)]
        goal[iq] = m.lowerPositionLimit[iq] if side == "lower" else m.upperPositionLimit[iq]
    field = cm.DistanceField(robot, cm.Scene([]), self_collision=True)
    with warnings.catch_warnings():
        warnings.simplefilter("error", GoalWarning)
        ctl = cm.CCBFController(field, goal=goal)
    assert ctl.limit_rows == tuple(sorted(name for name, _ in picks))
    traj = cm.simulate(ctl, cm.GoalPotential(goal, robot=robot), robot.q0, dt=0.01, duration=20.0, goal=goal)
    q = np.asarray(traj.q)
    assert traj.status == "reached"
    assert np.all(q >= robot.lower - 1e-9) and np.all(q <= robot.upper + 1e-9)
