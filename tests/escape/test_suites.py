"""Escape suites: seeded, reproducible, valid scenes (ccbf_manip.escape.suites)."""

from __future__ import annotations

import json
import warnings

import pytest

from ccbf_manip.escape import suites as S
from ccbf_manip.exceptions import ConfigurationError

FAST = ["point_2d", "planar_4dof", "ur5"]
SLOW = ["panda", "z1", "xarm7", "kinova"]


@pytest.fixture(autouse=True)
def _quiet():
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        yield


def _check_valid(spec: S.SceneSpec) -> None:
    prob = S.build_problem(spec)
    ev_s, ev_g = prob.field(prob.start), prob.field(prob.goal)
    # D > 0 means every pair is more than the 2 cm clearance apart (δ = h ln m + 0.02)
    assert ev_s.D >= S.START_MIN_D and ev_g.D >= S.GOAL_MIN_D
    assert ev_s.min_distance > S.CLEARANCE and ev_g.min_distance > S.CLEARANCE
    assert (prob.start >= prob.robot.lower - 1e-9).all() and (prob.start <= prob.robot.upper + 1e-9).all()
    assert S.straight_path_min_D(prob.field, prob.start, prob.goal) < 0.0  # the straight path collides
    assert len(spec.obstacles) == {"single": 1, "clutter": 3, "passage": 2}.get(spec.suite, len(spec.obstacles))


@pytest.mark.parametrize("robot", FAST)
@pytest.mark.parametrize("suite", sorted(S.SUITES))
def test_scenes_valid_and_deterministic(robot, suite):
    a = S.generate_suite(robot, suite, 2, seed=3)
    b = S.generate_suite(robot, suite, 2, seed=3)
    assert [s.to_dict() for s in a] == [s.to_dict() for s in b]
    for spec in a:
        _check_valid(spec)


@pytest.mark.slow
@pytest.mark.parametrize("robot", SLOW)
@pytest.mark.parametrize("suite", sorted(S.SUITES))
def test_scenes_valid_slow_robots(robot, suite):
    for spec in S.generate_suite(robot, suite, 2, seed=1):
        _check_valid(spec)


def test_scene_depends_only_on_seed_and_index():
    suite = S.generate_suite("point_2d", "clutter", 4, seed=7)
    assert S.generate_scene("point_2d", "clutter", seed=7, index=3).to_dict() == suite[3].to_dict()
    other = S.generate_scene("point_2d", "clutter", seed=8, index=3)
    assert other.start != suite[3].start
    assert suite[0].start != suite[1].start


def test_spec_is_plain_data():
    spec = S.generate_scene("ur5", "shelf", seed=0, index=0)
    text = json.dumps(spec.to_dict())  # numbers and strings only
    back = S.SceneSpec.from_dict(json.loads(text))
    assert back == spec
    assert back.key == "ur5/shelf/0/0"


def test_bad_arguments():
    with pytest.raises(ConfigurationError, match="robot must be one of"):
        S.generate_scene("ur10", "single")
    with pytest.raises(ConfigurationError, match="suite must be one of"):
        S.generate_scene("ur5", "maze")
    with pytest.raises(ValueError, match="scenes must be >= 1"):
        S.generate_suite("ur5", "single", 0)
