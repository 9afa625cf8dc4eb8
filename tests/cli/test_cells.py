"""``ccbf-manip demo carry`` and ``demo handover`` headless (short horizons)."""

from __future__ import annotations

from ccbf_manip.cli import main


def test_demo_carry_headless_with_html(capsys, tmp_path):
    html = tmp_path / "carry.html"
    assert main(["demo", "carry", "--quiet", "--html", str(html)]) == 0
    out = capsys.readouterr().out
    assert "held box: smallest true distance" in out and "collides" in out
    assert out.count("reached") == 3
    assert html.stat().st_size > 10_000  # the viewer draws the held box as a robot visual: tests/test_attach.py


def test_demo_handover_headless_one_problem(capsys):
    assert main(["demo", "handover", "--problems", "1", "--circulation-only", "--quiet"]) == 0
    out = capsys.readouterr().out
    assert "handover suite — dual_panda, 1 swap problems" in out
    assert [line.split()[1] for line in out.splitlines() if line.startswith("CCBF-QP ")] == ["100%"]  # reached


def test_demo_list_names_the_cell_demos(capsys):
    assert main(["demo", "--list"]) == 0
    out = capsys.readouterr().out
    assert "carry" in out and "handover" in out
