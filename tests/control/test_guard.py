"""ccbf_manip.control.guard: a barrier on each of the smallest terms while D < 0."""

from __future__ import annotations

import numpy as np
import pytest

from ccbf_manip import CCBFController
from ccbf_manip.control.filter import GRADIENT_REFERENCE
from ccbf_manip.control.guard import GUARD_ROWS, SWITCH_ROWS, barrier_bound, guard_rows

FEAS = 1e-6


def _inside_margin(robot, sample_free, rng, count, depth=0.0, **field_kwargs):
    """(q, field) with D(q) < ``depth`` ≤ 0 while every term is clear (F_i > 1 mm): inside the margin δ.

    From a collision-free sample, small steps along −∇D until D < depth (the band is h·ln m wide).
    """
    found = 0
    for _ in range(200):
        q, field = sample_free(robot, rng, min_clearance=0.01, **field_kwargs)
        for _ in range(200):
            ev = field.evaluate(q, full_jacobian=False)
            if ev.D < depth or ev.values.min() < 0.001:
                break
            q = robot.integrate(q, -0.005 * ev.gradient / np.linalg.norm(ev.gradient))
        if ev.D < depth and ev.values.min() > 0.001:
            found += 1
            yield q, field
            if found == count:
                return
    raise AssertionError(f"only {found} samples inside the margin")


def _first_order_rates(field, q, u, alpha, terms):
    """Ḟ_i = ∇F_iᵀu against the bound of Ḟ_i ≥ α(F_i) (row form), for the given terms."""
    ev = field.evaluate(q, full_jacobian=False)
    pos = {int(r): k for k, r in enumerate(ev.row_index)}
    out = []
    for i in terms:
        g = ev.rows[pos[i]]
        gn = float(np.linalg.norm(g))
        b = barrier_bound(float(alpha(ev.values[i])), gn, 0.0, rate="gradient", reference=GRADIENT_REFERENCE)
        out.append((float(g @ u) / gn, b))
    return out


def test_no_guard_rows_outside_the_margin(get_robot, sample_free):
    robot = get_robot("panda")
    rng = np.random.default_rng(3)
    for _ in range(5):
        q, field = sample_free(robot, rng, min_clearance=0.08)
        ev = field.evaluate(q, full_jacobian=False)
        assert ev.D > 0
        ctrl = CCBFController(field)
        normals, bounds, terms = guard_rows(ev, ctrl.alpha, count=GUARD_ROWS, tolerance=1e-9, rate="gradient",
                                            reference=GRADIENT_REFERENCE, obstacle_velocity=True)  # fmt: skip
        assert terms == [] and bounds.size == 0 and normals.shape == (0, robot.nv)


def test_guard_rows_hold_inside_the_margin_and_the_paper_qp_breaks_them(get_robot, sample_free):
    """Inside the margin every guarded term gets Ḟ_i ≥ α(F_i) (first order) in the returned command;
    without the guard (the paper's QP) the same inputs break it on some samples."""
    robot = get_robot("panda")
    rng = np.random.default_rng(11)
    checked = broken_without = 0
    for q, field in _inside_margin(robot, sample_free, rng, 12):
        ev = field.evaluate(q, full_jacobian=False)
        with_guard = CCBFController(field, velocity_limit=1.0)
        without = CCBFController(field, velocity_limit=1.0, guard=False)
        _, _, terms = guard_rows(ev, with_guard.alpha, count=GUARD_ROWS, tolerance=1e-9, rate="gradient",
                                 reference=GRADIENT_REFERENCE, obstacle_velocity=True)  # fmt: skip
        assert terms and ev.values[terms[0]] == ev.values.min()
        assert all(ev.values[i] < ev.softmin - ev.D for i in terms)  # below δ
        for _ in range(4):
            ud = rng.normal(0.0, 1.0, robot.nv)
            u, info = with_guard.filter(q, ud)
            assert info.status in ("ok", "circulation_dropped"), info.message
            assert "guard rows infeasible" not in info.message
            for rate, b in _first_order_rates(field, q, u, with_guard.alpha, terms):
                assert rate >= b - FEAS
            checked += 1
            u0, _ = without.filter(q, ud)
            broken_without += any(rate < b - 1e-4 for rate, b in _first_order_rates(field, q, u0, without.alpha, terms))
    assert checked == 48
    assert broken_without >= 5, broken_without  # the guard changes something


def test_the_paper_qp_has_no_guard_rows(get_robot, sample_free):
    robot = get_robot("panda")
    q, field = sample_free(robot, np.random.default_rng(0))
    assert CCBFController(field, guard=False)._rows.n_in == 2
    assert CCBFController(field)._rows.n_in == 2 + GUARD_ROWS + SWITCH_ROWS


@pytest.mark.parametrize("guard", [True, False])
def test_guarded_command_is_a_kkt_point(get_robot, sample_free, guard):
    """The QP with guard rows keeps the KKT conditions (stationarity etc.) of the whole row set."""
    from ccbf_manip.control.qp import kkt_residuals

    robot = get_robot("panda")
    rng = np.random.default_rng(5)
    for q, field in _inside_margin(robot, sample_free, rng, 4):
        ctrl = CCBFController(field, velocity_limit=1.0, guard=guard)
        ud = rng.normal(0.0, 1.0, robot.nv)
        u, info = ctrl.filter(q, ud)
        assert info.status in ("ok", "circulation_dropped")
        rows = ctrl._rows
        target = info.nominal_scale * ud  # the QP's target: the nominal scaled near contact
        x, z, _, solved = ctrl.solver.solve(-target, rows.C, rows.lower)
        assert solved and np.allclose(x, u, atol=1e-7)
        assert kkt_residuals(x, z, -target, rows.C, rows.lower, ctrl.box).max() < 1e-6


def test_closed_loop_start_inside_the_margin_stays_clear(get_robot, sample_free):
    """Runs from starts 2 cm inside the margin (smoothing 0.03: several terms near the minimum)
    toward random goals: every term stays clear with the guard; the paper's QP lets one pair
    penetrate (−5.5 mm when measured)."""
    from ccbf_manip import simulate
    from ccbf_manip.nominal import GoalPotential

    robot = get_robot("panda")
    rng = np.random.default_rng(21)
    worst = {True: [], False: []}
    # plateau_lift=False: the measured starts (a lift moves the descent path of _inside_margin)
    for q, field in _inside_margin(robot, sample_free, rng, 4, depth=-0.02, smoothing=0.03, plateau_lift=False):
        goal, _ = sample_free(robot, rng, min_clearance=0.05)
        for guard in (True, False):
            ctrl = CCBFController(field, velocity_limit=1.0, guard=guard)
            tr = simulate(ctrl, GoalPotential(goal, robot=robot), q, dt=0.01, duration=2.0)
            worst[guard].append(min(float(field.evaluate(qk, full_jacobian=False).values.min()) for qk in tr.q[::2]))
    assert min(worst[True]) > 0.0, worst
    assert min(worst[False]) < -0.002, worst


def test_guard_option_is_copied_to_rollouts(get_robot, sample_free):
    robot = get_robot("panda")
    _, field = sample_free(robot, np.random.default_rng(1))
    assert CCBFController(field, guard=False).rollout_copy().guard is False


def _corner_term():
    """F(q) = min(q_y, 1 − q_x): a corner made of two features, reported one at a time (like Coal's
    single witness pair), with the gradient of the smaller one."""
    import ccbf_manip as cm

    def fn(q):
        f1, f2 = q[1], 1.0 - q[0]
        grad = np.array([0.0, 1.0]) if f1 <= f2 else np.array([-1.0, 0.0])
        return np.array([min(f1, f2)]), grad[None, :]

    return cm.CustomTerm(("corner",), fn)


def _drive_into_corner(monkeypatch, switch_rows):
    from strategies import load_urdf_text, point_robot_urdf

    import ccbf_manip as cm
    import ccbf_manip.control.filter as filt

    monkeypatch.setattr(filt, "SWITCH_ROWS", switch_rows)
    robot = load_urdf_text(point_robot_urdf(2, velocity=1.0, limit=5.0))
    # margin 5 cm: D < 0 (the guard's domain) while the corner is still 0–5 cm away
    field = cm.DistanceField(robot, None, terms=[_corner_term()], smoothing=0.01, margin=0.05)
    ctrl = CCBFController(field, circulation=False)
    q, smallest, switched = np.array([0.9, 0.1]), np.inf, 0
    for _ in range(300):
        u, info = ctrl.filter(q, np.array([0.7, -0.7]))  # straight at the corner
        switched += len(info.guarded) > len(set(info.guarded))
        q = q + 0.01 * u
        smallest = min(smallest, q[1], 1.0 - q[0])
    return smallest, switched


def test_a_feature_switch_keeps_the_previous_normal_and_the_corner_is_not_cut(monkeypatch):
    """The witness alternates between the corner's two features; a row on the reported one alone lets the
    command cut into the other. With the previous normal kept as a second row both features hold."""
    cut, switched_without = _drive_into_corner(monkeypatch, switch_rows=0)
    held, switched = _drive_into_corner(monkeypatch, switch_rows=2)
    assert switched_without == 0 and switched > 0
    assert cut < -0.005, cut  # one feature at a time: the corner is cut
    assert held > 0.0, held


def test_the_previous_normals_are_forgotten_after_a_jump_and_a_reset(get_robot, sample_free):
    from ccbf_manip.control.guard import SWITCH_RADIUS, GuardMemory

    memory = GuardMemory()
    q, a, b = np.zeros(3), np.eye(3)[0], np.eye(3)[1]
    memory.store(q, np.array([a, b]), [4, 4])
    assert [n.tolist() for n in memory.near(q)[4]] == [a.tolist()]  # the reported (first) row of each term
    memory.store(q + 0.01, np.array([b]), [4])  # a feature switch: a is kept beside b
    assert [n.tolist() for n in memory.near(q)[4]] == [b.tolist(), a.tolist()]
    memory.store(q + 0.02, np.array([b]), [4])  # b again: a is still near
    assert len(memory.near(q + 0.02)[4]) == 2
    far_from_a = q + 0.02 + 0.8 * SWITCH_RADIUS  # b was reported 0.8 radius away, a more than a radius
    assert [n.tolist() for n in memory.near(far_from_a)[4]] == [b.tolist()]
    assert memory.near(q + 0.02 + 1.1 * SWITCH_RADIUS) is None
    memory.store(q, np.zeros((0, 3)), [])  # D ≥ 0: nothing guarded
    assert memory.near(q) is None
    robot = get_robot("panda")
    for q, field in _inside_margin(robot, sample_free, np.random.default_rng(2), 1):
        ctrl = CCBFController(field)
        ctrl.filter(q, np.zeros(robot.nv))
        assert ctrl._guard_memory.normals
        ctrl.reset()
        assert not ctrl._guard_memory.normals
