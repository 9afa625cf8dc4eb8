"""omega="auto": the AutoCirculation circulation policy (ccbf_manip.control.policies)."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

import ccbf_manip as cm
from ccbf_manip.control import AutoCirculation, candidate_omegas
from ccbf_manip.exceptions import ConfigurationError
from ccbf_manip.scenarios import planar_arm


@pytest.fixture(autouse=True)
def _quiet():
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        yield


@pytest.mark.parametrize("n", [2, 3, 4, 6, 7])
def test_candidates_are_valid_and_distinct(n):
    base = cm.default_omega(n)
    cands = candidate_omegas(n, base)
    assert np.array_equal(cands[0], base) and np.array_equal(cands[1], -base)
    assert len(cands) == {2: 2, 3: 6, 4: 4, 6: 4, 7: 6}[n]  # cyclic shifts that repeat a pairing are dropped
    for W in cands:
        cm.check_omega(W, n)
    for i in range(len(cands)):
        for j in range(i):
            assert not np.allclose(cands[i], cands[j])


def _point_field():
    robot = cm.load_robot("point_2d")
    scene = cm.Scene([cm.Sphere("ball", 0.5, pose=[0.0, 0.0, 0.0])])
    return cm.DistanceField(robot, scene, joint_limits=False)


def test_entry_picks_the_tangent_agreeing_with_the_nominal():
    dfield = _point_field()
    q = np.array([-0.55, 0.05])  # just left of the ball, β(D) > 0
    ev = dfield(q)
    ud = np.array([1.0, 0.0])  # straight through the ball
    pol = AutoCirculation(2)
    W = pol.omega(q, ev, ud, beta=0.4)
    N = ev.gradient / np.linalg.norm(ev.gradient)
    assert float((W @ N) @ ud) > 0.0  # circulates the way u_d leans
    assert pol.state["entries"] == 1 and pol.state["reason"] == "entry" and pol.state["in_band"]
    pol2 = AutoCirculation(2, base=-cm.default_omega(2))
    assert np.array_equal(pol2.omega(q, ev, ud, beta=0.4), W)  # the same choice from either start
    # outside the band (β ≤ 0) the policy keeps its Ω and does not count an entry
    pol.reset()
    assert np.array_equal(pol.omega(q, ev, ud, beta=-0.1), pol.candidates[0])
    assert pol.state["entries"] == 0


def test_standstill_switch_and_hysteresis():
    dfield = _point_field()
    q = np.array([-0.55, 0.0])
    ev = dfield(q)
    pol = AutoCirculation(2, goal=np.array([1.0, 0.0]), still_calls=10)
    first = pol.omega(q, ev, np.array([1.0, 0.0]), beta=0.4)
    picks = [pol.omega(q, ev, np.array([1.0, 0.0]), beta=0.4) for _ in range(400)]
    assert pol.state["reason"] == "standstill"
    assert np.array_equal(picks[9], -first)  # the first switch is to −Ω, after still_calls calls
    changes = [k for k in range(1, len(picks)) if not np.array_equal(picks[k], picks[k - 1])]
    gaps = np.diff([0, *changes])
    assert len(changes) == pol.state["switches"] <= 6
    assert np.all(np.diff(gaps) > 0)  # each choice is kept longer than the previous one


def test_controller_option_auto():
    dfield = _point_field()
    goal = np.array([1.2, 0.0])
    ctrl = cm.CCBFController(dfield, omega="auto", goal=goal, velocity_limit=1.0)
    assert isinstance(ctrl.policy, AutoCirculation)
    assert ctrl.policy.lookahead is not None and ctrl.policy.lookahead.bound  # on with a goal
    assert cm.CCBFController(dfield, omega="auto").policy.lookahead is None  # no goal: no V to score
    u, info = ctrl.filter(np.array([-0.6, 0.01]), np.array([1.0, 0.0]))
    assert info.ok and set(info.policy) >= {"index", "switches", "entries", "in_band", "window", "reason"}
    assert float(info.T @ u) >= info.beta * np.linalg.norm(info.T) - 1e-6
    with pytest.raises(ConfigurationError, match="'auto'"):
        cm.CCBFController(dfield, omega="automatic")


def _arm(policy):
    sc = planar_arm.scenario(omega="printed")
    ctrl = cm.CCBFController(
        sc.field,
        omega=policy,
        alpha=cm.LinearAlpha(0.5),
        beta=cm.LinearBeta(0.6, 2.25),
        velocity_limit=1.0,
        goal=sc.goal,
    )
    return sc, cm.simulate(ctrl, sc.nominal, sc.q0, dt=0.01, duration=60.0, goal=sc.goal, goal_tolerance=1e-2)


def test_paper_arm_reaches_from_the_printed_omega():
    printed = planar_arm.arm_omega("printed")
    sc, tr = _arm(AutoCirculation(4, base=printed, potential=sc_potential()))
    assert tr.status == "reached" and float(np.min(tr.min_distance)) > 0.0
    # without the entry choice the stall test has to rescue it (the printed Ω alone orbits)
    _, tr2 = _arm(AutoCirculation(4, base=printed, potential=sc_potential(), choose_at_entry=False))
    assert tr2.status == "reached" and tr2.time_to_goal > tr.time_to_goal
    # with the look-ahead (what omega="auto" does with a goal): the 5 s rollouts of ±Ω pick −Ω
    sc = planar_arm.scenario(omega="printed")
    pol = AutoCirculation(4, base=printed, potential=sc.nominal.potential, nominal=sc.nominal)
    _, tr3 = _arm(pol)
    assert pol.lookahead is not None and pol.lookahead.events >= 1
    assert tr3.status == "reached" and float(np.min(tr3.min_distance)) > 0.0
    assert np.array_equal(pol.candidates[pol.state["index"]], -printed)


def sc_potential():
    return planar_arm.scenario(omega="printed").nominal.potential


def _two_way_point():
    """A ball across the straight path and a wall that closes the way over it (y > 0)."""
    robot = cm.load_robot("point_2d")
    scene = cm.Scene(
        [
            cm.Sphere("ball", 0.5, pose=[0.0, 0.0, 0.0]),
            cm.Box("wall", [0.3, 1.6, 0.3], pose=[0.0, 1.2, 0.0]),
        ]
    )
    return cm.DistanceField(robot, scene, joint_limits=False)


def test_lookahead_picks_the_open_side():
    dfield = _two_way_point()
    goal, q0 = np.array([1.2, 0.0]), np.array([-0.75, 0.05])
    nominal = cm.GoalPotential(goal, saturation=1.0)
    opts = dict(alpha=cm.LinearAlpha(1.0), beta=cm.LinearBeta(0.5, 10.0), velocity_limit=1.0, goal=goal)
    runs = {}
    for ahead in (False, True):
        pol = AutoCirculation(2, goal=goal, nominal=nominal if ahead else None)
        ctrl = cm.CCBFController(dfield, omega=pol, **opts)
        runs[ahead] = pol, cm.simulate(ctrl, nominal, q0, dt=0.01, duration=20.0, goal=goal, goal_tolerance=0.02)
    # q0 is above the axis, so u_d leans over the ball: the agreement choice goes up, along the
    # wall and round its top (y ≈ 2) before it arrives
    pol, tr = runs[False]
    assert pol.lookahead is None and tr.status == "reached" and tr.q[:, 1].max() > 1.5
    # the look-ahead rolls both tangents forward 5 s and takes the open side, under the ball
    pol, fast = runs[True]
    assert pol.lookahead is not None and pol.lookahead.events == 1 and pol.state["switches"] == 0
    assert fast.q[:, 1].max() < 0.3 and fast.q[:, 1].min() < -0.4
    assert fast.status == "reached" and fast.time_to_goal < tr.time_to_goal
    assert float(np.min(fast.min_distance)) > 0.0


def test_lookahead_rescues_a_panda_scene_the_agreement_choice_loses():
    """panda ``single``, seed 1, scene 5: the agreement choice (±Ω by T̂ᵀu_d) circulates away and
    times out at 20 s without a switch; the look-ahead's entry choice arrives."""
    from ccbf_manip.escape.rollout import _nominal
    from ccbf_manip.escape.suites import build_problem, generate_scene

    spec = generate_scene("panda", "single", seed=1, index=5)
    prob = build_problem(spec)
    nominal = _nominal(prob)
    out = {}
    for ahead in (False, True):
        pol = AutoCirculation(prob.robot.nv, goal=prob.goal, model=prob.robot.model, nominal=nominal if ahead else None)
        ctrl = cm.CCBFController(prob.field, omega=pol, alpha=cm.LinearAlpha(1.0), beta=cm.LinearBeta(0.5, 10.0),
                                 goal=prob.goal)  # fmt: skip
        tr = cm.simulate(
            ctrl, nominal, prob.start, dt=0.01, duration=spec.duration, goal=prob.goal, goal_tolerance=0.02
        )
        out[ahead] = tr
        assert float(np.min(tr.min_distance)) > 0.0
    assert out[False].status == "timeout" and out[True].status == "reached"


def test_lookahead_arguments():
    from ccbf_manip.control.lookahead import Lookahead

    nominal = cm.GoalPotential(np.zeros(2))
    with pytest.raises(ValueError, match="horizon"):
        Lookahead(nominal, lambda q: 0.0, horizon=0.0)
    with pytest.raises(ValueError, match="final_weight"):
        Lookahead(nominal, lambda q: 0.0, final_weight=-1.0)
    with pytest.raises(RuntimeError, match="bind"):
        Lookahead(nominal, lambda q: 0.0).score(np.zeros(2), cm.default_omega(2))
    with pytest.raises(ValueError, match="potential or goal"):
        AutoCirculation(2, nominal=nominal)
