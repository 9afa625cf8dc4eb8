"""Hardening: trouble inside a control loop gives a safe command and a status.

``CCBFController.filter`` never raises on numerical trouble; these tests provoke each kind
of trouble and check the documented fallback (controller module docstring):

* ``"fallback"`` — solver failure / non-convergence / infeasible QP / a user callback
  failing: μ = max(α(D), 0)·N scaled into the box (zero when D ≥ 0), or zero velocity if
  N or α(D) cannot be computed;
* ``"degenerate_gradient"`` — ∇D = 0: u_d clipped into the box if D > 0, else zero;
* ``"tangent_degenerate"`` — odd n, N in the kernel of Ω: solved without the T row.

No NaN ever leaves ``filter`` (u, N and T are always finite). Also: starting in
penetration, D rises to > 0 and stays there; penetrating Coal pairs keep normals pointing
out of the obstacle; a short soak run has bounded memory growth.
"""

from __future__ import annotations

import re
import time

import numpy as np
import pinocchio as pin
import pytest
from strategies import load_urdf_text, point_robot_urdf

import ccbf_manip as cm
from ccbf_manip.omega import omega_kernel, random_omega

pytestmark = pytest.mark.filterwarnings("ignore::DeprecationWarning")


def assert_finite(u, info):
    assert np.all(np.isfinite(u)), (u, info.status, info.message)
    assert np.all(np.isfinite(info.N)) and np.all(np.isfinite(info.T)), info
    assert info.status in ("ok", "in_collision", "tangent_degenerate", "degenerate_gradient", "fallback")


@pytest.fixture(scope="module")
def point():
    return cm.load_robot("point_2d")


@pytest.fixture(scope="module")
def arm():
    return cm.load_robot("planar_4dof")


@pytest.fixture(scope="module")
def ball_field(point):
    return cm.DistanceField(point, cm.Scene([cm.Sphere("ball", 0.5, pose=[1.0, 0.0, 0.0])]))


@pytest.fixture(scope="module")
def point3():
    return load_urdf_text(point_robot_urdf(3))


def _barrier_fallback(info, box):
    u = max(info.alpha, 0.0) * info.N
    ratio = np.where(np.abs(u) > 0, box / np.maximum(np.abs(u), 1e-300), np.inf)
    return u * min(1.0, float(ratio.min()))


# ------------------------------------------------------------------ solver trouble
def test_infeasible_qp_cbf_returns_barrier_fallback(ball_field):
    # μ_x ≥ −0.01 (a legal static row, b ≤ 0) contradicts the barrier inside the ball:
    # N ≈ (−1, 0) and α(D) ≈ 0.055 require μ_x ≤ −0.055.
    c = cm.CCBFController(ball_field, circulation=False, constraints=(np.array([[1.0, 0.0]]), np.array([-0.01])))
    q = np.array([0.6, 0.0])
    t0 = time.perf_counter()
    u, info = c.filter(q, np.array([1.0, 0.3]))
    elapsed = time.perf_counter() - t0
    assert_finite(u, info)
    assert info.status == "fallback" and not info.ok
    assert "max(alpha(D), 0)·N" in info.message
    assert info.D < 0 and info.alpha > 0
    np.testing.assert_allclose(u, _barrier_fallback(info, c.box), atol=1e-12)
    assert info.N @ u >= info.alpha - 1e-9  # the barrier row alone holds
    assert elapsed < 0.5, f"an infeasible QP took {elapsed:.2f} s"  # bounded solver work


def test_infeasible_qp_ccbf_callable_constraints(ball_field):
    c = cm.CCBFController(ball_field, constraints=lambda q: (np.array([[1.0, 0.0]]), np.array([0.2])))
    for q in ([0.6, 0.05], [-0.8, 0.3], [1.0, 0.45]):
        u, info = c.filter(np.array(q), np.array([1.0, 0.0]))
        assert_finite(u, info)
        if info.status in ("ok", "in_collision"):  # feasible where the row is compatible
            assert u[0] >= 0.2 - 1e-6
        else:
            assert info.status == "fallback"
            np.testing.assert_allclose(u, _barrier_fallback(info, c.box), atol=1e-12)


def test_solver_not_converging_max_iter_1(ball_field):
    c = cm.CCBFController(ball_field, solver="proxsuite")  # an iterative solver stopped early
    c.solver.settings.max_iter = 1
    for q in ([-0.6, 0.1], [0.2, 0.45], [-3.0, 0.0], [0.7, 0.0]):
        u, info = c.filter(np.array(q), np.array([1.0, 0.0]))
        assert_finite(u, info)
        assert info.status == "fallback" and "did not converge" in info.message
        np.testing.assert_allclose(u, _barrier_fallback(info, c.box), atol=1e-12)
        if info.D >= 0:
            assert np.all(u == 0)
    # recovers once the solver is given its iterations back
    c.solver.settings.max_iter = 1000
    u, info = c.filter(np.array([-0.6, 0.1]), np.array([1.0, 0.0]))
    assert info.status in ("ok", "in_collision")  # a verified QP (q is in penetration)


class _BrokenQP:
    """A QP backend (QPSolver protocol) whose solve raises (e.g. a solver crash)."""

    name = "broken"

    def setup(self, n, n_in, box):
        self.resets = 0

    def reset(self):
        self.resets += 1

    def solve(self, g, C, lower):
        raise RuntimeError("solver exploded")


def test_solver_exception_is_a_fallback(ball_field):
    broken = _BrokenQP()
    c = cm.CCBFController(ball_field, solver=broken)
    u, info = c.filter(np.array([0.7, 0.1]), np.array([1.0, 0.0]))
    assert_finite(u, info)
    assert info.status == "fallback" and info.alpha > 0 and info.N @ u > 0
    assert broken.resets == 1  # a fallback cold-starts the backend


# ------------------------------------------------------------------ degenerate geometry
def test_zero_gradient_by_symmetry(point):
    # No obstacle, symmetric joint limits: at q = 0 the lower/upper terms cancel, ∇D = 0.
    c = cm.CCBFController(cm.DistanceField(point, None))
    u, info = c.filter(np.zeros(2), np.array([3.0, -0.5]))
    assert_finite(u, info)
    assert info.status == "degenerate_gradient" and info.D > 0
    np.testing.assert_allclose(u, [1.0, -0.5])  # u_d clipped into the box
    assert not info.ok


def test_zero_gradient_custom_term_in_penetration(point):
    flat = cm.CustomTerm(("flat",), lambda q: (np.array([-0.1]), np.zeros((1, 2))))
    c = cm.CCBFController(cm.DistanceField(point, None, joint_limits=False, terms=[flat]))
    u, info = c.filter(np.zeros(2), np.array([1.0, 0.0]))
    assert_finite(u, info)
    assert info.status == "degenerate_gradient" and info.D < 0 and np.all(u == 0)


def test_penetration_escaping_out_of_plane_is_degenerate(arm):
    # A planar arm whose link is deep inside a sphere: Coal's shortest separating direction
    # is +z (0.225 m, less than sideways), which no joint of the arm can move along, so
    # ∇D = 0 (q ∉ W). Handled explicitly (status, zero command, no NaN) — but the arm
    # stays inside (README, "Known limitations": ∇D = 0 outside the set W).
    field = cm.DistanceField(arm, cm.Scene([cm.Sphere("ball", 0.2, pose=[0.35, 0.0, 0.0])]))
    u, info = cm.CCBFController(field).filter(np.zeros(4), np.array([0.5, 0.0, 0.0, 0.0]))
    assert_finite(u, info)
    assert info.status == "degenerate_gradient" and info.D < 0 and np.all(u == 0)
    assert "outside W" in info.message


@pytest.mark.parametrize("omega_kind", ["default", "random"])
@pytest.mark.parametrize("normalize", [True, False])
def test_odd_n_normal_in_kernel(point3, omega_kind, normalize):
    omega = cm.default_omega(3) if omega_kind == "default" else random_omega(3, rng=7)
    k = omega_kernel(omega)
    term = cm.CustomTerm(("kernel plane",), lambda q: (np.array([k @ q + 0.05]), k[None, :]))
    field = cm.DistanceField(point3, None, joint_limits=False, terms=[term])
    # β(D) = 0.6 − 4 D > 0 at D ≈ 0.05: the circulation row is wanted but T = 0
    c = cm.CCBFController(field, omega=omega, normalize_tangent=normalize, beta=cm.LinearBeta(0.6, 4.0))
    u_d = np.array([0.3, 0.2, -1.0])
    u, info = c.filter(np.zeros(3), u_d)
    assert_finite(u, info)
    assert info.beta > 0 and np.linalg.norm(info.T) < 1e-9
    assert info.status == "tangent_degenerate" and "kernel" in info.message and info.ok
    assert info.N @ u >= info.alpha - 1e-7
    assert np.all(np.abs(u) <= c.box + 1e-7)


@pytest.mark.parametrize("eps", [1e-8, 1e-5])
def test_odd_n_nearly_in_kernel(point3, eps):
    g = np.array([eps, 0.0, 1.0])
    term = cm.CustomTerm(("p",), lambda q: (np.array([g @ q]), g[None, :]))
    field = cm.DistanceField(point3, None, joint_limits=False, terms=[term])
    for normalize in (True, False):
        c = cm.CCBFController(field, normalize_tangent=normalize)
        u, info = c.filter(np.zeros(3), np.array([0.3, 0.2, -1.0]))
        assert_finite(u, info)
        if normalize:  # T̂ = T/|T| is a unit vector: the QP stays feasible
            assert info.status in ("ok", "in_collision")
            That = info.T / np.linalg.norm(info.T)
            assert That @ u >= info.beta - 1e-6 and info.N @ u >= info.alpha - 1e-6
        else:  # the literal row Tᵀμ ≥ β needs |μ| ≥ β/|T|: infeasible in the box
            assert info.status == "fallback"


# ------------------------------------------------------------------ user callbacks misbehaving
def _nan_term():
    return cm.CustomTerm(("nan",), lambda q: (np.array([np.nan]), np.zeros((1, 2))))


def _raising_term():
    def fn(q):
        raise ZeroDivisionError("boom")

    return cm.CustomTerm(("raise",), fn)


def _neg_inf_term():
    return cm.CustomTerm(("-inf",), lambda q: (np.array([-np.inf]), np.ones((1, 2))))


def _bad_shape_term():
    return cm.CustomTerm(("shape",), lambda q: (np.zeros(2), np.zeros((2, 2))))


@pytest.mark.filterwarnings("ignore:invalid value encountered:RuntimeWarning")
@pytest.mark.parametrize("make_term", [_nan_term, _raising_term, _neg_inf_term, _bad_shape_term])
def test_custom_term_trouble_is_a_fallback(point, make_term):
    scene = cm.Scene([cm.Sphere("ball", 0.5, pose=[1.0, 0.0, 0.0])])
    c = cm.CCBFController(cm.DistanceField(point, scene, terms=[make_term()]))
    u, info = c.filter(np.array([-1.0, 0.0]), np.array([1.0, 0.0]))
    assert_finite(u, info)
    assert info.status == "fallback" and np.all(u == 0) and info.message


class _Switch:
    """A callable that behaves until ``on`` is set."""

    def __init__(self, good, bad):
        self.good, self.bad, self.on = good, bad, False

    def __call__(self, D):
        return self.bad(D) if self.on else self.good(D)


def _raise(D):
    raise FloatingPointError("overflow in user beta")


@pytest.mark.parametrize("which", ["beta_nan", "beta_raises", "alpha_raises", "alpha_nan"])
def test_alpha_beta_trouble_at_runtime(ball_field, which):
    kind, bad = which.split("_")
    bad_fn = _raise if bad == "raises" else (lambda D: float("nan"))
    sw = _Switch(cm.LinearBeta() if kind == "beta" else cm.LinearAlpha(), bad_fn)
    c = cm.CCBFController(ball_field, **{kind: sw})
    sw.on = True
    for q in ([-0.6, 0.1], [0.7, 0.1]):
        u, info = c.filter(np.array(q), np.array([1.0, 0.0]))
        assert_finite(u, info)
        assert info.status == "fallback", (which, info.status, info.message)
        if kind == "beta" and info.D < 0:  # α still known: the barrier fallback pushes out
            assert info.N @ u >= info.alpha - 1e-9 and np.linalg.norm(u) > 0
        if kind == "alpha":
            assert np.all(u == 0)


@pytest.mark.parametrize("bad", ["nan", "raises", "shape"])
def test_user_constraint_callback_trouble(ball_field, bad):
    state = {"on": False}

    def rows(q):
        if not state["on"]:
            return np.array([[0.0, 1.0]]), np.array([-1.0])
        if bad == "nan":
            return np.array([[0.0, 1.0]]), np.array([np.nan])
        if bad == "shape":
            return np.zeros((1, 3)), np.zeros(1)
        raise RuntimeError("sensor offline")

    c = cm.CCBFController(ball_field, constraints=rows)
    state["on"] = True
    u, info = c.filter(np.array([0.7, 0.1]), np.array([1.0, 0.0]))
    assert_finite(u, info)
    assert info.status == "fallback" and "filter failed" in info.message
    assert info.N @ u >= info.alpha - 1e-9 and info.alpha > 0
    state["on"] = False  # and the controller keeps working afterwards
    u, info = c.filter(np.array([-0.7, 0.1]), np.array([1.0, 0.0]))
    assert info.status in ("ok", "in_collision")


# ------------------------------------------------------------------ Coal failures
def test_coal_epa_failure_is_retried():
    # Overlapping cylinder pairs: Coal's EPA at tolerance 1e-10 fails for a few % of them and
    # reports -DBL_MAX (or a wrong finite depth). DistanceField floors the EPA tolerance at
    # 1e-6 and recomputes any pair still reporting ∓DBL_MAX at looser tolerances.
    import coal

    r, length = 0.0475656067, 0.262862953
    xml = f"""<robot name="cyl"><link name="base"/><link name="l1">
      <collision><origin rpy="{{rpy}}"/><geometry><cylinder radius="{r}" length="{length}"/></geometry></collision></link>
      <joint name="j1" type="prismatic"><parent link="base"/><child link="l1"/><axis xyz="1 0 0"/>
      <limit lower="-1" upper="1" velocity="1" effort="1"/></joint></robot>"""
    rng = np.random.default_rng(0)
    raw_failures = 0
    for _ in range(60):
        rpy1, rpy2 = rng.uniform(-np.pi, np.pi, 3), rng.uniform(-np.pi, np.pi, 3)
        p = rng.standard_normal(3)
        p *= rng.uniform(0.02, 0.2) / np.linalg.norm(p)
        R1 = pin.rpy.rpyToMatrix(*rpy1)
        req = coal.DistanceRequest()
        req.gjk_tolerance = req.epa_tolerance = 1e-10
        res = coal.DistanceResult()
        coal.distance(
            coal.Cylinder(r, length),
            coal.Transform3s(R1, np.zeros(3)),
            coal.Cylinder(r, length),
            coal.Transform3s(pin.rpy.rpyToMatrix(*rpy2), p),
            req,
            res,
        )
        if abs(res.min_distance) < 1e300:
            continue
        raw_failures += 1
        robot = load_urdf_text(xml.replace("{rpy}", " ".join(f"{v:.17g}" for v in rpy1)))
        scene = cm.Scene([cm.Cylinder("c", r, length, pose=(p, pin.rpy.rpyToMatrix(*rpy2)))])
        tight = cm.DistanceField(robot, scene, tolerance=1e-10, joint_limits=False)
        loose = cm.DistanceField(robot, scene, joint_limits=False)
        d = tight.pair_distances(np.zeros(1))
        assert np.all(np.isfinite(d)) and abs(d[0]) < 1.0
        np.testing.assert_allclose(d, loose.pair_distances(np.zeros(1)), atol=1e-5)
        ev = tight.evaluate(np.zeros(1))
        assert np.isfinite(ev.D) and np.all(np.isfinite(ev.gradient))
        if raw_failures >= 3:
            break
    assert raw_failures >= 1, "no raw Coal failure reproduced; the test lost its purpose"


# the first two give NaN witnesses with Coal 3.0 (centre of a ±y face); the others are controls
@pytest.mark.parametrize("local", [[0.0, 0.03125, 0.0], [0.0, -0.03125, 0.0], [0.25, 0.0, 0.0], [0.1, 0.0, -0.03125]])
def test_coal_nan_witness_points_are_repaired(local):
    # Coal 3 returns a finite depth but NaN witness points and normal for a box (first
    # geometry) and a sphere whose centre lies exactly on a box face; such round-number
    # set-ups are common (hypothesis found one). The pair is re-queried, swapped.
    xml = point_robot_urdf(3).replace(
        '<link name="p2">',
        '<link name="p2"><collision><origin rpy="0.3 0.2 0.1"/>'
        '<geometry><box size="0.5 0.0625 0.0625"/></geometry></collision>',
        1,
    )
    robot = load_urdf_text(xml)
    R = pin.rpy.rpyToMatrix(0.3, 0.2, 0.1)
    q = np.array([0.1, -0.2, 0.3])
    local = np.array(local)
    ratio = np.abs(local) / np.array([0.25, 0.03125, 0.03125])  # which face the centre is on
    face_normal = R @ (np.sign(local) * (ratio == ratio.max()))
    field = cm.DistanceField(robot, cm.Scene([cm.Sphere("s", 0.2, pose=q + R @ local)]), joint_limits=False)
    ev = field.evaluate(q)
    assert ev.values[0] == pytest.approx(-0.2, abs=1e-9)
    assert np.all(np.isfinite(ev.jacobian)) and np.all(np.isfinite(ev.gradient))
    # moving the box along its face normal (into the sphere) decreases d at unit rate
    np.testing.assert_allclose(ev.jacobian[0], -face_normal, atol=1e-6)
    u, info = cm.CCBFController(field, circulation=False).filter(q, np.zeros(3))
    assert info.status in ("ok", "in_collision") and info.N @ u >= info.alpha - 1e-7 and info.alpha > 0


# ------------------------------------------------------------------ penetration: normals point out
@pytest.fixture(scope="module")
def ball_robot():
    return load_urdf_text(point_robot_urdf(3, sphere=0.2))


PENETRATED = [
    cm.Box("box", (0.6, 0.4, 0.3), pose={"position": [0.1, 0.0, 0.05], "rpy": [0.3, 0.2, 0.1]}),
    cm.Box("rounded", (0.6, 0.4, 0.3), rounding=0.05, pose={"position": [0.1, 0.0, 0.05]}),
    cm.Sphere("sphere", 0.3, pose=[0.1, 0.2, 0.0]),
    cm.Cylinder("cylinder", 0.2, 0.6, pose={"position": [0, 0, 0], "rpy": [0.5, 0, 0]}),
    cm.Capsule("capsule", 0.2, 0.4),
    cm.ConvexMesh.from_points("hull", np.random.default_rng(1).standard_normal((20, 3)) * 0.3),
]


@pytest.mark.parametrize("obstacle", PENETRATED, ids=lambda o: o.name)
def test_penetration_normals_point_out(ball_robot, obstacle):
    field = cm.DistanceField(ball_robot, cm.Scene([obstacle]), joint_limits=False)
    c = obstacle.pose.translation
    rng = np.random.default_rng(0)
    checked = 0
    for _ in range(40):
        direction = rng.standard_normal(3)
        direction /= np.linalg.norm(direction)
        q = c + direction * rng.uniform(0.03, 0.4)
        ev = field.evaluate(q)
        d, g = ev.values[0], ev.jacobian[0]
        if d >= 0:
            continue
        checked += 1
        # d increases along its gradient (unit slope for a translating sphere) ...
        step = 1e-4 * g / np.linalg.norm(g)
        slope = (field.evaluate(q + step).values[0] - d) / 1e-4
        assert slope > 0.9, (q, d, slope)
        # ... and gradient ascent gets the bodies apart without the normal flipping (no lock).
        qq, last = q.copy(), d
        for _ in range(200):
            e = field.evaluate(qq)
            gg = e.jacobian[0]
            qq = qq + 0.01 * gg / np.linalg.norm(gg)
            now = field.evaluate(qq).values[0]
            assert now > last - 1e-9, "distance decreased along its gradient"
            last = now
            if now > 0.01:
                break
        assert last > 0.0, f"still penetrating ({last}) after gradient ascent from {q}"
    assert checked >= 10


def test_planar_arm_link_overlapping_circle_gradient_points_out(arm):
    circle = cm.Cylinder("circle", 0.25, 1.0, pose=[1.0, 0.15, 0.0])
    field = cm.DistanceField(arm, cm.Scene([circle]), joint_limits=False)
    rng = np.random.default_rng(3)
    for q in [np.zeros(4), np.array([0.3, -0.5, 0.2, 0.1])] + [rng.uniform(-0.3, 0.3, 4) for _ in range(6)]:
        ev = field.evaluate(q)
        for i in np.flatnonzero(ev.values < 0):
            g = ev.jacobian[i]
            step = 1e-5 * g / np.linalg.norm(g)
            assert field.evaluate(q + step).values[i] > ev.values[i], (q, field.labels[i])
        if ev.values.min() < 0:
            g = ev.gradient
            assert field.evaluate(q + 1e-5 * g / np.linalg.norm(g)).D > ev.D


# ------------------------------------------------------------------ starting in penetration
def _rollout(controller, nominal, q0, duration=6.0, dt=0.01):
    traj = cm.simulate(controller, nominal, np.asarray(q0, float), dt=dt, duration=duration, stop_at_goal=False)
    for s in traj.filter_status:
        assert s in ("ok", "in_collision", "fallback", "tangent_degenerate", "degenerate_gradient")
    assert np.all(np.isfinite(traj.u)) and np.all(np.isfinite(traj.D))
    return traj


#: Explicit-Euler slack on D for dt = 0.01: ε = 10·dt² (see tests/contract/test_properties.py).
EPS = 10 * 0.01**2


def _assert_recovers(traj, *, by: float):
    """D starts < 0, is > 0 by time ``by``, then stays ≥ −ε and ends > 0."""
    assert traj.D[0] < 0
    inside = np.flatnonzero(traj.D <= 0)
    assert np.any(traj.D > 0), f"D never became positive (max {traj.D.max():.3g})"
    k = int(np.argmax(traj.D > 0))
    assert traj.t[k] <= by, f"D > 0 only at t = {traj.t[k]}"
    assert traj.D[k:].min() >= -EPS, f"D fell back to {traj.D[k:].min():.3g} after recovering"
    assert traj.min_distance[k:].min() >= -EPS
    assert traj.D[-1] > 0
    # while inside, D never decreases (up to solver tolerance)
    before = traj.D[: k + 1]
    assert np.all(np.diff(before) > -1e-9), np.diff(before).min()
    assert inside.size >= 1


@pytest.mark.parametrize("q0", [[0.7, 0.1], [1.3, -0.2], [0.52, 0.0]])
def test_point_robot_recovers_from_penetration_ccbf(point, ball_field, q0):
    nominal = cm.GoalPotential(np.array([3.0, 0.0]), robot=point, saturation=1.0)
    traj = _rollout(cm.CCBFController(ball_field), nominal, q0)
    _assert_recovers(traj, by=4.0)


@pytest.mark.parametrize("q0", [[0.0, 0.0, 0.0, 0.0], [0.3, -0.5, 0.2, 0.1]])
def test_planar_arm_recovers_from_penetration_ccbf(arm, q0):
    field = cm.DistanceField(arm, cm.Scene([cm.Cylinder("circle", 0.25, 1.0, pose=[1.0, 0.15, 0.0])]))
    nominal = cm.GoalPotential(np.array([-1.0, 0.5, 0.5, 0.0]), robot=arm, gain=0.4, power=1.5)
    traj = _rollout(cm.CCBFController(field), nominal, q0, duration=3.0)
    assert traj.min_distance[0] < 0
    _assert_recovers(traj, by=2.5)


@pytest.mark.parametrize("circulation", [False, True])
def test_recovery_alpha_escapes_head_on(point, ball_field, arm, circulation):
    # Nominal pushing straight into the ball: with the paper's linear α the CBF-QP only
    # approaches D = 0 from below (Ḋ = η|D|); LinearAlpha(recovery=...) crosses in finite time.
    nominal = cm.GoalPotential(np.array([3.0, 0.0]), robot=point, saturation=1.0)
    alpha = cm.LinearAlpha(0.5, recovery=0.05)
    traj = _rollout(
        cm.CCBFController(ball_field, alpha=alpha, circulation=circulation), nominal, [0.52, 0.0], duration=2.0
    )
    _assert_recovers(traj, by=1.0)
    field = cm.DistanceField(arm, cm.Scene([cm.Cylinder("circle", 0.25, 1.0, pose=[1.0, 0.15, 0.0])]))
    nominal = cm.GoalPotential(np.array([-1.0, 0.5, 0.5, 0.0]), robot=arm, gain=0.4, power=1.5)
    traj = _rollout(
        cm.CCBFController(field, alpha=alpha, circulation=circulation), nominal, [0.1, 0.2, -0.3, 0.0], duration=8.0
    )
    _assert_recovers(traj, by=8.0)


def test_linear_alpha_head_on_rises_monotonically(point, ball_field):
    """The paper's linear α, CBF, nominal pushing straight in: D rises but stays below 0."""
    nominal = cm.GoalPotential(np.array([3.0, 0.0]), robot=point, saturation=1.0)
    traj = _rollout(cm.CCBFController(ball_field, circulation=False), nominal, [0.52, 0.0], duration=2.0)
    assert np.all(np.diff(traj.D) > 0) and traj.D[-1] > 0.5 * traj.D[0]
    assert traj.D[-1] < 0  # documented limitation: exponential approach from below


# ------------------------------------------------------------------ short soak
def test_short_soak_no_exception_bounded_memory(arm):
    from ccbf_manip.soak import soak

    stats = soak(calls=3000, seed=1, robot=arm)
    assert stats["exceptions"] == 0
    assert stats["nan_outputs"] == 0
    assert stats["memory_growth_bytes"] < 2 * 2**20, stats


def test_soak_command_shows_progress_on_stderr(capsys):
    from ccbf_manip.soak import main

    assert main(["--calls", "200", "--robot", "point_2d"]) == 0  # default: a line every 5 % of the calls
    cap = capsys.readouterr()
    lines = cap.err.strip().splitlines()
    assert len(lines) == 20, cap.err
    assert lines[0].startswith("soak: 10/200 calls (5%), ") and lines[-1].startswith("soak: 200/200 calls (100%), ")
    for line in lines:
        assert re.search(r" s, 0 exceptions, 0 NaN, traced [+-][0-9.]+ KiB, max RSS [0-9]+ MiB$", line), line
    assert "calls            200" in cap.out  # the summary stays on stdout
    assert main(["--calls", "30", "--robot", "point_2d", "--progress-every", "10", "--quiet"]) == 0
    assert capsys.readouterr().err == ""


# ------------------------------------------------------------------ Euler chattering (known limitation)
def _crease_scenario(arm):
    """Found by hypothesis: a small sphere near link3 while joint2 is ~0.01 rad from its lower
    limit — a corner of the safe set where two terms (link3–sphere, joint2 lower) share the
    softmin weight 0.55/0.45."""
    rng = np.random.default_rng(17560)
    q0, goal = arm.random_configuration(rng), arm.random_configuration(rng)
    data = arm.model.createData()
    pin.forwardKinematics(arm.model, data, 0.5 * (q0 + goal))
    xy = data.oMi[2].act(np.array([0.525, 0.0, 0.0]))[:2]
    scene = cm.Scene([cm.Sphere("o0", 0.09375, pose=[xy[0], xy[1], 0.0])])
    field = cm.DistanceField(arm, scene)
    nominal = cm.GoalPotential(goal, robot=arm, gain=0.4, power=1.5)
    assert field(q0).D > 0
    return cm.CCBFController(field), nominal, q0


def test_small_step_keeps_the_crease_scenario_safe(arm):
    c, nominal, q0 = _crease_scenario(arm)
    traj = cm.simulate(c, nominal, q0, dt=0.0025, duration=3.0, stop_at_goal=False)
    assert traj.D.min() > 0 and traj.min_distance.min() > 0


def test_plain_euler_dt_001_crease_scenario(arm):
    """Plain fixed-step Euler (max_halvings=0) at dt = 0.01: the CCBF chatters across a softmin
    crease (N alternates between the link3–sphere and joint2-limit normals each step). Without the
    guard rows D drifts below 0 and the link enters the sphere (measured: D −0.041, −37 mm in
    3 s); once D < 0 the guard rows hold each term (measured: D ≥ −2e-4, +4.4 mm)."""
    c, nominal, q0 = _crease_scenario(arm)
    traj = cm.simulate(c, nominal, q0, dt=0.01, duration=3.0, stop_at_goal=False, max_halvings=0)
    assert traj.D.min() >= -EPS and traj.min_distance.min() > 0
    paper = cm.CCBFController(c.field, guard=False)
    traj = cm.simulate(paper, nominal, q0, dt=0.01, duration=3.0, stop_at_goal=False, max_halvings=0)
    assert traj.D.min() < -0.01 and traj.min_distance.min() < 0


def test_guarded_euler_dt_001_crease_scenario(arm):
    """The default guarded step (halving where a step would cross D = 0) keeps the same
    run safe at dt = 0.01."""
    c, nominal, q0 = _crease_scenario(arm)
    traj = cm.simulate(c, nominal, q0, dt=0.01, duration=3.0, stop_at_goal=False)
    assert traj.D.min() >= -EPS and traj.min_distance.min() > 0
    assert np.any(np.diff(traj.t) < 0.01 - 1e-12)  # the guard did halve some steps
