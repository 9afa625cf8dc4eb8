"""ccbf_manip.bench: the benchmark machinery runs (figures are printed, not asserted)."""

from __future__ import annotations

import pytest


def test_bench_runs(capsys):
    """``python -m ccbf_manip.bench`` machinery on a small case (figures are not asserted)."""
    from ccbf_manip import bench

    out = bench.main(["--robot", "planar_4dof", "--steps", "60", "--warmup", "5"])
    text = capsys.readouterr().out
    assert "ratio median(filter) / median(floor)" in text and "computeDistances" in text
    assert out["steps"] == 60 and out["ratio"] > 0
    for key in ("filter", "evaluate", "qp", "rest", "floor", "kin", "place", "dist", "floor_qp"):
        assert out[key]["median"] <= out[key]["p95"] <= out[key]["p99"]
    assert out["min_distance"] > 0


def test_scaling_bench_runs(capsys):
    """``--obstacles`` (bench.scale) prints pairs, pairs queried and the ratios per K."""
    from ccbf_manip import bench

    bench.main(["--obstacles", "2", "--steps", "30", "--warmup", "5"])
    out = capsys.readouterr().out
    assert "queried" in out and "f/floor" in out


def test_bench_hz_prints_rates(capsys):
    """``--hz`` adds the loop rates (mean and worst case) beside the percentiles."""
    from ccbf_manip import bench

    out = bench.main(["--robot", "planar_4dof", "--steps", "40", "--warmup", "5", "--hz"])
    text = capsys.readouterr().out
    assert "worst case" in text and "mean" in text
    hz = out["hz"]["filter"]
    assert hz["worst_hz"] <= hz["p99_hz"] and hz["worst_hz"] <= hz["mean_hz"]
    bench.main(["--obstacles", "2", "--steps", "30", "--warmup", "5", "--hz"])
    assert "K = 2 filter: mean" in capsys.readouterr().out


@pytest.mark.slow
def test_against_compares_two_checkouts(capsys):
    """``bench.against`` times both checkouts in alternating processes (here: this one twice)."""
    from pathlib import Path

    from ccbf_manip.bench import against

    root = Path(against.__file__).resolve().parents[2]
    out = against.main([str(root), "--steps", "20", "--reps", "1", "--no-self-collision"])
    text = capsys.readouterr().out
    assert "ratio this/other" in text
    for name in ("this", "other"):
        f = out[0][name]
        assert f["median"] <= f["p99"] <= f["max"] and f["worst_hz"] <= f["mean_hz"]


def test_lift_bench_runs(capsys):
    """``--lift`` (bench.lift) times the filter with the plateau lift on and off and prints the ratio."""
    from ccbf_manip import bench

    out = bench.main(["--lift", "--obstacles", "3", "--steps", "40", "--warmup", "5", "--block", "10"])
    text = capsys.readouterr().out
    assert "on/off (median)" in text and "machine speed" in text
    (run,) = out["runs"]
    assert run["lifted"] >= 1 and run["pairs"] > run["lifted"] and run["ratio"] > 0
    for side in ("on", "off"):
        assert run[side]["median"] <= run[side]["p95"] <= run[side]["p99"]
