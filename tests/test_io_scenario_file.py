"""Tests for :mod:`ccbf_manip.io.scenario_file` (through its re-export in :mod:`ccbf_manip.scenarios.demos`)."""

from __future__ import annotations

import pytest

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
