"""Look-ahead rollouts (ccbf_manip.control.lookahead): moving obstacles are predicted, then restored."""

from __future__ import annotations

import numpy as np
import pinocchio as pin

import ccbf_manip as cm
from ccbf_manip.control.lookahead import Lookahead


def _setup(get_robot, velocity):
    robot = get_robot("point_2d")
    ball = cm.Sphere("ball", radius=0.3, pose=pin.SE3(np.eye(3), np.array([1.0, 0.05, 0.0])), velocity=velocity)
    field = cm.DistanceField(robot, cm.Scene([ball]))
    goal = np.array([2.0, 0.0])
    ctrl = cm.CCBFController(field, omega=cm.default_omega(2), goal=goal)
    return robot, field, goal, ctrl


def test_rollouts_see_the_obstacle_move_and_the_scene_is_restored(get_robot):
    robot, field, goal, ctrl = _setup(get_robot, [0.0, 0.5, 0.0])
    seen = []

    def nominal(q):
        seen.append(field.scene["ball"].pose.translation[1])
        return goal - q

    la = Lookahead(nominal, lambda q: 0.5 * float(np.sum((q - goal) ** 2)), horizon=1.0)
    la.bind(ctrl)
    la.score(np.zeros(2), cm.default_omega(2))
    # the ball is advanced at 0.5 m/s during the rollout: y(t) = 0.05 + 0.5 t
    assert np.isclose(seen[0], 0.05) and np.isclose(seen[50], 0.05 + 0.5 * 0.5, atol=1e-9)
    assert np.allclose(field.scene["ball"].pose.translation, [1.0, 0.05, 0.0])
    assert np.allclose(field.scene["ball"].velocity[:3], [0.0, 0.5, 0.0])


def test_static_picture_when_switched_off_or_at_rest(get_robot):
    for velocity, predict in (([0.0, 0.5, 0.0], False), ([0.0, 0.0, 0.0], True)):
        robot, field, goal, ctrl = _setup(get_robot, velocity)
        seen = []

        def nominal(q, field=field, seen=seen, goal=goal):
            seen.append(field.scene["ball"].pose.translation[1])
            return goal - q

        la = Lookahead(
            nominal, lambda q, goal=goal: float(np.sum((q - goal) ** 2)), horizon=0.5, predict_obstacles=predict
        )
        la.bind(ctrl)
        la.score(np.zeros(2), cm.default_omega(2))
        assert np.allclose(seen, 0.05)


def test_prediction_changes_the_score(get_robot):
    """A ball that will move off the straight line makes the straight side cheaper."""
    scores = []
    for predict in (False, True):
        robot, field, goal, ctrl = _setup(get_robot, [0.0, 1.0, 0.0])
        la = Lookahead(
            lambda q, goal=goal: goal - q,
            lambda q, goal=goal: 0.5 * float(np.sum((q - goal) ** 2)),
            horizon=3.0,
            predict_obstacles=predict,
        )
        la.bind(ctrl)
        scores.append(la.score(np.zeros(2), cm.default_omega(2)))
    assert scores[1] < scores[0]
