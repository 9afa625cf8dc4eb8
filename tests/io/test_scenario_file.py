"""Tests for :mod:`ccbf_manip.io.scenario_file` (through its re-export in :mod:`ccbf_manip.scenarios.demos`)."""

from __future__ import annotations

import pytest

from ccbf_manip.exceptions import SceneFormatError
from ccbf_manip.scenarios import demos


def test_load_scenario_errors(tmp_path):
    base = demos.demo_path("ur5_pillar").read_text()
    bad = tmp_path / "bad.toml"
    bad.write_text(base.replace("[controller]", "[controller]\nfoo = 1"))
    with pytest.raises(demos.ScenarioFormatError, match=r"\[controller\] foo: unknown key"):
        demos.load_scenario(bad)
    bad.write_text(base.replace("q = [1.0, -1.2, 1.5, -1.9, -1.57, 0.0]", "q = [1.0, 2.0]"))
    with pytest.raises(demos.ScenarioFormatError, match=r"\[start\] q: must be a list of 6"):
        demos.load_scenario(bad)
    bad.write_text(base.replace("[goal]", "[gaol]"))
    with pytest.raises(demos.ScenarioFormatError, match=r"unknown section \[gaol\]"):
        demos.load_scenario(bad)
    bad.write_text(base.replace("beta = [0.5, 10.0]", "beta = [0.5, 1.0]"))
    with pytest.raises(ValueError, match=r"beta\(D\(q_goal\)\)"):  # β(D(q_g)) < 0 is checked
        demos.load_scenario(bad)
    with pytest.raises(KeyError, match="unknown demo"):
        demos.load_demo("nope")


def test_load_scenario_from_mapping_and_overrides():
    sc = demos.load_scenario(
        {
            "robot": {"name": "planar_4dof"},
            "start": {"q": [0.0, 0.0, 0.0, 0.0]},
            "goal": {"q": [1.5, 0.0, 0.0, 0.0]},
            "field": {"smoothing": 0.04, "margin": 0.15, "self_collision": False},
            "controller": {"beta": [0.6, 2.25], "velocity_limit": 1.0, "omega_pairs": [[0, 2], [1, 3]]},
            "obstacle": [{"type": "cylinder", "name": "c", "radius": 0.5, "length": 1.0, "position": [1.5, 1.3, 0.0]}],
        },
        simulation__duration=1.0,
    )
    assert sc.field.margin == 0.15 and sc.duration == 1.0
    assert sc.ccbf.omega[0, 2] == 1.0 and sc.ccbf.omega[2, 0] == -1.0
    tr = sc.run(True)
    assert tr.meta["label"] == "CCBF-QP" and tr.t[-1] <= 1.0 + 1e-9


SCENARIO = """\
[demo]
name = "mine"
[robot]
name = "planar_4dof"
[start]
q = [0.0, 0.0, 0.0, 0.0]
[goal]
q = [1.5707963, 0.0, 0.0, 0.0]
[field]
smoothing = 0.04
margin = 0.15
self_collision = false
[controller]
alpha = 0.5
beta = [0.6, 2.25]
velocity_limit = 1.0
[nominal]
gain = 0.4
[simulation]
duration = 3.0
[viewer]
frame = "tip"
[[obstacle]]
type = "cylinder"
name = "circle"
radius = 0.5
length = 1.0
position = [1.5, 1.3, 0.0]
"""


def _line_of(text: str, needle: str) -> int:
    return next(i for i, line in enumerate(text.splitlines(), start=1) if needle in line)


@pytest.mark.parametrize(
    "old, new, section, key, message",
    [
        ('name = "mine"', "name = 3", "demo", "name", "must be a string, got 3"),
        ('name = "planar_4dof"', "name = 4", "robot", "name", "must be a string, got 4"),
        ("q = [0.0, 0.0, 0.0, 0.0]", 'q = "zero"', "start", "q", "must be a list of numbers, got 'zero'"),
        (
            "q = [1.5707963, 0.0, 0.0, 0.0]",
            "q = [1.0, 0.0, 0.0, true]",
            "goal",
            "q",
            "must be a list of numbers, got [1.0, 0.0, 0.0, True]",
        ),
        ("smoothing = 0.04", 'smoothing = "0.04"', "field", "smoothing", "must be a number, got '0.04'"),
        ("margin = 0.15", 'margin = "0.15"', "field", "margin", "must be a number, got '0.15'"),
        ("self_collision = false", 'self_collision = "no"', "field", "self_collision", "must be true or false"),
        ("alpha = 0.5", 'alpha = "fast"', "controller", "alpha", "must be a number, got 'fast'"),
        ("beta = [0.6, 2.25]", 'beta = "steep"', "controller", "beta", "must be [a, b]"),
        ("velocity_limit = 1.0", 'velocity_limit = "fast"', "controller", "velocity_limit", "must be a number"),
        ("gain = 0.4", "gain = [0.4]", "nominal", "gain", "must be a number, got [0.4]"),
        ("duration = 3.0", 'duration = "3 s"', "simulation", "duration", "must be a number, got '3 s'"),
        ('frame = "tip"', "frame = 7", "viewer", "frame", "must be a string, got 7"),
    ],
)
def test_wrong_type_in_a_section_reports_the_line(tmp_path, old, new, section, key, message):
    text = SCENARIO.replace(old, new)
    path = tmp_path / "scenario.toml"
    path.write_text(text)
    line = _line_of(text, new)
    with pytest.raises(demos.ScenarioFormatError) as info:
        demos.load_scenario(path)
    err = info.value
    assert str(err).startswith(f"{path}, line {line}: [{section}] {key}: "), str(err)
    assert message in str(err)
    assert err.line == line and err.key == key and err.path == path


def test_wrong_type_in_an_obstacle_of_a_scenario_reports_the_line(tmp_path):
    text = SCENARIO.replace("radius = 0.5", 'radius = "half"')
    path = tmp_path / "scenario.toml"
    path.write_text(text)
    line = _line_of(text, 'radius = "half"')
    with pytest.raises(SceneFormatError) as info:
        demos.load_scenario(path)
    assert str(info.value).startswith(
        f"{path}, line {line}: obstacle 'circle' (entry #1): key 'radius' must be a number"
    )
    assert info.value.line == line


def test_unknown_key_and_section_report_the_line(tmp_path):
    path = tmp_path / "scenario.toml"
    text = SCENARIO.replace("[nominal]", "[nominal]\nspeed = 3") + "\n[gaol]\nq = [0, 0, 0, 0]\n"
    path.write_text(text)
    with pytest.raises(demos.ScenarioFormatError, match=rf"line {_line_of(text, 'speed = 3')}: \[nominal\] speed"):
        demos.load_scenario(path)
    text = SCENARIO + "\n[gaol]\nq = [0, 0, 0, 0]\n"
    path.write_text(text)
    with pytest.raises(demos.ScenarioFormatError, match=rf"line {_line_of(text, '[gaol]')}: unknown section \[gaol\]"):
        demos.load_scenario(path)


def test_overridden_and_mapping_values_have_no_line(tmp_path):
    path = tmp_path / "scenario.toml"
    path.write_text(SCENARIO)
    with pytest.raises(demos.ScenarioFormatError, match=rf"^{path}: \[field\] smoothing: must be a number") as info:
        demos.load_scenario(path, field__smoothing="big")
    assert info.value.line is None
    with pytest.raises(demos.ScenarioFormatError, match=r"^<scenario>: \[field\] squared: must be true or false"):
        demos.load_scenario(
            {
                "robot": {"name": "planar_4dof"},
                "start": {"q": [0] * 4},
                "goal": {"q": [1, 0, 0, 0]},
                "field": {"squared": 1},
            }
        )


def test_robot_base_and_grippers_keys(tmp_path):
    """[robot] base = "free" floats the robot (nq = 7 + joints); a bad value names the key."""
    base = demos.demo_path("ur5_pillar").read_text()
    path = tmp_path / "free.toml"
    path.write_text(base.replace('name = "ur5"', 'name = "ur5"\nbase = "free"', 1))
    with pytest.raises(demos.ScenarioFormatError, match=r"\[start\] q: must be a list of 13"):
        demos.load_scenario(path)  # the start is written for the fixed base: the file says what to fix
    path.write_text(base.replace('name = "ur5"', 'name = "ur5"\nbase = "wheels"', 1))
    with pytest.raises(demos.ScenarioFormatError, match=r"\[robot\] base: base must be 'fixed', 'free' or 'planar'"):
        demos.load_scenario(path)
    path.write_text(base.replace('name = "ur5"', 'name = "ur5"\ngrippers = "free"', 1))
    assert demos.load_scenario(path).robot.nv == 6
