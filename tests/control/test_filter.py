r"""ccbf_manip.control.filter: the CBF-QP / CCBF-QP filter (paper eq. 1, eq. 2, Theorem 1, KKT eq. 10).

Conventions checked here (controller docstring): N = ∇D/‖∇D‖, T = ΩN, circulation row
T̂ᵀμ ≥ β(D) with T̂ = T/‖T‖ (= T for even n), box |μ_i| ≤ r_i, and
u = u_d + N λ_N + T̂ λ_T − λ_box (proxsuite's sign: λ_box > 0 when the upper bound is active).
"""

from __future__ import annotations

import numpy as np
import pytest

from ccbf_manip import CCBFController, DistanceField, LinearAlpha, LinearBeta
from ccbf_manip.control.filter import GRADIENT_REFERENCE as G
from ccbf_manip.scene import Box, Scene, Sphere

FEAS = 1e-6  # solver tolerance on constraint satisfaction


def _rows(ctrl: CCBFController, info):
    """(N, T̂) as used by the QP."""
    T = info.T
    nt = np.linalg.norm(T)
    That = T / nt if (ctrl.normalize_tangent and nt > 0) else T
    return info.N, That


def _samples(robot, sample_free, rng, count):
    for _ in range(count):
        q, field = sample_free(robot, rng, min_clearance=0.005)
        yield q, field


@pytest.mark.parametrize("name,count", [("panda", 12), ("planar_4dof", 25), ("point_2d", 25)])
def test_solution_satisfies_every_constraint(get_robot, sample_free, name, count):
    robot = get_robot(name)
    rng = np.random.default_rng(42)
    active = {"barrier": 0, "circulation": 0, "box": 0}
    n_solved = 0
    for q, field in _samples(robot, sample_free, rng, count):
        # a wide circulation band (zero of β at D = 0.15) so that the draw activates every row type
        ctrl = CCBFController(field, beta=LinearBeta(0.6, 4.0))
        r = ctrl.box
        for _ in range(8):
            ud = rng.normal(size=robot.nv) * rng.choice([0.1, 1.0, 5.0])
            u, info = ctrl.filter(q, ud)
            assert info.status == "ok", info.message
            N, That = _rows(ctrl, info)
            assert N @ u >= info.bound - FEAS
            assert That @ u >= info.beta - FEAS
            assert np.all(np.abs(u) <= r + FEAS)
            assert abs(N @ That) < 1e-12  # T ⟂ N (Ω skew-symmetric)
            n_solved += 1
            for k in active:
                active[k] += info.active[k]
    assert n_solved == 8 * count
    # the draw exercised every constraint type
    assert all(v > 0 for v in active.values()), active


@pytest.mark.parametrize("name", ["panda", "planar_4dof", "point_2d"])
def test_inactive_constraints_return_nominal(get_robot, sample_free, name):
    robot = get_robot(name)
    rng = np.random.default_rng(5)
    checked = 0
    for q, field in _samples(robot, sample_free, rng, 10):
        ctrl = CCBFController(field)
        ev = field(q)
        N = ev.gradient / np.linalg.norm(ev.gradient)
        T = ctrl.omega @ N
        That = T / np.linalg.norm(T)
        alpha, beta = ctrl.alpha(ev.D), ctrl.beta(ev.D)
        for _ in range(20):
            ud = rng.normal(size=robot.nv) * 0.3
            slack = min(N @ ud - alpha, That @ ud - beta, float(np.min(ctrl.box - np.abs(ud))))
            if slack < 1e-3:
                continue
            u, info = ctrl.filter(q, ud)
            np.testing.assert_allclose(u, ud, rtol=0, atol=1e-8)
            assert not any(info.active.values())
            assert info.lambda_N == pytest.approx(0, abs=1e-8) and info.lambda_T == pytest.approx(0, abs=1e-8)
            checked += 1
    assert checked >= 5


def test_far_from_obstacles_returns_nominal(get_robot):
    robot = get_robot("point_2d")
    field = DistanceField(robot, Scene([Sphere("ball", 0.2, pose=[3.0, 0.0, 0.0])]), joint_limits=False)
    ctrl = CCBFController(field)
    u_d = np.array([0.3, -0.4])
    u, info = ctrl.filter(np.zeros(2), u_d)
    assert info.beta < 0 and info.alpha < 0
    np.testing.assert_allclose(u, u_d, rtol=0, atol=1e-8)


@pytest.mark.parametrize("name", ["panda", "planar_4dof", "point_2d"])
def test_feasibility_witness_is_strictly_feasible(get_robot, sample_free, name):
    """Theorem 1: μ_f = K·T with β(0) < K < r satisfies every row strictly."""
    robot = get_robot(name)
    rng = np.random.default_rng(9)
    checked = 0
    for q, field in _samples(robot, sample_free, rng, 10):
        ev = field(q)
        if ev.D <= 0:  # clearance > 0 does not imply D > 0 (margin δ); Theorem 1 needs q ∉ C
            continue
        checked += 1
        ctrl = CCBFController(field)
        mu = ctrl.feasibility_witness(q)
        N = ev.gradient / np.linalg.norm(ev.gradient)
        T = ctrl.omega @ N
        That = T / np.linalg.norm(T)
        K = np.linalg.norm(mu)
        assert ctrl.beta(0.0) < K < ctrl.radius
        assert N @ mu - ctrl.alpha(ev.D) > 1e-9
        assert That @ mu - ctrl.beta(ev.D) > 1e-9
        assert np.all(ctrl.box - np.abs(mu) > 1e-9)
        # an explicit K is used as given
        np.testing.assert_allclose(np.linalg.norm(ctrl.feasibility_witness(q, K=0.7)), 0.7)
    assert checked >= 5


@pytest.mark.parametrize("name", ["panda", "planar_4dof", "point_2d"])
def test_kkt_conditions(get_robot, sample_free, name):
    """u = u_d + N λ_N + T̂ λ_T − λ_box with λ ≥ 0 and complementarity (paper eq. 10)."""
    robot = get_robot(name)
    rng = np.random.default_rng(17)
    for q, field in _samples(robot, sample_free, rng, 8):
        ctrl = CCBFController(field)
        for _ in range(6):
            ud = rng.normal(size=robot.nv) * rng.choice([0.2, 2.0])
            u, info = ctrl.filter(q, ud)
            assert info.status == "ok"
            N, That = _rows(ctrl, info)
            lam_box = info.lambda_box
            recon = info.nominal_scale * ud + N * info.lambda_N + That * info.lambda_T - lam_box  # QP target s·u_d
            np.testing.assert_allclose(u, recon, rtol=0, atol=1e-6)
            assert info.lambda_N >= 0 and info.lambda_T >= 0
            assert info.lambda_N * (N @ u - info.bound) == pytest.approx(0, abs=1e-6)
            assert info.lambda_T * (That @ u - info.beta) == pytest.approx(0, abs=1e-6)
            # box duals: only on active bounds, with the side's sign
            up = u >= ctrl.box - 1e-6
            lo = u <= -ctrl.box + 1e-6
            assert np.all(lam_box[~(up | lo)] == pytest.approx(0, abs=1e-6))
            assert np.all(lam_box[up] >= -1e-8) and np.all(lam_box[lo] <= 1e-8)


@pytest.mark.parametrize("name", ["panda", "planar_4dof", "point_2d"])
def test_cbf_only_matches_analytic_solution(get_robot, sample_free, name):
    """Without box and circulation: u = u_d + N·max(0, −Nᵀu_d + α(D)) (paper §III)."""
    robot = get_robot(name)
    rng = np.random.default_rng(23)
    n_active = 0
    for q, field in _samples(robot, sample_free, rng, 6):
        ctrl = CCBFController(field, circulation=False, velocity_limit=None)
        assert ctrl.box is None
        for _ in range(8):
            ud = rng.normal(size=robot.nv) * rng.choice([0.1, 1.0, 10.0])
            u, info = ctrl.filter(q, ud)
            N = info.N
            ud = info.nominal_scale * ud  # the QP's target: the nominal scaled near contact
            lam = max(0.0, -(N @ ud) + info.bound)
            np.testing.assert_allclose(u, ud + N * lam, rtol=0, atol=1e-7 * max(1.0, np.abs(ud).max()))
            assert info.lambda_N == pytest.approx(lam, abs=1e-6 * max(1.0, lam))
            assert info.lambda_T == 0.0 and not info.active["circulation"]
            n_active += lam > 0
    assert n_active > 0


def test_bad_arguments(get_robot):
    robot = get_robot("point_2d")
    field = DistanceField(robot, Scene([Sphere("ball", 0.2, pose=[1.0, 0.0, 0.0])]))
    ctrl = CCBFController(field)
    with pytest.raises(ValueError, match="u_nominal"):
        ctrl.filter(np.zeros(2), np.zeros(3))
    with pytest.raises(ValueError, match="u_nominal"):
        ctrl.filter(np.zeros(2), [np.nan, 0.0])
    with pytest.raises(ValueError, match=r"\bq\b"):
        ctrl.filter(np.array([np.inf, 0.0]), np.zeros(2))
    with pytest.raises(ValueError):
        CCBFController(field, omega=np.eye(2))  # not skew-symmetric
    with pytest.raises(ValueError, match="velocity_limit"):
        CCBFController(field, velocity_limit=-1.0)


def test_odd_dimension_panda(get_robot, sample_free):
    """n = 7: Ω has a 1-D kernel (§IV-C); the filter still works and T̂ ⟂ N."""
    robot = get_robot("panda")
    assert robot.nv == 7
    rng = np.random.default_rng(31)
    statuses = set()
    for q, field in _samples(robot, sample_free, rng, 6):
        ctrl = CCBFController(field)
        assert np.linalg.matrix_rank(ctrl.omega) == 6
        np.testing.assert_allclose(ctrl.omega, -ctrl.omega.T)
        u, info = ctrl.filter(q, rng.normal(size=7))
        statuses.add(info.status)
        assert info.ok
        assert abs(info.N @ info.T) < 1e-12
        assert 0 < np.linalg.norm(info.T) <= 1 + 1e-12
        if info.status == "ok":
            _, That = _rows(ctrl, info)
            assert That @ u >= info.beta - FEAS
    assert "ok" in statuses


def test_circulation_moves_along_tangent_at_equilibrium(get_robot):
    """Where the CBF-QP has a spurious equilibrium (u_d ∥ −N), the CCBF-QP moves along T."""
    robot = get_robot("point_2d")
    wall = Box("wall", size=(0.4, 1.6, 0.2), pose=[0, 0, 0], rounding=0.05)
    field = DistanceField(robot, Scene([wall]), joint_limits=False)
    q = np.array([-0.25, 0.0])  # 4 cm from the wall face: β(D) ≈ 0.44
    ud = np.array([1.0, 0.0])  # straight into the wall
    cbf = CCBFController(field, circulation=False)
    ccbf = CCBFController(field, beta=LinearBeta(0.6, 4.0))
    u_cbf, _ = cbf.filter(q, ud)
    u_ccbf, i_ccbf = ccbf.filter(q, ud)
    assert abs(u_cbf[1]) < 1e-6  # pushed back along N only
    assert i_ccbf.beta > 0.3
    assert i_ccbf.active["circulation"] and abs(u_ccbf[1]) >= i_ccbf.beta - FEAS
    assert i_ccbf.T @ u_ccbf >= i_ccbf.beta - FEAS


def test_warm_start_reuses_solver(get_robot, sample_free):
    robot = get_robot("planar_4dof")
    q, field = sample_free(robot, np.random.default_rng(2))
    ctrl = CCBFController(field)
    qp = ctrl.solver
    ud = np.array([0.5, -0.5, 0.5, -0.5])
    u1, _ = ctrl.filter(q, ud)
    u2, _ = ctrl.filter(q, ud)
    assert ctrl.solver is qp
    np.testing.assert_allclose(u1, u2, atol=1e-9)
    # a fresh controller gives the same answer
    u3, _ = CCBFController(field).filter(q, ud)
    np.testing.assert_allclose(u1, u3, atol=1e-7)


def test_beta_is_evaluated_at_zero_in_penetration(get_robot):
    """β is defined on R+: with D < 0 the circulation row uses β(0) < r, so the QP stays
    feasible (status in_collision: a verified QP command, not a fallback) and D is pushed up (Nᵀu ≥ α(D) > 0)."""
    robot = get_robot("point_2d")
    scene = Scene([Box("wall", size=(0.4, 1.6, 1.0), pose=[0.0, 0.0, 0.0], rounding=0.05)])
    field = DistanceField(robot, scene, joint_limits=False, smoothing=0.01)
    beta = LinearBeta(0.8, 5.0)
    ctrl = CCBFController(field, velocity_limit=1.0, beta=beta, alpha=LinearAlpha(0.5, recovery=0.2))
    q = np.array([-0.1, 0.3])  # 10 cm inside the wall's face
    u, info = ctrl.filter(q, np.array([1.0, 0.0]))
    assert info.D < 0
    assert info.status == "in_collision" and info.ok, info.message
    assert info.beta == pytest.approx(beta(0.0))
    assert beta(info.D) > ctrl.radius  # the literal β(D) would exceed the box radius
    assert info.N @ u >= info.alpha - 1e-6 and info.alpha > 0


def test_reset_cold_starts_and_runs_do_not_depend_on_history(get_robot, sample_free):
    """reset() (the public cold start): the same inputs after reset give the fresh controller's numbers."""
    robot = get_robot("planar_4dof")
    rng = np.random.default_rng(3)
    q, field = sample_free(robot, rng)
    uds = [rng.normal(size=4) for _ in range(5)]
    fresh = CCBFController(field)
    first = [fresh.filter(q, ud)[0] for ud in uds]
    used = CCBFController(field)
    for _ in range(20):  # some history (another preconditioner from another first QP)
        used.filter(q, rng.normal(size=4) * 3)
    used.reset()
    again = [used.filter(q, ud)[0] for ud in uds]
    for a, b in zip(first, again, strict=True):
        np.testing.assert_array_equal(a, b)


def test_filter_info_is_frozen_and_typed(get_robot):
    import dataclasses

    from ccbf_manip import FilterInfo, Status

    robot = get_robot("point_2d")
    field = DistanceField(robot, Scene([Sphere("ball", 0.2, pose=[0.6, 0.0, 0.0])]), joint_limits=False)
    _, info = CCBFController(field).filter(np.zeros(2), np.array([1.0, 0.0]))
    assert isinstance(info, FilterInfo) and isinstance(info.status, Status)
    assert info.status is Status.OK and info.status == "ok" and info.ok
    assert set(info.active) == {"barrier", "circulation", "box", "user", "limits", "guard"}
    assert dict(info.policy) == {}  # a fixed Ω has no state
    with pytest.raises(dataclasses.FrozenInstanceError):
        info.status = Status.FALLBACK  # type: ignore[misc]


class _FlipPolicy:
    """−Ω after ``flip_after`` calls; counts calls and resets (a CirculationPolicy)."""

    def __init__(self, omega, flip_after):
        self.W = omega
        self.flip_after = flip_after
        self.calls = 0
        self.resets = 0

    def reset(self):
        self.calls = 0
        self.resets += 1

    def omega(self, q, evaluation, u_nominal, *, beta):
        assert evaluation.gradient.shape == q.shape and np.isfinite(beta)
        self.calls += 1
        return self.W if self.calls <= self.flip_after else -self.W

    @property
    def state(self):
        return {"calls": self.calls, "flipped": self.calls > self.flip_after}


def test_circulation_policy_hook(get_robot):
    """A policy picks Ω per step; its state shows in FilterInfo.policy; reset() resets it."""
    from ccbf_manip import CirculationPolicy, FixedOmega, default_omega

    robot = get_robot("point_2d")
    wall = Box("wall", size=(0.4, 1.6, 0.2), pose=[0, 0, 0], rounding=0.05)
    field = DistanceField(robot, Scene([wall]), joint_limits=False)
    q, ud = np.array([-0.25, 0.05]), np.array([1.0, 0.0])
    W = default_omega(2)
    policy = _FlipPolicy(W, flip_after=1)
    assert isinstance(policy, CirculationPolicy)
    beta = LinearBeta(0.6, 4.0)
    ctrl = CCBFController(field, omega=policy, beta=beta)
    u1, i1 = ctrl.filter(q, ud)
    u2, i2 = ctrl.filter(q, ud)
    assert i1.policy == {"calls": 1, "flipped": False} and i2.policy == {"calls": 2, "flipped": True}
    # the same numbers as fixed Ω and fixed −Ω
    for sign, (u, info) in ((1.0, (u1, i1)), (-1.0, (u2, i2))):
        u_ref, i_ref = CCBFController(field, omega=FixedOmega(sign * W), beta=beta).filter(q, ud)
        np.testing.assert_allclose(u, u_ref, atol=1e-9)
        np.testing.assert_allclose(info.T, i_ref.T, atol=1e-15)
    assert i1.active["circulation"] and u1[1] * u2[1] < 0  # circulates the other way round
    np.testing.assert_array_equal(ctrl.omega, -W)  # the Ω of the last step
    ctrl.reset()
    assert policy.resets == 1 and policy.calls == 0


def test_policy_trouble_is_a_fallback(get_robot):
    robot = get_robot("point_2d")
    field = DistanceField(robot, Scene([Sphere("ball", 0.2, pose=[0.5, 0.0, 0.0])]), joint_limits=False)
    policy = _FlipPolicy(np.eye(2), flip_after=0)  # not skew: fine, it raises below first

    def boom(*a, **k):
        raise RuntimeError("policy exploded")

    policy.omega = boom
    ctrl = CCBFController(field, omega=policy)
    u, info = ctrl.filter(np.zeros(2), np.array([1.0, 0.0]))
    assert info.status == "fallback" and "policy exploded" in info.message and np.all(np.isfinite(u))


def test_omega_option_forms(get_robot):
    from ccbf_manip import FixedOmega, default_omega

    robot = get_robot("planar_4dof")
    field = DistanceField(robot, Scene([Sphere("ball", 0.2, pose=[1.5, 1.3, 0.0])]))
    W = default_omega(4)
    for option in (None, W, W.tolist(), FixedOmega(W)):
        ctrl = CCBFController(field, omega=option)
        assert isinstance(ctrl.policy, FixedOmega)
        np.testing.assert_array_equal(ctrl.omega, W)
    with pytest.raises(ValueError, match=r"omega has shape \(2, 2\), expected \(4, 4\)"):
        CCBFController(field, omega=FixedOmega(default_omega(2)))
    ctrl = CCBFController(field)
    ctrl.omega = -W  # assignment keeps working: a new fixed Ω
    np.testing.assert_array_equal(ctrl.policy.matrix, -W)
    with pytest.raises(ValueError, match="skew"):
        ctrl.omega = np.eye(4)


def test_start_in_contact_reports_in_collision_until_clear(get_robot):
    """Starting in penetration (a robot powered on touching the table): every step says
    ``in_collision`` while D < 0 and ``ok`` once clear, never ``ok`` below D = 0."""
    from ccbf_manip import simulate
    from ccbf_manip.nominal import GoalPotential

    robot = get_robot("point_2d")
    scene = Scene([Box("wall", size=(0.4, 1.6, 1.0), pose=[0.0, 0.0, 0.0])])
    field = DistanceField(robot, scene, joint_limits=False)
    ctrl = CCBFController(field, velocity_limit=1.0, alpha=LinearAlpha(0.5, recovery=0.2))
    goal = np.array([-0.6, 0.3])
    tr = simulate(ctrl, GoalPotential(goal, robot=robot), np.array([-0.15, 0.3]), dt=0.01, duration=3.0)
    for D, status in zip(tr.D, tr.filter_status, strict=False):  # m = 1, δ = 0: D < 0 is contact
        assert (status == "in_collision") == (D < 0), (D, status)
    assert tr.filter_status[0] == "in_collision" and tr.D[-1] > 0


def test_readme_quick_start_loop_does_not_report_ok_in_penetration(get_robot):
    """The README's Quick start: "lean forward" for 2 s; D never drops below 0 while ``ok``."""
    robot = get_robot("panda")
    scene = Scene([Sphere("ball", 0.08, pose=[0.45, 0.25, 0.45]), Box("table", (0.6, 1.0, 0.04), pose=[0.6, 0.0, 0.1])])
    field = DistanceField(robot, scene, self_collision=True, smoothing=0.01)
    ctrl = CCBFController(field, velocity_limit=1.0)
    q = robot.q0.copy()
    for _ in range(200):
        u_des = np.zeros(robot.nv)
        u_des[1] = 0.6
        u, info = ctrl.filter(q, u_des)
        assert info.D >= 0 or info.status != "ok"
        q = robot.integrate(q, u * 0.01)
    assert field.evaluate(q).min_distance > 0


@pytest.mark.parametrize("name", ["panda", "planar_4dof"])
def test_gradient_barrier_rate_bounds_the_rate_of_D(get_robot, sample_free, name):
    """Default barrier_rate="gradient": Ḋ = ∇Dᵀu ≥ g_ref·α(D) where ‖∇D‖ < g_ref (not ‖∇D‖α(D));
    ``"normalized"`` keeps the paper's Nᵀu ≥ α(D). Both solve the same QP otherwise."""
    robot = get_robot(name)
    rng = np.random.default_rng(5)
    small = 0
    for q, field in _samples(robot, sample_free, rng, 10):
        # the rows alone: the nominal, straight at the obstacle, must not be slowed near contact
        fast = CCBFController(field, circulation=False, velocity_limit=None, approach_speed=None)
        paper = CCBFController(
            field, circulation=False, velocity_limit=None, barrier_rate="normalized", approach_speed=None
        )
        grad = field.evaluate(q, full_jacobian=False).gradient
        g = float(np.linalg.norm(grad))
        D = field.evaluate(q, full_jacobian=False).D
        ud = -(1.0 + 2.0 * abs(fast.alpha(D)) * G / min(g, G)) * grad / g  # straight at the obstacle, fast
        u, info = fast.filter(q, ud)
        u_p, info_p = paper.filter(q, ud)
        np.testing.assert_allclose(info.evaluation.gradient, grad, rtol=0, atol=1e-12)
        assert info.status == info_p.status == "ok" and info.D > 0
        assert info_p.bound == info_p.alpha
        if g < G:
            small += 1
            assert info.bound == pytest.approx(info.alpha * G / g)
            assert grad @ u == pytest.approx(G * info.alpha, abs=1e-6)  # the rate of D is g_ref·α(D), active
            assert grad @ u_p == pytest.approx(g * info.alpha, abs=1e-6)  # ‖∇D‖ times slower
        else:
            np.testing.assert_allclose(u, u_p, atol=1e-9)
    assert small > 0


def test_bad_barrier_rate_is_named(get_robot):
    field = DistanceField(get_robot("point_2d"), Scene([Sphere("s", 0.2, pose=[1.0, 0.0, 0.0])]))
    with pytest.raises(ValueError, match="barrier_rate must be one of .*'gradient'.*'normalized'.*'fast'"):
        CCBFController(field, barrier_rate="fast")
