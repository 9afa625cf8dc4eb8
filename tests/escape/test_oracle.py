"""OMPL solvability oracle (ccbf_manip.escape.oracle), on the real OMPL wheel."""

from __future__ import annotations

import math

from ccbf_manip.escape import oracle, suites


def _boxed_goal_spec() -> suites.SceneSpec:
    """The point robot; goal (1, 0) inside a closed square of four walls, start outside."""
    walls = []
    half, t = 0.35, 0.05
    for name, pos, size in (
        ("north", (1.0, half, 0.0), (2 * half + t, t, 2.0)),
        ("south", (1.0, -half, 0.0), (2 * half + t, t, 2.0)),
        ("east", (1.0 + half, 0.0, 0.0), (t, 2 * half + t, 2.0)),
        ("west", (1.0 - half, 0.0, 0.0), (t, 2 * half + t, 2.0)),
    ):
        walls.append({"type": "box", "name": name, "size": list(size), "position": list(pos)})
    return suites.SceneSpec("point_2d", "single", 0, 0, [-1.5, 0.2], [1.0, 0.0], walls, 10.0)


def test_finds_path_on_generated_scene():
    res = oracle.solvable(suites.generate_scene("point_2d", "single", seed=0, index=0), time_limit=2.0)
    assert res.start_valid and res.goal_valid
    assert res.found and res.time < 2.0
    assert math.isfinite(res.path_length) and res.path_length > 0


def test_reports_no_path_to_enclosed_goal():
    spec = _boxed_goal_spec()
    prob = suites.build_problem(spec)
    assert prob.field(prob.goal).D > 0 and prob.field(prob.start).D > 0  # both ends are free
    res = oracle.solvable(spec, time_limit=0.5)
    assert res.start_valid and res.goal_valid
    assert not res.found and math.isnan(res.path_length)
    assert res.checks > 100  # it did search


def test_open_box_is_solvable():
    spec = _boxed_goal_spec()
    spec.obstacles = [w for w in spec.obstacles if w["name"] != "west"]  # open the side facing the start
    assert oracle.solvable(spec, time_limit=2.0).found
