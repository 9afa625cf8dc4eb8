"""ccbf_manip.bench: the benchmark machinery runs (figures are printed, not asserted)."""

from __future__ import annotations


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
