"""Paper §V-B (five drones, n = 15): with circulation all reach, without it they get stuck."""

from __future__ import annotations

from collections import Counter

import numpy as np
import pytest

from ccbf_manip.omega import drone_omega
from ccbf_manip.scenarios import drones


@pytest.fixture(scope="module")
def sc():
    return drones.scenario()


@pytest.fixture(scope="module")
def ccbf_run(sc):
    return sc.run(circulation=True, duration=25.0)


@pytest.fixture(scope="module")
def cbf_run(sc):
    return sc.run(circulation=False, duration=30.0)


def _errors(tr, goal):
    return np.linalg.norm(drones.positions(tr.q[-1]) - drones.positions(goal), axis=1)


def test_set_up_matches_the_paper(sc):
    kinds = Counter(type(o).__name__ for o in sc.scene)
    assert kinds == {"Sphere": 3, "Cylinder": 3, "Box": 4}
    f = sc.field
    assert f.m == 90
    labels = f.labels
    assert sum(" | " in lab and "vertical" not in lab for lab in labels) == 50  # drone–obstacle
    assert sum("vertical cylinders" in lab for lab in labels) == 10  # drone–drone
    assert sum(lab.endswith(("lower", "upper")) for lab in labels) == 30  # box limits
    assert f.h == 0.01 and f.margin == 0.13 and not f.squared and not f.self_collision
    # joint limits = the 6 x 6 x 3 m box shrunk by the radius: F = distance of the sphere to a box face
    lo, hi = drones.BOX
    np.testing.assert_allclose(sc.robot.lower, np.tile(lo + drones.RADIUS, 5))
    np.testing.assert_allclose(sc.robot.upper, np.tile(hi - drones.RADIUS, 5))
    c = sc.ccbf
    assert c.box is None and not c.normalize_tangent
    np.testing.assert_array_equal(c.omega, drone_omega(15))
    assert (
        c.alpha(1.0) == pytest.approx(-0.5) and c.beta(0.0) == pytest.approx(0.9) and c.beta(1.0) == pytest.approx(-5.1)
    )
    q = np.arange(15.0)
    np.testing.assert_allclose(sc.nominal(q), sc.goal - q)  # V = 1/2 sum |p - p_g|^2


def test_interdrone_term_values_and_jacobian():
    term = drones.interdrone_term()
    rng = np.random.default_rng(1)
    q = rng.uniform(-2.0, 2.0, 15)
    vals, J = term.fn(q)
    P = q.reshape(5, 3)
    assert vals[0] == pytest.approx(np.hypot(*(P[0, :2] - P[1, :2])) - 0.5)
    q2 = q.copy()
    q2[2::3] += rng.uniform(-1, 1, 5)  # heights do not matter: infinite vertical cylinders
    np.testing.assert_allclose(term.fn(q2)[0], vals)
    eps = 1e-6
    Jfd = np.column_stack([(term.fn(q + eps * e)[0] - term.fn(q - eps * e)[0]) / (2 * eps) for e in np.eye(15)])
    np.testing.assert_allclose(J, Jfd, atol=1e-7)


def test_every_straight_path_is_blocked(sc):
    """Moving each drone alone along its straight line to its set-point hits an obstacle."""
    for k in range(drones.N_DRONES):
        rows = [i for i, lab in enumerate(sc.field.labels) if lab.startswith(f"drone{k}_0 | ")]
        worst = np.inf
        for s in np.linspace(0.0, 1.0, 60):
            q = sc.q0.copy()
            q[3 * k : 3 * k + 3] = (1 - s) * sc.q0[3 * k : 3 * k + 3] + s * sc.goal[3 * k : 3 * k + 3]
            worst = min(worst, float(np.min(sc.field(q).values[rows])))
        assert worst < 0, f"drone {k}: the straight path is free (min distance {worst:.3f} m)"


def test_ccbf_all_five_reach(ccbf_run, sc):
    tr = ccbf_run
    assert tr.status == "reached"
    assert np.all(_errors(tr, sc.goal) < 0.01)
    assert tr.D.min() > 0
    assert tr.min_distance.min() > 0
    assert set(tr.filter_status) <= {"ok", "tangent_degenerate"}


def test_cbf_gets_stuck(cbf_run, sc):
    tr = cbf_run
    assert tr.status == "stuck"
    err = _errors(tr, sc.goal)
    assert (err > 1.0).sum() >= 3  # several drones stall in front of their obstacles
    assert tr.D.min() > 0
    assert tr.min_distance.min() > 0


def test_ccbf_outcome_is_not_knife_edge():
    rng = np.random.default_rng(7)
    start = drones.START + rng.uniform(-0.1, 0.1, drones.START.shape)
    tr = drones.scenario(start=start).run(circulation=True, duration=25.0)
    assert tr.status == "reached" and tr.D.min() > 0
