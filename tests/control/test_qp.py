"""ccbf_manip.control.qp: the QP rows, the option checks, feasibility and KKT residuals."""

from __future__ import annotations

import math

import numpy as np
import pytest

from ccbf_manip.control.qp import (
    INF,
    QPRows,
    ball_radius,
    box_excess,
    check_rows,
    is_feasible,
    kkt_residuals,
    velocity_box,
)
from ccbf_manip.exceptions import ConfigurationError


def test_rows_layout():
    rows = QPRows(3, 2)
    assert rows.C.shape == (4, 3) and np.all(rows.lower == -INF)
    N, t = np.array([1.0, 0, 0]), np.array([0, 1.0, 0])
    rows.set_barrier(N, -0.2)
    rows.set_circulation(t, 0.3)
    rows.set_user(np.eye(3)[:2], np.array([-1.0, -2.0]))
    np.testing.assert_array_equal(rows.C, [N, t, [1, 0, 0], [0, 1, 0]])
    np.testing.assert_array_equal(rows.lower, [-0.2, 0.3, -1.0, -2.0])
    rows.set_circulation(None, 0.3)  # dropped: the trivial row 0ᵀμ ≥ −INF
    assert np.all(rows.C[1] == 0) and rows.lower[1] == -INF


def test_velocity_box():
    urdf = np.array([1.0, 2.0])
    np.testing.assert_array_equal(velocity_box("urdf", n=2, urdf_limit=urdf), urdf)
    np.testing.assert_array_equal(velocity_box(0.5, n=2, urdf_limit=urdf), [0.5, 0.5])
    np.testing.assert_array_equal(velocity_box([0.5, math.inf], n=2, urdf_limit=urdf), [0.5, math.inf])
    assert velocity_box(None, n=2, urdf_limit=urdf) is None
    assert velocity_box(math.inf, n=2, urdf_limit=urdf) is None
    with pytest.raises(ConfigurationError, match="velocity_limit must be 'urdf'"):
        velocity_box("fast", n=2, urdf_limit=urdf)
    with pytest.raises(ConfigurationError, match=r"velocity_limit has shape \(3,\), expected \(2,\)"):
        velocity_box([1, 1, 1], n=2, urdf_limit=urdf)
    with pytest.raises(ConfigurationError, match="velocity_limit must be > 0"):
        velocity_box([1, 0], n=2, urdf_limit=urdf)
    with pytest.raises(ConfigurationError, match="velocity_limit must be > 0"):
        velocity_box([1, math.nan], n=2, urdf_limit=urdf)


def test_check_rows():
    A, b = check_rows([1.0, 0.0], -0.5, n=2)
    assert A.shape == (1, 2) and b.shape == (1,)
    with pytest.raises(ConfigurationError, match=r"shapes \(l, 2\) and \(l,\), got \(1, 3\)"):
        check_rows([[1.0, 0.0, 0.0]], [0.0], n=2)
    with pytest.raises(ConfigurationError, match="non-finite"):
        check_rows([[np.nan, 0.0]], [0.0], n=2)


def test_ball_radius():
    assert ball_radius(None, None) == math.inf
    assert ball_radius(np.array([1.0, 0.5]), None) == 0.5
    rows = (np.array([[3.0, 4.0]]), np.array([-1.0]))  # the plane at distance 1/5 from 0
    assert ball_radius(np.array([1.0, 1.0]), rows) == pytest.approx(0.2)
    with pytest.raises(ConfigurationError, match="exclude μ = 0"):
        ball_radius(None, (np.array([[1.0, 0.0]]), np.array([0.1])))


def test_box_excess_and_is_feasible():
    box = np.array([1.0, 1.0])
    assert box_excess(np.array([0.5, -1.1]), box) == pytest.approx(0.1)
    assert box_excess(np.array([0.5, 2.0]), None) == -math.inf
    assert math.isnan(box_excess(np.array([np.nan, 0.0]), box))
    ok = np.array([0.0, 1.0])
    assert is_feasible(ok, box_excess(np.array([0.5, 1.0 + 1e-7]), box), tol=1e-6)
    assert not is_feasible(ok, box_excess(np.array([0.5, 1.1]), box), tol=1e-6)
    assert not is_feasible(np.array([-1e-5, 1.0]), -1.0, tol=1e-6)
    assert not is_feasible(np.array([np.nan, 1.0]), -math.inf, tol=1e-6)
    assert not is_feasible(ok, math.nan, tol=1e-6)


def test_kkt_residuals_of_a_known_solution():
    # min ½‖μ − u_d‖² s.t. μ_0 ≥ 1, |μ| ≤ 2, u_d = (0, 3): μ = (1, 2), λ_0 = 1, box dual z_1 = 1
    g = -np.array([0.0, 3.0])
    C, lower, box = np.array([[1.0, 0.0]]), np.array([1.0]), np.array([2.0, 2.0])
    x, z = np.array([1.0, 2.0]), np.array([-1.0, 0.0, 1.0])
    assert kkt_residuals(x, z, g, C, lower, box).max() == pytest.approx(0.0, abs=1e-15)
    # each condition is seen when broken
    assert kkt_residuals(x, np.array([-0.5, 0.0, 1.0]), g, C, lower, box).stationarity == pytest.approx(0.5)
    assert kkt_residuals(np.array([0.9, 2.0]), z, g, C, lower, box).primal == pytest.approx(0.1)
    assert kkt_residuals(x, np.array([1.0, 0.0, 1.0]), g, C, lower, box).dual == pytest.approx(1.0)
    bad = kkt_residuals(np.array([1.0, 1.5]), np.array([-1.0, 0.0, 1.5]), g, C, lower, box)
    assert bad.complementarity == pytest.approx(0.75)
