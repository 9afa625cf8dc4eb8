"""ccbf_manip.control.gains: α, β and the Assumption-1 checks (paper Assumption 1-6, 1-7)."""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest

from ccbf_manip import CCBFController, DistanceField, LinearAlpha, LinearBeta
from ccbf_manip.control.gains import check_alpha, check_beta, check_beta_at_goal
from ccbf_manip.exceptions import ConfigurationError
from ccbf_manip.scene import Scene, Sphere


def test_linear_alpha_and_recovery():
    a = LinearAlpha(0.5)
    assert a(0.0) == 0.0 and a(0.2) == pytest.approx(-0.1) and a(-0.2) == pytest.approx(0.1)
    r = LinearAlpha(0.5, recovery=0.3)
    assert r(-0.2) == pytest.approx(0.3) and r(-1.0) == pytest.approx(0.5) and r(0.2) == pytest.approx(-0.1)


def test_linear_beta():
    b = LinearBeta(0.6, 2.25)
    assert b(0.0) == 0.6 and b(0.6 / 2.25) == pytest.approx(0.0) and b(1.0) < 0


def test_check_alpha():
    check_alpha(LinearAlpha())
    with pytest.raises(ConfigurationError, match=r"alpha\(0\) must be 0"):
        check_alpha(lambda D: 0.1 - 0.5 * D)
    with pytest.raises(ConfigurationError, match=r"alpha\(D\) must be < 0 .* alpha\(0.001\)"):
        check_alpha(lambda D: 0.5 * D)
    with pytest.warns(UserWarning, match=r"alpha\(-0.001\) = .*error.*cannot drive D back up"):
        check_alpha(lambda D: -math.sqrt(D))
    with pytest.warns(UserWarning, match=r"alpha\(-0.001\) = 0.0 is not > 0"):
        check_alpha(lambda D: min(-0.5 * D, 0.0))


def test_check_beta():
    check_beta(LinearBeta(), radius=1.0)
    check_beta(LinearBeta(5.0, 1.0), radius=math.inf)
    with pytest.raises(ConfigurationError, match=r"beta\(0\) must be > 0"):
        check_beta(LinearBeta(-0.1, 1.0), radius=1.0)
    with pytest.raises(ConfigurationError, match=r"beta\(0\) = 1.0 must be < r = 0.5"):
        check_beta(LinearBeta(1.0, 2.0), radius=0.5)
    with pytest.raises(ConfigurationError, match=r"decreasing.*beta\(0\) = 0.3 but beta\(0.05\) = 0.3"):
        check_beta(lambda D: 0.3 + 0.0 * D, radius=1.0)
    with pytest.raises(ConfigurationError, match=r"negative for large D"):
        check_beta(lambda D: 0.5 * np.exp(-D), radius=1.0)


def test_check_beta_at_goal():
    check_beta_at_goal(LinearBeta(0.5, 10.0), 0.1)
    with pytest.raises(ConfigurationError, match=r"beta\(D\(q_goal\)\) = 0.4 must be < 0 .*D\(q_goal\) = 0.01"):
        check_beta_at_goal(LinearBeta(0.5, 10.0), 0.01)
    with pytest.raises(ConfigurationError, match="q_goal"):
        check_beta_at_goal(LinearBeta(0.5, 10.0), math.nan)


def test_assumption_checks(get_robot):
    robot = get_robot("planar_4dof")  # URDF velocity limits: r = 1
    scene = Scene([Sphere("ball", 0.5, pose=[1.5, 1.3, 0.0])])
    field = DistanceField(robot, scene, smoothing=0.04, margin=0.15, squared=True)
    with pytest.raises(ValueError, match=r"beta\(0\).*< r"):
        CCBFController(field, beta=LinearBeta(a=1.0, b=2.25))
    with pytest.raises(ValueError, match=r"beta\(0\).*< r"):
        CCBFController(field, beta=LinearBeta(a=0.8, b=2.25), velocity_limit=0.5)
    with pytest.raises(ValueError, match=r"alpha\(0\) must be 0"):
        CCBFController(field, alpha=lambda D: 0.1 - 0.5 * D)
    with pytest.raises(ValueError, match=r"alpha\(D\) must be < 0"):
        CCBFController(field, alpha=lambda D: 0.5 * D)
    with pytest.raises(ValueError, match=r"beta\(0\) must be > 0"):
        CCBFController(field, beta=LinearBeta(a=-0.1, b=1.0))
    with pytest.raises(ValueError, match="decreasing"):
        CCBFController(field, beta=lambda D: 0.3 + 0.0 * D)
    # β(D(q_g)) < 0: a goal far from everything passes, one close to the obstacle fails
    CCBFController(field, beta=LinearBeta(0.6, 2.25), goal=np.array([np.pi / 2, 0, 0, 0]))
    near = np.array([0.2, 0.0, 0.0, 0.0])  # D ≈ 0.09: β(D) ≈ 0.39 > 0
    assert field(near).D > 0 and 0.6 - 2.25 * field(near).D > 0
    with pytest.raises(ValueError, match=r"beta\(D\(q_goal\)\).*Assumption 1-7"):
        CCBFController(field, beta=LinearBeta(0.6, 2.25), goal=near)
    with pytest.raises(ValueError, match="goal"):
        CCBFController(field, goal=np.zeros(3))
    # CBF-only ignores β entirely
    CCBFController(field, beta=LinearBeta(a=5.0, b=1.0), circulation=False)


# ---------------------------------------------------------------- the default β (fitted to box and goal)
def test_default_beta_is_the_first_release_one_for_wide_boxes_and_far_goals():
    from ccbf_manip.control.gains import default_beta

    assert default_beta(radius=2.0, D_ref=0.3) == LinearBeta(0.5, 10.0)
    assert default_beta(radius=float("inf"), D_ref=None) == LinearBeta(0.5, 10.0)
    b = default_beta(radius=0.2, D_ref=0.008)  # a slow finger and a grasp 8 mm from the shelf
    assert b(0.0) == pytest.approx(0.1) and b(0.004) == pytest.approx(0.0) and b(0.008) < 0


def test_default_controller_builds_for_a_goal_next_to_an_obstacle(get_robot):
    """A grasp-like goal 6 mm from a wall: the default β ends its band below D(q_g); an explicit
    LinearBeta() cannot stop there and the error names a band that would."""
    import ccbf_manip as cm

    robot = get_robot("point_2d")
    wall = cm.Box("wall", (0.4, 1.6, 1.0), pose=[0.0, 0.0, 0.0])
    field = cm.DistanceField(robot, cm.Scene([wall]), joint_limits=False)  # m = 1: D = d
    far = np.array([-0.3, 0.3])
    goal = far + np.array([field.evaluate(far).D - 0.006, 0.0])
    D_goal = field.evaluate(goal).D
    assert D_goal == pytest.approx(0.006, abs=1e-6)
    ctl = cm.CCBFController(field, goal=goal)
    assert ctl.beta(D_goal) < 0 < ctl.beta(0.0) < ctl.radius
    with pytest.raises(ValueError, match=r"could never stop at its goal\. Fix: a band ending below D\(q_goal\)"):
        cm.CCBFController(field, goal=goal, beta=LinearBeta())
    fix = cm.LinearBeta(0.5, 0.5 / 0.003)  # the band the message proposes
    cm.CCBFController(field, goal=goal, beta=fix)


def test_default_alpha_is_the_papers_for_far_goals_and_faster_near_a_surface():
    from ccbf_manip.control.gains import default_alpha

    assert default_alpha(D_goal=None) == LinearAlpha(0.5)
    assert default_alpha(D_goal=0.3) == LinearAlpha(0.5) == default_alpha(D_goal=0.02)  # ln(2.5)/2 < 0.5
    assert default_alpha(D_goal=-0.01) == LinearAlpha(0.5) == default_alpha(D_goal=math.nan)
    a = default_alpha(D_goal=0.0006)  # a grasp 0.6 mm inside the band: 2 s from D = 0.05 to it
    assert a.eta == pytest.approx(math.log(0.05 / 0.0006) / 2.0)
    assert default_alpha(D_goal=1e-9).eta == 5.0  # capped: η·dt ≤ 0.05 at 100 Hz


def test_default_controller_reaches_a_goal_next_to_a_wall_in_seconds(get_robot):
    """A goal 1 mm from a wall, from 6 cm away, straight at it: with the paper's α the barrier's
    e-folds alone take 2·ln(60) = 8.2 s; the default α fitted to the goal arrives in a few, never
    closer to the wall than the goal is."""
    import ccbf_manip as cm

    robot = get_robot("point_2d")
    wall = cm.Box("wall", (0.4, 1.6, 1.0), pose=[0.0, 0.0, 0.0])
    field = cm.DistanceField(robot, cm.Scene([wall]), joint_limits=False)  # m = 1: D = d
    start = np.array([-0.3, 0.3])
    goal = start + np.array([field.evaluate(start).D - 0.001, 0.0])
    start = goal - np.array([0.059, 0.0])
    assert field.evaluate(goal).D == pytest.approx(0.001, abs=1e-6)
    times = {}
    for name, alpha in (("fitted", None), ("paper", LinearAlpha(0.5))):
        ctl = cm.CCBFController(field, goal=goal, alpha=alpha)
        traj = cm.simulate(
            ctl,
            cm.GoalPotential(goal, robot=robot),
            start,
            dt=0.01,
            duration=20.0,
            goal_tolerance=1e-3,
            stuck_speed=1e-6,
        )
        assert traj.status == "reached", (name, traj.status)
        assert min(float(field.evaluate(q).min_distance) for q in traj.q) > 0.0
        times[name] = traj.time_to_goal
    assert cm.CCBFController(field, goal=goal).alpha.eta > 1.5
    assert times["fitted"] < 0.7 * times["paper"], times  # measured 4.06 s against 6.79 s


def test_a_goal_inside_the_margin_warns_and_builds(get_robot):
    import ccbf_manip as cm
    from ccbf_manip.control import GoalWarning

    robot = get_robot("point_2d")
    wall = cm.Box("wall", (0.4, 1.6, 1.0), pose=[0.0, 0.0, 0.0])
    field = cm.DistanceField(robot, cm.Scene([wall]), joint_limits=False)
    goal = np.array([-0.195, 0.3])  # 5 mm inside the wall's face
    with pytest.warns(GoalWarning, match="inside the safety margin"):
        cm.CCBFController(field, goal=goal)
    with pytest.raises(ValueError, match="No beta can work"):
        cm.CCBFController(field, goal=goal, beta=LinearBeta())


def test_a_clear_goal_inside_the_margin_lowers_the_smoothing(get_robot):
    """A goal 1 cm from two walls at once (D = 1 cm − h ln 2 < 0 with h = 2 cm): the default controller
    lowers h until D(q_g) > 0 (δ follows; D ≥ 0 still gives every F_i ≥ 0); a goal 4 mm from both,
    a user's clearance that covers the goal, or an explicit β keep today's warning and field."""
    import ccbf_manip as cm
    from ccbf_manip.control import GoalWarning
    from ccbf_manip.control.goal_fit import MIN_SMOOTHING_MARGIN

    robot = get_robot("point_2d")
    goal = np.array([0.0, 0.3])

    def corridor(gap: float) -> cm.DistanceField:
        def walls(w: float) -> cm.Scene:
            return cm.Scene([cm.Box(f"wall{s}", (0.1, 1.6, 1.0), pose=[s * w, 0.0, 0.0]) for s in (-1, 1)])

        probe = cm.DistanceField(robot, walls(0.3), smoothing=0.02)
        w = 0.3 + gap - float(probe.pair_distances(goal).min())  # both faces ``gap`` from the goal
        return cm.DistanceField(robot, walls(w), smoothing=0.02)

    field = corridor(0.01)
    log_m = math.log(field.m)
    ev = field.evaluate(goal)
    assert ev.D < 0 and float(ev.values.min()) == pytest.approx(0.01, abs=1e-9)
    with warnings.catch_warnings():
        warnings.simplefilter("error", GoalWarning)
        ctl = cm.CCBFController(field, goal=goal)
    h_before, h_after = ctl.smoothing_fit
    assert h_before == 0.02 and field.h == h_after < 0.02
    assert field.margin == pytest.approx(h_after * log_m) and field.margin >= MIN_SMOOTHING_MARGIN - 1e-12
    D_goal = field.evaluate(goal).D
    assert D_goal >= 0.01 - field.margin - 1e-12 > 0 and ctl.beta(D_goal) < 0

    field = corridor(0.004)  # within MIN_SMOOTHING_MARGIN of the walls
    with pytest.warns(GoalWarning, match="inside the safety margin"):
        ctl = cm.CCBFController(field, goal=goal)
    assert ctl.smoothing_fit is None and field.h == 0.02

    field = corridor(0.01)
    field.margin = field.h * math.log(field.m) + 0.008  # a clearance of 8 mm: the goal is 2 mm beyond it
    with pytest.warns(GoalWarning):
        cm.CCBFController(field, goal=goal)
    assert field.h == 0.02

    field = corridor(0.01)
    with pytest.raises(ValueError):  # an explicit β is the user's: no fit, and Assumption 1-7 fails
        cm.CCBFController(field, goal=goal, beta=LinearBeta())
    assert field.h == 0.02
