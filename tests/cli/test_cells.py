"""``ccbf-manip demo carry`` and ``demo handover`` headless (short horizons)."""

from __future__ import annotations

from ccbf_manip.cli import main


def test_demo_carry_headless(capsys):
    assert main(["demo", "carry", "--quiet"]) == 0
    out = capsys.readouterr().out
    assert "held box: smallest true distance" in out and "collides" in out
    assert out.count("reached") == 3


def test_demo_handover_headless_one_problem(capsys):
    assert main(["demo", "handover", "--problems", "1", "--circulation-only", "--quiet"]) == 0
    out = capsys.readouterr().out
    assert "handover suite — dual_panda, 1 swap problems" in out and "CCBF-QP" in out


def test_demo_list_names_the_cell_demos(capsys):
    assert main(["demo", "--list"]) == 0
    out = capsys.readouterr().out
    assert "carry" in out and "handover" in out
