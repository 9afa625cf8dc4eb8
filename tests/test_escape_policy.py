"""omega="auto": the AutoCirculation circulation policy (ccbf_manip.control.policies), issue 12."""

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


def sc_potential():
    return planar_arm.scenario(omega="printed").nominal.potential
