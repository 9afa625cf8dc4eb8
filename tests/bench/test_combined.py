"""The combined-model benchmark runs and prints its table (figures are not asserted: machine speed)."""

from __future__ import annotations

import pytest

from ccbf_manip.bench.combined import main


@pytest.mark.slow  # loading the cell and both arms is most of its ~25 s
def test_combined_benchmark_prints_cell_vs_sum(capsys):
    r = main(["--steps", "20", "--warmup", "5"])
    out = capsys.readouterr().out
    assert "ratio median(cell) / median(A + B)" in out
    assert r["n"] == 14 and r["pairs_cell"] > sum(r["pairs_arms"])
    assert r["cell_median"] > 0 and r["sum_median"] > 0 and sum(r["statuses"].values()) == 20
