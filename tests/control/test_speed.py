"""ccbf_manip.control.speed: the nominal's joint speed is capped near contact."""

from __future__ import annotations

import numpy as np
import pytest

from ccbf_manip import ApproachSpeed, CCBFController, ConfigurationError, DistanceField, Scene, Sphere


def test_the_cap_grows_with_D_and_only_slows_a_fast_nominal():
    speed = ApproachSpeed(floor=1.0, slope=20.0)
    assert speed.cap(-0.3) == 1.0 and speed.cap(0.0) == 1.0 and speed.cap(0.05) == pytest.approx(2.0)
    assert speed.scale(np.array([0.5, -0.9]), 0.0) == 1.0
    s = speed.scale(np.array([0.5, -4.0]), 0.05)
    assert s == pytest.approx(0.5) and np.abs(s * np.array([0.5, -4.0])).max() == pytest.approx(2.0)
    assert speed.scale(np.zeros(3), -1.0) == 1.0


@pytest.mark.parametrize("bad", [dict(floor=0.0), dict(floor=float("nan")), dict(slope=-1.0), dict(slope=np.inf)])
def test_bad_values_are_named(bad):
    with pytest.raises(ConfigurationError, match="ApproachSpeed"):
        ApproachSpeed(**bad)


def test_the_filter_scales_the_nominal_near_contact_and_reports_it(get_robot, sample_free):
    robot = get_robot("panda")
    rng = np.random.default_rng(4)
    near = far = 0
    for _ in range(30):
        q, field = sample_free(robot, rng, min_clearance=0.005)
        ud = rng.normal(0.0, 3.0, robot.nv)
        ctrl = CCBFController(field, velocity_limit=None)
        plain = CCBFController(field, velocity_limit=None, approach_speed=None)
        u, info = ctrl.filter(q, ud)
        _, info_p = plain.filter(q, ud)
        cap = ctrl.approach_speed.cap(info.D)
        assert info_p.nominal_scale == 1.0
        if np.abs(ud).max() > cap:
            near += 1
            assert info.nominal_scale == pytest.approx(cap / np.abs(ud).max())
            # the QP's target is the scaled nominal: same command as the paper's QP given s·u_d
            u_s, _ = plain.filter(q, info.nominal_scale * ud)
            np.testing.assert_allclose(u, u_s, atol=1e-7)
        else:
            far += 1
            assert info.nominal_scale == 1.0
    assert near > 0 and far > 0


def test_a_start_in_collision_still_recovers_at_the_barrier_rate(get_robot):
    """Only the nominal is scaled: the barrier may still ask for more than the cap to get out."""
    robot = get_robot("point_2d")
    field = DistanceField(robot, Scene([Sphere("ball", 0.5, pose=[0.0, 0.0, 0.0])]))
    ctrl = CCBFController(field, velocity_limit=None, approach_speed=ApproachSpeed(floor=0.01, slope=0.0),
                          circulation=False)  # fmt: skip
    q = np.array([0.2, 0.0])  # 30 cm deep
    u, info = ctrl.filter(q, np.array([-1.0, 0.0]))  # the nominal pushes in
    assert info.nominal_scale == pytest.approx(0.01)
    assert info.N @ u >= info.bound - 1e-9 and np.linalg.norm(u) > 0.01
