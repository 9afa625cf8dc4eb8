"""Paper §V-A (4-DoF planar arm): the CBF-QP stalls below the circle, the CCBF-QP reaches."""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin
import pytest

from ccbf_manip.omega import check_omega, paper_arm_omega
from ccbf_manip.scenarios import planar_arm


@pytest.fixture(scope="module")
def sc():
    return planar_arm.scenario()


@pytest.fixture(scope="module")
def cbf_run(sc):
    return sc.run(circulation=False)


@pytest.fixture(scope="module")
def ccbf_run(sc):
    return sc.run(circulation=True)


def test_parameters_are_the_papers(sc):
    f = sc.field
    assert f.m == 12 and f.squared and f.h == 0.04 and f.margin == 0.15
    ev = f(sc.q0)
    vals = dict(zip(ev.labels, ev.values))
    # joint-limit terms 0.02 (q - q_min) with q in degrees: 0.02 * 360 and 0.02 * 120 at q = 0
    assert vals["joint1 lower"] == pytest.approx(0.02 * 360) and vals["joint3 upper"] == pytest.approx(0.02 * 120)
    # squared link-circle distance: link 1 lies on [0, 0.7] x {0}, its nearest point to the circle
    # centre (1.5, 1.3) is its far top corner (0.7, 0.075)
    d1 = math.hypot(1.5 - 0.7, 1.3 - 0.075) - 0.5
    assert vals["link1_0 | circle"] == pytest.approx(d1 * d1, abs=1e-5)  # Coal GJK tolerance 1e-6 m
    assert sc.ccbf.alpha(1.0) == pytest.approx(-0.5) and sc.ccbf.beta(0.0) == pytest.approx(0.6)
    assert sc.ccbf.beta(1.0) == pytest.approx(0.6 - 2.25)
    np.testing.assert_allclose(sc.ccbf.box, 1.0)
    assert sc.nominal.potential(np.zeros(4)) == pytest.approx(0.4 * (math.pi / 2) ** 1.5)
    np.testing.assert_allclose(sc.ccbf.omega, -paper_arm_omega())  # the convergent reading (docs/paper.md)
    check_omega(sc.ccbf.omega, 4)


def test_joint_positions_match_pinocchio(sc):
    rng = np.random.default_rng(0)
    model, data = sc.robot.model, sc.robot.model.createData()
    for _ in range(5):
        q = rng.uniform(-2.0, 2.0, 4)
        pin.framesForwardKinematics(model, data, q)
        tip = data.oMf[model.getFrameId("tip")].translation
        np.testing.assert_allclose(planar_arm.joint_positions(q)[-1], tip[:2], atol=1e-12)


def test_cbf_converges_to_a_spurious_equilibrium_below_the_circle(cbf_run):
    tr = cbf_run
    assert tr.status == "stuck"
    assert tr.final_error > 0.1
    assert tr.D.min() > 0
    assert "circle" in tr.closest[-1]  # held by the obstacle, not by a joint limit
    pts = planar_arm.joint_positions(tr.q[-1])
    cx, cy = planar_arm.CIRCLE_CENTER
    assert np.all(pts[:, 1] < cy - planar_arm.CIRCLE_RADIUS)  # the whole arm is below the circle


def test_ccbf_reaches_the_vertical_goal_safely(ccbf_run):
    tr = ccbf_run
    assert tr.status == "reached"
    assert tr.final_error < 0.01
    assert tr.D.min() > 0
    assert tr.min_distance.min() > 0
    assert tr.time_to_goal < 30.0
    assert set(tr.filter_status) <= {"ok"}


def test_printed_omega_circulates_without_converging():
    """The sign-convention finding of docs/paper.md: with N = ∇D/‖∇D‖, T = ΩN and the Ω as
    printed, the arm stays safe but keeps cycling and never reaches the goal."""
    tr = planar_arm.scenario(omega="printed").run(circulation=True, duration=40.0)
    assert tr.status == "timeout"
    assert tr.D.min() > 0
    late = tr.t > 20.0
    err = np.linalg.norm(tr.q[late] - planar_arm.Q_GOAL, axis=1)
    assert err.min() > 1.0  # never near the goal in the second half
    assert np.ptp(tr.D[late]) > 0.05  # still moving: a limit cycle, not an equilibrium
