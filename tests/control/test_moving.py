r"""The filter with moving obstacles: the time-varying barrier row
∇Dᵀu + ∂D/∂t ≥ ‖∇D‖·α(D) (normalised: Nᵀu ≥ α(D) − ∂D/∂t/‖∇D‖), the ``overwhelmed``
status and its command, ``circulation_dropped``, and static scenes unchanged.

A point robot (``point_2d``: q = (x, y), a small sphere, box |u_i| ≤ 1) and a ball make
∇D, ∂D/∂t and the box maximiser easy to check by hand.
"""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest

from ccbf_manip import CCBFController, DistanceField, LinearBeta, Status
from ccbf_manip.scene import Scene, Sphere

TOL = 1e-6


def _setup(get_robot, centre, *, circulation=False, obstacle_velocity=True):
    robot = get_robot("point_2d")
    scene = Scene([Sphere("ball", 0.3, pose=centre)])
    field = DistanceField(robot, scene, joint_limits=False)
    # β = 0.5 − 10 D explicitly: the default β would fit its band to D(q0) = 1 cm (gains.default_beta)
    ctrl = CCBFController(
        field, velocity_limit=1.0, circulation=circulation, obstacle_velocity=obstacle_velocity, beta=LinearBeta()
    )
    return ctrl, scene


def _towards_origin(centre, speed):
    c = np.asarray(centre, float)
    return -speed * c / np.linalg.norm(c)


def _rate(info, u):
    """Ḋ = ∇Dᵀu + ∂D/∂t and the bound ‖∇D‖·α(D) of the time-varying CBF condition."""
    ev = info.evaluation
    g = ev.gradient
    return float(g @ u) + ev.dD_dt, float(np.linalg.norm(g)) * info.alpha


@pytest.mark.parametrize("circulation", [False, True])
def test_time_varying_barrier_row_holds_for_the_qp_solution(get_robot, circulation):
    centre = [0.5, 0.1, 0.0]
    ctrl, scene = _setup(get_robot, centre, circulation=circulation)
    quasi, _ = _setup(get_robot, centre, circulation=circulation, obstacle_velocity=False)
    quasi.field.scene.set_velocity("ball", _towards_origin(centre, 0.6))
    scene.set_velocity("ball", _towards_origin(centre, 0.6))
    q, ud = np.zeros(2), np.zeros(2)
    u, info = ctrl.filter(q, ud)
    assert info.status == "ok"
    assert info.evaluation.dD_dt < -0.5  # approaching
    rate, bound = _rate(info, u)
    assert rate >= bound - TOL
    assert info.active["barrier"]
    # the quasi-static filter stands still (u = 0 satisfies Nᵀu ≥ α(D) < 0) and breaks it
    u0, info0 = quasi.filter(q, ud)
    assert info0.status == "ok" and not info0.active["barrier"]
    rate0, bound0 = _rate(info0, u0)
    assert rate0 < bound0 - 0.1


def test_overwhelmed_returns_the_box_maximiser_of_Ddot(get_robot):
    centre = [0.5, 0.2, 0.0]
    ctrl, scene = _setup(get_robot, centre)
    scene.set_velocity("ball", _towards_origin(centre, 5.0))  # 5 m/s against a box of 1 rad/s per axis
    u, info = ctrl.filter(np.zeros(2), np.array([0.3, -0.2]))
    assert info.status == Status.OVERWHELMED and info.status == "overwhelmed" and not info.ok
    g = info.evaluation.gradient
    np.testing.assert_array_equal(u, np.sign(g))  # r ⊙ sign(∇D), r = 1
    # no point of the box does better: Ḋ is linear in μ, so the vertices suffice
    best = max(float(g @ np.array(v)) for v in itertools.product((-1.0, 1.0), repeat=2))
    assert float(g @ u) == pytest.approx(best, abs=1e-12)
    rate, bound = _rate(info, u)
    assert rate < bound  # the condition cannot be met: that is what the status says
    assert "obstacle too fast" in info.message
    # absurd speeds never raise either
    scene.set_velocity("ball", _towards_origin(centre, 1e6))
    u, info = ctrl.filter(np.zeros(2), np.zeros(2))
    assert info.status == "overwhelmed" and np.all(np.isfinite(u))


def test_absorbable_speed_bound_separates_ok_from_overwhelmed(get_robot):
    """The docstring's bound: the barrier row is feasible iff −∂D/∂t ≤ Σ r_i|∂D/∂q_i| + ‖∇D‖|α(D)|."""
    centre = [0.5, 0.2, 0.0]
    ctrl, scene = _setup(get_robot, centre)
    ev = ctrl.field.evaluate(np.zeros(2))
    g = ev.gradient
    absorbable = float(np.abs(g).sum()) + float(np.linalg.norm(g)) * abs(float(ctrl.alpha(ev.D)))
    scene.set_velocity("ball", [0.0, 0.0, 0.0])
    unit = ctrl.field.evaluate(np.zeros(2))
    scene.set_velocity("ball", _towards_origin(centre, 1.0))
    per_speed = -ctrl.field.evaluate(np.zeros(2)).dD_dt  # −∂D/∂t per m/s of ball speed
    assert unit.dD_dt == 0.0
    for factor, status in ((0.97, "ok"), (1.03, "overwhelmed")):
        scene.set_velocity("ball", _towards_origin(centre, factor * absorbable / per_speed))
        _, info = ctrl.filter(np.zeros(2), np.zeros(2))
        assert info.status == status


def test_circulation_dropped_when_both_rows_do_not_fit_the_box(get_robot):
    # N ≈ −(1, 1)/√2: the barrier row near its box capacity √2 leaves only μ ≈ (−1, −1), where
    # T̂ᵀμ ≈ 0 < β(D): the CCBF-QP is infeasible, the CBF-QP is not
    robot = get_robot("point_2d")
    radius = robot.collision_model.geometryObjects[0].geometry.radius
    centre = (0.3 + radius + 0.01) * np.array([1.0, 1.0, 0.0]) / math.sqrt(2.0)  # D = 1 cm: β(D) = 0.4
    ctrl, scene = _setup(get_robot, centre, circulation=True)
    D = ctrl.field.evaluate(np.zeros(2)).D
    assert D == pytest.approx(0.01, abs=1e-6)
    scene.set_velocity("ball", _towards_origin(centre, 1.3 + 0.5 * D))  # b_N = 1.3 < √2
    u, info = ctrl.filter(np.zeros(2), np.zeros(2))
    assert info.status == "circulation_dropped" and info.ok
    rate, bound = _rate(info, u)
    assert rate >= bound - TOL
    assert np.all(np.abs(u) <= 1.0 + TOL)
    assert float(info.T @ u) / float(np.linalg.norm(info.T)) < info.beta  # the dropped row


def test_zero_velocity_gives_identical_commands(get_robot):
    robot = get_robot("panda")
    rng = np.random.default_rng(11)
    centre = [0.45, 0.1, 0.45]

    def make(**kw):
        scene = Scene([Sphere("ball", 0.1, pose=centre)])
        field = DistanceField(robot, scene, self_collision=True)
        return CCBFController(field, **kw), scene

    plain, _ = make()
    zero_set, scene = make()
    scene.set_pose("ball", centre, velocity=np.zeros(6))
    scene.set_velocity("ball", [0.0, 0.0, 0.0])
    quasi, _ = make(obstacle_velocity=False)
    cbf, _ = make(circulation=False)
    cbf_zero, scene2 = make(circulation=False)
    scene2.set_velocity("ball", [0.0, 0.0, 0.0])
    for _ in range(15):
        q = np.clip(robot.q0 + rng.normal(0.0, 0.3, robot.nv), robot.lower, robot.upper)
        ud = rng.normal(0.0, 0.5, robot.nv)
        u, info = plain.filter(q, ud)
        assert info.evaluation.dD_dt == 0.0
        for other in (zero_set, quasi):
            u2, info2 = other.filter(q, ud)
            np.testing.assert_array_equal(u2, u)
            assert info2.status == info.status
        np.testing.assert_array_equal(cbf_zero.filter(q, ud)[0], cbf.filter(q, ud)[0])


def test_quasi_static_option_ignores_the_velocity(get_robot):
    centre = [0.5, 0.2, 0.0]
    quasi, scene = _setup(get_robot, centre, obstacle_velocity=False)
    static, _ = _setup(get_robot, centre, obstacle_velocity=False)
    scene.set_velocity("ball", _towards_origin(centre, 5.0))
    ud = np.array([0.3, -0.2])
    u, info = quasi.filter(np.zeros(2), ud)
    assert info.status == "ok" and info.evaluation.dD_dt < 0
    np.testing.assert_array_equal(u, static.filter(np.zeros(2), ud)[0])
    assert math.isfinite(info.D)
