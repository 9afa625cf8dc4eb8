"""Nominal controllers u_d = −∇V (paper Assumption 1-4)."""

from __future__ import annotations

import numpy as np
import pytest
from contract.fd import central_differences

from ccbf_manip import GoalPotential


def _fd_grad(V, q, s=1e-6):
    return central_differences(V, q, s)


@pytest.mark.parametrize("power,gain", [(2.0, 0.5), (1.5, 0.4), (3.0, [0.1, 0.2, 0.3, 0.4])])
def test_u_is_minus_gradient_of_V(power, gain):
    goal = np.array([0.1, -0.2, 0.3, 0.0])
    pot = GoalPotential(goal, gain=gain, power=power)
    rng = np.random.default_rng(0)
    for _ in range(10):
        q = goal + rng.normal(size=4)
        np.testing.assert_allclose(pot(q), -_fd_grad(pot.potential, q), atol=1e-6)
    np.testing.assert_array_equal(pot(goal), 0.0)
    assert pot.potential(goal) == 0.0


def test_quadratic_is_minus_error():
    goal = np.array([1.0, 2.0])
    pot = GoalPotential(goal, gain=0.5, power=2.0)
    q = np.array([0.0, 0.5])
    np.testing.assert_allclose(pot(q), goal - q)
    assert pot.potential(q) == pytest.approx(0.5 * np.sum((q - goal) ** 2))


def test_paper_arm_potential():
    """§V-A: V = Σ 0.4 |q_i − q_g,i|^1.5."""
    goal = np.array([np.pi / 2, 0, 0, 0])
    pot = GoalPotential(goal, gain=0.4, power=1.5)
    q = np.zeros(4)
    assert pot.potential(q) == pytest.approx(0.4 * (np.pi / 2) ** 1.5)
    np.testing.assert_allclose(pot(q), [0.4 * 1.5 * (np.pi / 2) ** 0.5, 0, 0, 0])


def test_saturation():
    pot = GoalPotential(np.zeros(3), saturation=0.5)
    u = pot(np.array([10.0, -5.0, 1.0]))
    assert np.abs(u).max() == pytest.approx(0.5)
    np.testing.assert_allclose(u / np.linalg.norm(u), -np.array([10.0, -5.0, 1.0]) / np.linalg.norm([10, -5, 1]))
    np.testing.assert_allclose(pot(np.array([0.1, 0.0, 0.0])), [-0.1, 0, 0])  # below the limit: unchanged


def test_with_robot_uses_manifold_difference(get_robot):
    robot = get_robot("planar_4dof")
    goal = robot.q0 + 0.3
    pot = GoalPotential(goal, robot=robot)
    np.testing.assert_allclose(pot(robot.q0), [0.3] * 4)
    with pytest.raises(ValueError, match="goal"):
        GoalPotential(np.zeros(3), robot=robot)


def test_bad_arguments():
    with pytest.raises(ValueError, match="power"):
        GoalPotential(np.zeros(2), power=0.5)
    with pytest.raises(ValueError, match="gain"):
        GoalPotential(np.zeros(2), gain=0.0)
    with pytest.raises(ValueError, match="saturation"):
        GoalPotential(np.zeros(2), saturation=-1.0)
    with pytest.raises(ValueError, match="goal"):
        GoalPotential(np.array([np.nan, 0.0]))
