"""SafetyLoop: joint-name mapping, timeouts, dropped inputs, obstacle updates and twist estimates,
statuses; real robots (panda, ur5, a continuous-joint arm), the real filter."""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin
import pytest

import ccbf_manip as cm
from ccbf_manip.exceptions import ConfigurationError
from ccbf_manip.loop import Level, SafetyLoop, default_controller

TABLE = cm.Box("table", (0.6, 1.0, 0.04), pose=[0.6, 0.0, 0.1])


@pytest.fixture(scope="module")
def panda(get_robot):
    return get_robot("panda")


def make_loop(robot, *obstacles, **kw):
    return SafetyLoop(robot, cm.Scene([*obstacles]), **kw)


def reference(robot, scene, q, ud):
    """The filter alone on the same scene (a fresh controller)."""
    return default_controller(robot, cm.Scene(list(scene)))(q, ud)


def test_shuffled_and_extra_joints_give_the_model_order_command(panda):
    loop = make_loop(panda, TABLE)
    names = list(loop.joint_names)
    assert names == panda.joint_names  # model joint order, as inspect prints it
    rng = np.random.default_rng(0)
    q = panda.q0 + rng.uniform(-0.2, 0.2, panda.nq)
    ud = rng.uniform(-0.5, 0.5, panda.nv)
    loop.set_nominal(ud, now=0.0)
    perm = rng.permutation(len(names))
    shuffled = [names[k] for k in perm] + ["panda_finger_joint1"]
    step = loop.step([*q[perm], 0.04], shuffled, now=0.01)
    assert step.status.level == Level.OK, step.status.message
    u_ref, info = reference(panda, loop.scene, q, ud)
    np.testing.assert_allclose(step.velocity, u_ref, atol=1e-7)
    np.testing.assert_allclose(step.positions, q)
    assert step.status.D == pytest.approx(info.D, abs=1e-12)
    assert step.status.closest == info.evaluation.min_label
    assert step.status.distance == pytest.approx(info.evaluation.min_distance, abs=1e-12)
    assert step.status.latency >= step.status.filter_time > 0.0
    np.testing.assert_allclose(step.target(0.01), q + 0.01 * u_ref, atol=1e-9)
    # the nominal matched by name (JointTrajectory velocities), shuffled too
    assert loop.set_nominal(ud[perm], [names[k] for k in perm], now=0.02)
    step2 = loop.step(q, now=0.03)
    np.testing.assert_allclose(step2.velocity, u_ref, atol=1e-7)


def test_missing_joints_are_an_error_with_zero_command_and_subsets_merge(panda):
    loop = make_loop(panda, TABLE)
    names = list(loop.joint_names)
    loop.set_nominal(np.full(7, 0.2), now=0.0)
    step = loop.step(panda.q0[:5], names[:5], now=0.0)
    assert step.status.level == Level.ERROR
    assert "missing joints ['panda_joint6', 'panda_joint7']" in step.status.message
    assert not step.velocity.any() and step.status.filter_status == ""
    # the rest in a second message (two publishers of one robot): both halves are fresh
    step = loop.step(panda.q0[5:], names[5:], now=0.02)
    assert step.status.level == Level.OK and step.velocity.any()
    # the first half goes stale while the second keeps coming
    step = loop.step(panda.q0[5:], names[5:], now=0.2)
    assert step.status.level == Level.ERROR and "not updated for" in step.status.message
    assert "panda_joint1" in step.status.message and not step.velocity.any()


def test_stale_nominal_is_replaced_by_zero_and_the_filter_still_runs(panda):
    loop = make_loop(panda, TABLE, nominal_timeout=0.1)
    q = panda.q0
    ud = np.full(7, 0.3)
    loop.set_nominal(ud, now=0.0)
    fresh = loop.step(q, now=0.09)
    assert not fresh.status.nominal_stale and fresh.status.level == Level.OK
    np.testing.assert_allclose(fresh.velocity, reference(panda, loop.scene, q, ud)[0], atol=1e-7)
    stale = loop.step(q, now=0.25)
    assert stale.status.nominal_stale and stale.status.level == Level.OK  # a zero nominal is a normal mode
    assert "zero nominal" in stale.status.message and stale.status.filter_status == "ok"
    np.testing.assert_allclose(stale.velocity, 0.0, atol=1e-9)  # static scene, D > 0: zero is safe
    # a ball approaching at a steady rate: the zero nominal still gives a non-zero safe command
    data = panda.model.createData()
    pin.framesForwardKinematics(panda.model, data, q)
    p_hand = data.oMf[panda.model.getFrameId("panda_hand")].translation
    t = 0.3
    for k in range(4):  # from 25 cm above the hand, down at 0.8 m/s, every 20 ms
        t += 0.02
        loop.set_obstacle(cm.Sphere("ball", 0.06, pose=p_hand + [0.0, 0.0, 0.25 - 0.8 * 0.02 * k]), now=t)
    step = loop.step(q, now=t)
    assert step.status.nominal_stale
    np.testing.assert_allclose(loop.scene["ball"].velocity[:3], [0.0, 0.0, -0.8], atol=1e-9)
    assert np.abs(step.velocity).max() > 0.05, step.status


def test_stale_joint_states_give_zero_and_error_and_the_watchdog_sees_them(panda):
    loop = make_loop(panda, TABLE, state_timeout=0.1)
    loop.set_nominal(np.full(7, 0.3), now=1.0)
    assert loop.check(now=1.0).status.level == Level.ERROR  # no joint state yet
    ok = loop.step(panda.q0, now=1.0, stamp=0.95)
    assert ok.status.level == Level.OK and ok.velocity.any()
    old = loop.step(panda.q0, now=1.05, stamp=0.9)  # measured 0.15 s ago
    assert old.status.level == Level.ERROR and not old.velocity.any()
    assert "0.150 s old" in old.status.message
    assert loop.check(now=1.08) is None  # the last message arrived 0.03 s ago
    late = loop.check(now=1.2)
    assert late is not None and late.status.level == Level.ERROR and not late.velocity.any()
    assert "no joint state for 0.150 s" in late.status.message
    # positions measured long ago but still the freshest: stale too
    step = loop.step(panda.q0[:3], list(loop.joint_names[:3]), now=1.2)
    assert step.status.level == Level.ERROR and "not updated" in step.status.message


@pytest.mark.parametrize(
    "bad",
    [
        [math.nan] * 7,
        [0.0] * 6 + [math.inf],
        [0.0] * 6,
        [0.0] * 8,
        "seven",
        None,
        [[0.0] * 7],
    ],
)
def test_bad_joint_states_and_nominals_are_dropped_with_warn_never_raised(panda, bad):
    loop = make_loop(panda, TABLE)
    first = loop.step(bad, now=0.0)  # nothing valid yet: zero and an error naming the drop
    assert first.status.level == Level.ERROR and "joint state dropped" in first.status.message
    assert not first.velocity.any()
    ud = np.full(7, 0.3)
    loop.set_nominal(ud, now=0.0)
    good = loop.step(panda.q0, now=0.01)
    dropped = loop.step(bad, now=0.02)  # answered from the last valid (fresh) positions
    assert dropped.status.level == Level.WARN and "joint state dropped" in dropped.status.message
    np.testing.assert_allclose(dropped.velocity, good.velocity, atol=1e-7)
    assert not loop.set_nominal(bad, now=0.03)  # the previous nominal stays
    after = loop.step(panda.q0, now=0.04)
    assert after.status.level == Level.WARN and "nominal dropped" in after.status.message
    np.testing.assert_allclose(after.velocity, good.velocity, atol=1e-7)
    assert loop.step(panda.q0, now=0.05).status.level == Level.OK  # a drop is reported once
    assert after.status.dropped == 3
    # a dropped message after the positions went stale: zero
    late = loop.step(bad, now=0.3)
    assert late.status.level == Level.ERROR and not late.velocity.any()


def test_duplicate_joint_names_and_named_nominals_with_missing_joints(panda):
    loop = make_loop(panda, TABLE)
    names = list(loop.joint_names)
    step = loop.step(np.zeros(8), [*names, names[0]], now=0.0)
    assert "duplicate joint names ['panda_joint1']" in step.status.message
    loop.step(panda.q0, now=0.0)
    assert loop.set_nominal([0.1] * 6, names[:6], now=0.0)
    step = loop.step(panda.q0, now=0.01)
    assert step.status.level == Level.WARN and "no velocity for ['panda_joint7']: 0 used" in step.status.message
    np.testing.assert_allclose(step.velocity, reference(panda, loop.scene, panda.q0, [0.1] * 6 + [0.0])[0], atol=1e-7)


def _rotation(t):
    return pin.rpy.rpyToMatrix(0.0, 0.0, 0.5 * t)


def test_twist_estimate_at_a_steady_rate_irregular_rate_and_expiry(panda):
    loop = make_loop(panda, TABLE)
    v = np.array([0.1, -0.2, 0.05])

    def box(t):
        return cm.Box("crate", (0.1, 0.1, 0.1), pose=pin.SE3(_rotation(t), np.array([0.6, 0.3, 0.6]) + v * t))

    for t in (0.0, 0.033, 0.066):
        loop.set_obstacle(box(t), now=t)
        if t < 0.066:
            assert not loop.scene["crate"].velocity.any()  # two intervals before an estimate
    np.testing.assert_allclose(loop.scene["crate"].velocity, [*v, 0.0, 0.0, 0.5], atol=1e-9)
    loop.step(panda.q0, now=0.07)
    assert loop.scene["crate"].velocity.any()
    loop.step(panda.q0, now=0.2)  # no update for 0.134 s > twice the 0.033 s interval
    assert not loop.scene["crate"].velocity.any()
    loop.set_obstacle(box(0.4), now=0.4)  # irregular: 0.334 s after 0.033 s
    assert not loop.scene["crate"].velocity.any()
    loop.set_obstacle(box(1.5), now=1.5)  # too far apart (> velocity_max_interval)
    loop.set_obstacle(box(2.6), now=2.6)
    assert not loop.scene["crate"].velocity.any()
    loop.set_obstacle(box(2.6), now=2.6)  # the same stamp again (republished): no estimate
    assert not loop.scene["crate"].velocity.any()


def test_obstacles_added_reshaped_removed_rebuild_the_controller(panda):
    loop = make_loop(panda, TABLE)
    m0 = loop.controller.field.m
    c0 = loop.controller
    assert loop.set_obstacle(cm.Sphere("a/1", 0.05, pose=[0.5, 0.3, 0.5]), now=0.0)
    assert loop.controller is not c0 and loop.controller.field.m > m0
    c1 = loop.controller
    loop.set_obstacle(cm.Sphere("a/1", 0.05, pose=[0.5, 0.31, 0.5]), now=0.01)
    assert loop.controller is c1  # a move: no rebuild
    loop.set_obstacle(cm.Sphere("a/1", 0.08, pose=[0.5, 0.31, 0.5]), now=0.02)
    assert loop.controller is not c1 and loop.scene["a/1"].radius == 0.08  # reshaped
    loop.update_obstacles([cm.Box("a/2", (0.1, 0.1, 0.1), pose=[0.4, -0.3, 0.5]),
                           cm.Cylinder("b/1", 0.05, 0.3, pose=[0.3, 0.4, 0.3])], now=0.03)  # fmt: skip
    assert set(loop.scene.names) == {"table", "a/1", "a/2", "b/1"}
    assert loop.clear_obstacles("a/")
    assert set(loop.scene.names) == {"table", "b/1"}
    assert not loop.remove_obstacle("table")  # fixed: never removed by obstacle updates
    assert not loop.set_obstacle(cm.Sphere("table", 0.1), now=0.04)
    assert not loop.remove_obstacle("nope")
    step = loop.step(panda.q0, now=0.05)
    assert step.status.level == Level.WARN
    assert "'table' not removed: fixed" in step.status.message and "'nope' not removed: unknown" in step.status.message
    assert loop.clear_obstacles()
    assert loop.scene.names == ["table"]
    assert loop.controller.field.m == m0
    np.testing.assert_allclose(loop.step(panda.q0, now=0.06).velocity, 0.0, atol=1e-9)


def test_a_controller_factory_error_keeps_the_old_scene(panda):
    calls = []

    def factory(robot, scene):
        calls.append(scene.names)
        if "bad" in scene:
            raise ValueError("cannot use it")
        return default_controller(robot, scene)

    loop = make_loop(panda, TABLE, controller=factory)
    assert not loop.set_obstacle(cm.Sphere("bad", 0.1, pose=[0.5, 0.0, 0.5]), now=0.0)
    assert loop.scene.names == ["table"] and calls == [["table"], ["table", "bad"]]
    step = loop.step(panda.q0, now=0.0)
    assert step.status.level == Level.WARN and "cannot use it" in step.status.message


def test_other_robot_and_continuous_joints(get_robot, tmp_path):
    ur5 = get_robot("ur5")
    loop = SafetyLoop(ur5)  # no obstacles: joint limits and self-collision only
    assert len(loop.joint_names) == ur5.nv == 6
    step = loop.step(ur5.q0[::-1], list(loop.joint_names)[::-1], now=0.0)
    assert step.status.level == Level.OK and step.status.filter_status == "ok"
    urdf = tmp_path / "wheel.urdf"
    urdf.write_text(
        """<robot name="wheel"><link name="base"/><link name="l1"><collision><geometry><box size="0.1 0.1 0.4"/></geometry>
        <origin xyz="0 0 0.3"/></collision></link><link name="l2"><collision><origin xyz="0 0 0.2"/><geometry>
        <cylinder radius="0.03" length="0.3"/></geometry></collision></link>
        <joint name="spin" type="continuous"><parent link="base"/><child link="l1"/><axis xyz="0 0 1"/><limit effort="1" velocity="2"/></joint>
        <joint name="lift" type="revolute"><parent link="l1"/><child link="l2"/><origin xyz="0 0 0.5"/><axis xyz="0 1 0"/>
        <limit lower="-2" upper="2" effort="1" velocity="2"/></joint></robot>"""
    )
    robot = cm.load_robot(urdf)
    assert robot.nq == 3 and robot.nv == 2
    loop = SafetyLoop(robot, cm.Scene([cm.Sphere("ball", 0.05, pose=[0.3, 0.0, 0.7])]))
    step = loop.step([0.3, 7.0], ["lift", "spin"], now=0.0)  # a continuous angle beyond 2π
    assert step.status.level == Level.OK, step.status.message
    q = np.array([math.cos(7.0), math.sin(7.0), 0.3])
    np.testing.assert_allclose(step.velocity, reference(robot, loop.scene, q, np.zeros(2))[0], atol=1e-9)
    np.testing.assert_allclose(step.positions, [7.0, 0.3])  # the angle as given: targets follow it
    with pytest.raises(ConfigurationError, match="velocity components"):
        SafetyLoop(cm.load_robot(urdf, base="free"))
    with pytest.raises(ConfigurationError, match="nominal_timeout"):
        SafetyLoop(robot, nominal_timeout=0.0)
