"""Hardening: property tests with hypothesis.

* random serial-chain URDFs (n = 2…9, random link lengths, joint types and axes, box /
  cylinder / sphere / capsule-like link geometry) among random obstacles: every ∇F_i and
  ∇D match central finite differences;
* softmin bounds;
* filter-level Ω properties for n = 2…16 (Ω itself is tested in tests/test_omega.py);
* every ``filter`` output satisfies every constraint to tolerance, or carries a non-OK status;
* forward invariance: rollouts from D > 0 keep D ≥ −ε and the true distance ≥ 0, on random
  scenes, for the CBF-QP and the CCBF-QP.

Example counts are kept modest (see ``EXAMPLES``) so that the file runs in well under a
minute on one core; raise them with ``HYPOTHESIS_SCALE=10`` for a longer search.
"""

from __future__ import annotations

import math
import os
import warnings

import numpy as np
import pinocchio as pin
import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st
from strategies import (
    chain_specs,
    fd_jacobian,
    load_urdf_text,
    make_obstacles,
    obstacle_specs,
    point_robot_urdf,
    serial_chain_urdf,
)

import ccbf_manip as cm
from ccbf_manip.control.filter import GRADIENT_REFERENCE
from ccbf_manip.control.guard import GUARD_ROWS, guard_rows
from ccbf_manip.omega import omega_kernel, random_omega

pytestmark = pytest.mark.filterwarnings("ignore::DeprecationWarning")

_SCALE = float(os.environ.get("HYPOTHESIS_SCALE", "1"))
#: hypothesis examples per property (reported in the hardening closing note).
EXAMPLES = {
    "gradients": 150,
    "softmin": 300,
    "omega_filter": 200,
    "chain_filter": 80,
    "invariance_point": 40,
    "invariance_arm": 30,
}


def _settings(key: str):
    # derandomize: CI and a developer see the same examples (a random search found a
    # legitimate feature switch in an 8-entry Jacobian and failed 1 run in 2).
    return settings(
        max_examples=max(1, int(EXAMPLES[key] * _SCALE)),
        deadline=None,
        derandomize=_SCALE == 1,
        database=None,
        suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large],
    )


seeds = st.integers(0, 2**32 - 1)


# ------------------------------------------------------------------ gradients vs finite differences
@_settings("gradients")
@given(chain=chain_specs(2, 9), obstacles=obstacle_specs(max_count=3), seed=seeds)
def test_every_gradient_matches_finite_differences(chain, obstacles, seed):
    robot = load_urdf_text(serial_chain_urdf(chain))
    assert robot.nv == chain.n
    field = cm.DistanceField(robot, make_obstacles(obstacles), self_collision=True, tolerance=1e-10)
    q = robot.random_configuration(np.random.default_rng(seed))
    ev = field.evaluate(q)
    assert np.all(np.isfinite(ev.values)) and np.all(np.isfinite(ev.jacobian))

    values = lambda x: field.evaluate(x).values  # noqa: E731
    J1 = fd_jacobian(values, robot.model, q, 1e-5)
    J2 = fd_jacobian(values, robot.model, q, 1e-4)
    # Entries where the two step sizes disagree straddle a feature switch (a closest-feature
    # change of a box, an EPA/GJK switch, ...): not differentiable there, skip them.
    smooth = np.abs(J1 - J2) <= 1e-4 * (1.0 + np.abs(J1))
    # one switching entry is allowed in small Jacobians (seen: a sphere centred on the base
    # joint, 1 of 8 entries straddling an EPA feature switch)
    assert (~smooth).sum() <= max(1, 0.1 * smooth.size), (
        f"too many non-smooth entries ({(~smooth).sum()} of {smooth.size})"
    )
    err = np.abs(ev.jacobian - J1)
    # In penetration Coal's EPA witness points are a convex combination of polytope
    # vertices, not exact support points, and DistanceField floors EPA's tolerance at 1e-6
    # (tighter EPA returns wrong depths): for curved shapes ∇F is accurate to ~1e-3 there
    # (99th percentile 5.5e-4 over 600 random chains; up to 3e-3 seen), to ~4e-5 for
    # separated pairs.
    rtol = np.where(ev.values < 0, 1e-2, 1e-4)[:, None]
    bad = smooth & (err > rtol * (1.0 + np.abs(J1)))
    assert not bad.any(), [(field.labels[i], j, ev.jacobian[i, j], J1[i, j]) for i, j in np.argwhere(bad)[:5]]

    D = lambda x: np.array([field.evaluate(x).D])  # noqa: E731
    g1 = fd_jacobian(D, robot.model, q, 1e-5)[0]
    g2 = fd_jacobian(D, robot.model, q, 1e-4)[0]
    ok = np.abs(g1 - g2) <= 1e-4 * (1.0 + np.abs(g1))
    tol = 1e-2 if ev.values.min() < 0 else 1e-4
    np.testing.assert_allclose(ev.gradient[ok], g1[ok], rtol=tol, atol=tol)
    # the sparse evaluation the controller uses (rows with negligible weight skipped)
    field.refine_cutoff = math.inf  # refine every computed row, as the full evaluation does
    sparse = field.evaluate(q, full_jacobian=False)
    np.testing.assert_allclose(sparse.gradient, ev.gradient, rtol=1e-9, atol=1e-12)
    assert sparse.D == ev.D

    # D > 0 ⇒ every F_i > 0 (δ = h ln m); and always min F ≥ D
    assert ev.values.min() >= ev.D - 1e-12
    if ev.D > 0:
        assert ev.values.min() > 0


# ------------------------------------------------------------------ softmin
finite = st.floats(-1e3, 1e3, allow_nan=False, allow_infinity=False)


@_settings("softmin")
@given(values=st.lists(finite, min_size=1, max_size=60), h=st.floats(1e-4, 10.0), shift=finite)
def test_softmin_bounds(values, h, shift):
    g = np.array(values)
    m = g.size
    s, w = cm.softmin(g, h)
    tol = 1e-9 * (1.0 + np.abs(g).max())
    assert math.isfinite(s)
    assert g.min() - tol <= s <= g.min() + h * math.log(m) + tol
    assert np.all(w >= 0) and abs(w.sum() - 1.0) < 1e-12
    assert w[np.argmin(g)] == w.max()
    s2, w2 = cm.softmin(g + shift, h)
    assert abs(s2 - (s + shift)) <= 1e-9 * (1.0 + abs(shift) + np.abs(g).max())
    np.testing.assert_allclose(w2, w, atol=1e-9)
    if m > 1:  # the softmin gradient is the softmax: check one partial derivative
        k = int(np.argmin(g))
        e = 1e-6 * max(h, 1e-3)
        gp, gm = g.copy(), g.copy()
        gp[k] += e
        gm[k] -= e
        fd = (cm.softmin(gp, h)[0] - cm.softmin(gm, h)[0]) / (2 * e)
        assert abs(fd - w[k]) < 1e-4 + 1e-6 * np.abs(g).max() / max(h, 1e-3)


# ------------------------------------------------------------------ filter-level Ω properties, n = 2…16
_point_robots: dict[int, cm.Robot] = {}


def _point_robot(n: int) -> cm.Robot:
    if n not in _point_robots:
        _point_robots[n] = load_urdf_text(point_robot_urdf(n, velocity=1.0, limit=5.0))
    return _point_robots[n]


def _ball_term(center: np.ndarray, radius: float) -> cm.CustomTerm:
    """F(q) = ‖q − c‖ − R: a ball obstacle in configuration space."""

    def fn(q):
        d = q - center
        r = float(np.linalg.norm(d))
        return np.array([r - radius]), (d / max(r, 1e-300))[None, :]

    return cm.CustomTerm(("config ball",), fn)


def _check_constraints(c: cm.CCBFController, u: np.ndarray, info, *, rows=None, tol=1e-6) -> None:
    """Every constraint of the QP holds at u (the caller checks the status first)."""
    assert info.N @ u >= info.bound - tol, ("barrier", info.N @ u, info.bound)
    if c.circulation and info.status in ("ok", "in_collision"):
        t = info.T / np.linalg.norm(info.T) if c.normalize_tangent else info.T
        assert t @ u >= info.beta - tol, ("circulation", t @ u, info.beta)
    if c.box is not None:
        assert np.all(np.abs(u) <= c.box + tol), ("box", u, c.box)
    if rows is not None:
        A, b = rows
        assert np.all(A @ u >= b - tol), ("user rows", A @ u - b)
    if info.guarded:  # D < 0: each guarded term's row n_iᵀu ≥ b_i (control/guard.py)
        normals, bounds, terms = guard_rows(info.evaluation, c.alpha, count=GUARD_ROWS, tolerance=c.gradient_tolerance,
                                            rate=c.barrier_rate, reference=GRADIENT_REFERENCE,
                                            obstacle_velocity=c.obstacle_velocity)  # fmt: skip
        # the rows of this step's terms first; then previous normals of terms whose feature switched
        assert tuple(terms) == info.guarded[: len(terms)]
        np.testing.assert_array_equal(info.guard_normals[: len(terms)], normals)
        assert np.all(normals @ u >= bounds - tol), ("guard rows", normals @ u - bounds)
        by_term = dict(zip(terms, bounds.tolist(), strict=True))  # a switch row has its term's bound
        rows_b = np.array([by_term[i] for i in info.guarded])
        assert np.all(info.guard_normals @ u >= rows_b - tol), ("switch rows", info.guard_normals @ u - rows_b)


@_settings("omega_filter")
@given(n=st.integers(2, 16), seed=seeds, data=st.data())
def test_filter_omega_properties(n, seed, data):
    rng = np.random.default_rng(seed)
    robot = _point_robot(n)
    omega = random_omega(n, rng=rng) if data.draw(st.booleans(), "random omega") else cm.default_omega(n)
    center = rng.uniform(-1, 1, n)
    field = cm.DistanceField(robot, None, terms=[_ball_term(center, 0.5)], smoothing=0.01)
    limit = data.draw(st.sampled_from([None, 1.0, 2.5]), "velocity limit")
    a = data.draw(st.floats(0.05, 0.8), "beta(0)")
    beta = cm.LinearBeta(a, 4.0)
    c = cm.CCBFController(field, omega=omega, beta=beta, velocity_limit=limit)
    # q at a random distance from the ball surface (outside: q ∈ W, or slightly inside)
    direction = rng.standard_normal(n)
    direction /= np.linalg.norm(direction)
    q = center + direction * data.draw(st.floats(0.45, 1.5), "radius of q")
    u_d = rng.standard_normal(n) * data.draw(st.sampled_from([0.0, 0.3, 1.0, 5.0]), "|u_d|")
    u, info = c.filter(q, u_d)

    assert np.all(np.isfinite(u)) and np.all(np.isfinite(info.N)) and np.all(np.isfinite(info.T))
    assert abs(np.linalg.norm(info.N) - 1.0) < 1e-12
    assert abs(info.N @ info.T) < 1e-9  # T ⟂ N: Ω skew
    k = omega_kernel(omega)
    if n % 2 == 0:
        assert abs(np.linalg.norm(info.T) - 1.0) < 1e-9  # Ω orthonormal
    else:  # ‖T‖² = 1 − (kᵀN)²
        assert abs(np.linalg.norm(info.T) ** 2 - (1.0 - (k @ info.N) ** 2)) < 1e-9
    if info.status in ("ok", "tangent_degenerate", "in_collision"):  # in_collision: the same verified QP
        _check_constraints(c, u, info)
        # KKT stationarity (paper eq. 10): u − u_d = λ_N N + λ_T T̂ (+ box multipliers on
        # saturated components only)
        t = info.T / np.linalg.norm(info.T) if info.status in ("ok", "in_collision") else np.zeros(n)
        # the QP's target is the nominal scaled near contact (FilterInfo.nominal_scale)
        resid = u - info.nominal_scale * u_d - info.lambda_N * info.N - info.lambda_T * t
        if info.guarded:  # D < 0: + Σ λ_g,i n_i over the guard rows
            resid -= info.lambda_guard @ info.guard_normals
        free = np.ones(n, bool) if c.box is None else np.abs(u) < c.box - 1e-6
        assert np.all(np.abs(resid[free]) < 1e-5), resid[free]
        assert info.lambda_N >= 0 and info.lambda_T >= 0
    else:
        assert info.status == "fallback" and info.message
    if info.D >= 0 and np.linalg.norm(info.T) > 1e-6:  # Theorem 1: K·T̂ strictly feasible in W
        mu = c.feasibility_witness(q)
        t = info.T / np.linalg.norm(info.T)
        assert info.N @ mu > info.bound - 1e-12 and t @ mu > info.beta
        if c.box is not None:
            assert np.linalg.norm(mu) < c.radius and np.all(np.abs(mu) < c.box)
        assert info.status == "ok", (info.status, info.message)  # feasible ⇒ the solver found it


# ------------------------------------------------------------------ constraints on random chains
@_settings("chain_filter")
@given(chain=chain_specs(2, 9), obstacles=obstacle_specs(max_count=3), seed=seeds, data=st.data())
def test_filter_output_satisfies_constraints_or_says_so(chain, obstacles, seed, data):
    rng = np.random.default_rng(seed)
    robot = load_urdf_text(serial_chain_urdf(chain))
    n = robot.nv
    try:
        field = cm.DistanceField(robot, make_obstacles(obstacles), self_collision=True)
    except ValueError as exc:  # e.g. continuous joints and a sphere on their axis: every pair motion-invariant
        assert "the distance field has no terms" in str(exc)
        assume(False)
    circulation = data.draw(st.booleans(), "circulation")
    rows = None
    if data.draw(st.booleans(), "user rows"):
        A = rng.standard_normal((data.draw(st.integers(1, 3), "rows"), n))
        rows = (A, -rng.uniform(0.8, 2.0, A.shape[0]) * np.linalg.norm(A, axis=1))  # ball of radius ≥ 0.8 inside
    c = cm.CCBFController(field, circulation=circulation, constraints=rows, beta=cm.LinearBeta(0.5, 4.0))
    for _ in range(4):
        q = robot.random_configuration(rng)
        u_d = rng.uniform(-3, 3, n)
        u, info = c.filter(q, u_d)
        assert np.all(np.isfinite(u)) and np.all(np.isfinite(info.N)) and np.all(np.isfinite(info.T))
        # circulation_dropped: D < 0 and a guard row conflicts with the circulation row (static scene)
        if info.status in ("ok", "tangent_degenerate", "in_collision", "circulation_dropped"):
            _check_constraints(c, u, info, rows=rows)
        elif info.status == "constant_overlap":  # an obstacle through a link no joint can clear
            assert field.constant_overlaps and np.all(u == 0)
        elif info.status == "fallback":  # documented: max(α(D), 0)·N scaled into the box
            expected = max(info.alpha, 0.0) * info.N if math.isfinite(info.alpha) else np.zeros(n)
            big = np.abs(expected).max()
            if big > 0:
                expected = expected * min(1.0, float(np.min(c.box / np.maximum(np.abs(expected), 1e-300))))
            np.testing.assert_allclose(u, expected, atol=1e-12)
            assert np.all(np.abs(u) <= c.box + 1e-12)
        else:
            assert info.status == "degenerate_gradient"


# ------------------------------------------------------------------ forward invariance
DT = 0.01


def eps(dt: float) -> float:
    """Slack on D for an explicit-Euler step dt: ε = 10·dt² (1e-3 for dt = 0.01).

    Euler changes D by Ḋ·dt + O(‖u‖²dt²·curvature of D). The continuous-time guarantee is
    D ≥ 0; the discrete one holds up to ε, which vanishes with dt.
    """
    return 10.0 * dt * dt


EPS = eps(DT)


def _planar_obstacle(kind: str, xy, yaw: float, size: float, name: str):
    pose = {"position": [xy[0], xy[1], 0.0], "rpy": [0.0, 0.0, yaw]}
    if kind == "sphere":
        return cm.Sphere(name, size, pose=pose)
    if kind == "box":
        return cm.Box(name, (2 * size, 1.2 * size, 0.5), pose=pose)
    if kind == "rounded":
        return cm.Box(name, (2 * size, 1.2 * size, 0.5), rounding=0.3 * size, pose=pose)
    return cm.Cylinder(name, size, 1.0, pose=pose)


planar_kinds = st.sampled_from(["sphere", "box", "rounded", "cylinder"])


def _run_invariance(robot, scene, q0, nominal, circulation, *, duration=3.0):
    """Roll out from q0 (D > 0): D ≥ −ε(dt) and the true distance ≥ 0 throughout.

    The margin is δ = h ln m + ε(DT), so that D ≥ −ε ⇒ min F ≥ 0. At dt = 0.01 a plain
    Euler step can cross a softmin crease (N alternating every step between two nearly
    active terms; see test_hardening_runtime.py::test_plain_euler_dt_001_crease_scenario);
    ``simulate``'s default guarded step halves such steps, so the bound must hold at DT.
    """
    probe = cm.DistanceField(robot, scene)
    margin = probe.h * math.log(probe.m) + EPS  # D ≥ −ε ⇒ min F ≥ 0
    field = cm.DistanceField(robot, scene, margin=margin)
    assume(field(q0).D > 0.0)
    # wide circulation band (β(0) = 0.6, zero at D = 0.15) as the sterner case for invariance
    c = cm.CCBFController(field, circulation=circulation, beta=cm.LinearBeta(0.6, 4.0))
    dt = DT
    with warnings.catch_warnings():
        # random goals may sit where β(D(q_g)) ≥ 0 (simulate warns); invariance is the point here
        warnings.filterwarnings("ignore", message="simulate: beta", category=RuntimeWarning)
        traj = cm.simulate(c, nominal, q0, dt=dt, duration=duration, stop_at_goal=False)
    assert np.all(np.isfinite(traj.u)) and np.all(np.isfinite(traj.D))
    q_next = robot.integrate(traj.q[-1], traj.u[-1] * dt)  # the state after the last sample
    assert traj.D.min() >= -eps(dt), (dt, traj.D.min(), traj.summary())
    assert traj.min_distance.min() >= 0.0, (dt, traj.min_distance.min(), traj.summary())
    assert field(q_next).D >= -eps(dt)
    return traj


_robots: dict[str, cm.Robot] = {}


def _registry_robot(name: str) -> cm.Robot:
    if name not in _robots:
        _robots[name] = cm.load_robot(name)
    return _robots[name]


obstacle_tuples = st.tuples(planar_kinds, st.floats(-3, 3), st.floats(0.15, 0.45))


@_settings("invariance_point")
@given(
    first=obstacle_tuples,
    others=st.lists(st.tuples(obstacle_tuples, st.tuples(st.floats(-1.5, 1.5), st.floats(-1.5, 1.5))), max_size=3),
    angle=st.floats(-math.pi, math.pi),
    gap=st.floats(0.01, 0.4),
    circulation=st.booleans(),
)
def test_forward_invariance_point_robot(first, others, angle, gap, circulation):
    """Start ``gap`` outside the first obstacle, goal straight behind it."""
    robot = _registry_robot("point_2d")
    kind, yaw, size = first
    obstacles = [_planar_obstacle(kind, (0.0, 0.0), yaw, size, "o0")]
    obstacles += [_planar_obstacle(k, xy, y, s, f"o{i + 1}") for i, ((k, y, s), xy) in enumerate(others)]
    scene = cm.Scene(obstacles)
    direction = np.array([math.cos(angle), math.sin(angle)])
    reach = {"sphere": size, "cylinder": size}.get(kind, math.hypot(size, 0.6 * size))
    q0 = direction * (reach + gap)
    nominal = cm.GoalPotential(-2.0 * q0, robot=robot, saturation=1.0)
    _run_invariance(robot, scene, q0, nominal, circulation)


@_settings("invariance_arm")
@given(
    first=obstacle_tuples,
    link=st.integers(1, 4),
    along=st.floats(0.1, 0.9),
    others=st.lists(st.tuples(obstacle_tuples, st.floats(-math.pi, math.pi), st.floats(0.8, 2.4)), max_size=2),
    seed=seeds,
    circulation=st.booleans(),
)
def test_forward_invariance_planar_arm(first, link, along, others, seed, circulation):
    """The first obstacle sits on the arm at the midpoint of the joint-space path."""
    robot = _registry_robot("planar_4dof")
    rng = np.random.default_rng(seed)
    q0, goal = robot.random_configuration(rng), robot.random_configuration(rng)
    data = robot.model.createData()
    pin.forwardKinematics(robot.model, data, 0.5 * (q0 + goal))
    M = data.oMi[link]
    kind, yaw, size = first
    xy = (M.act(np.array([0.7 * along, 0.0, 0.0])))[:2]
    obstacles = [_planar_obstacle(kind, xy, yaw, 0.5 * size, "o0")]
    obstacles += [
        _planar_obstacle(k, (r * math.cos(a), r * math.sin(a)), y, s, f"o{i + 1}")
        for i, ((k, y, s), a, r) in enumerate(others)
    ]
    nominal = cm.GoalPotential(goal, robot=robot, gain=0.4, power=1.5)
    _run_invariance(robot, cm.Scene(obstacles), q0, nominal, circulation)
