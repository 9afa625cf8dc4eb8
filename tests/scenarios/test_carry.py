"""Carry demo and attached-box sweeps: the held box never penetrates; the same box invisible does.

The default run has a short sweep (4 + 4 scenes); ``--runslow`` runs 50 + 50 and prints the table.
"""

from __future__ import annotations

import pytest

from ccbf_manip import load_robot
from ccbf_manip.scenarios import carry as ca


@pytest.fixture()
def panda():
    return load_robot("panda")


def _check(rows, count):
    assert len(rows) == count
    # attached: the true smallest box distance (every pair queried, every step) stays >= 0
    assert all(r.attached_min >= 0.0 for r in rows), [r for r in rows if r.attached_min < 0]
    # the same box invisible to the filter collides in some scenes
    assert any(r.invisible_min < 0.0 for r in rows)


def test_attached_box_short_sweep(panda):
    rows = ca.attached_sweep(panda, 3, kind="obstacle", seed=0) + ca.attached_sweep(panda, 3, kind="self", seed=0)
    assert all(r.attached_min >= 0.0 for r in rows)
    assert any(r.invisible_min < 0.0 for r in rows)
    assert not panda.attached
    assert "invisible: hits" in ca.format_sweep(rows)
    # the same box as a plain obstacle: the hand holding it is already "in collision" with it
    assert all(r.plain_start < 0.0 for r in rows)


@pytest.mark.slow
@pytest.mark.parametrize("kind", ["obstacle", "self"])
def test_attached_box_sweep_50_scenes(panda, kind):
    rows = ca.attached_sweep(panda, 50, kind=kind, seed=100)
    print("\n" + ca.format_sweep(rows))
    _check(rows, 50)


@pytest.mark.slow  # the default run has it through `ccbf-manip demo carry` (tests/cli/test_cells.py)
def test_carry_demo_box_never_touches_and_blind_carry_hits_the_wall(panda):
    res = ca.carry(panda)
    assert res.ok, {k: t.status for k, t in res.phases.items()}
    assert res.box_min_distance > 0.0 and res.robot_min_distance > 0.0
    assert res.unattached_box_min_distance < 0.0  # planned with the box invisible: it goes through
    assert not panda.attached
