"""Escape runner on a real 2-process dask LocalCluster, report and CLI."""

from __future__ import annotations

import json
import warnings

import pytest

from ccbf_manip.cli import main
from ccbf_manip.escape import report, runner

SMALL = {
    "robot": "point_2d",
    "suite": "clutter",
    "scenes": 3,
    "seed": 5,
    "duration": 6.0,
    "oracle_time": 3.0,  # a wall-clock budget: 0.5 s missed a solvable scene on a loaded machine
    "progress": False,
}


@pytest.fixture(autouse=True)
def _quiet():
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        yield


def test_results_independent_of_workers():
    one = runner.run_suite(workers=1, **SMALL)
    two = runner.run_suite(workers=2, **SMALL)
    local = runner.run_suite(workers=0, **SMALL)
    assert one.outcomes() == two.outcomes() == local.outcomes()
    assert len(one.outcomes()) == 3 * 3
    assert [s["spec"] for s in one.scenes] == [s["spec"] for s in two.scenes]
    assert [s["oracle"]["found"] for s in one.scenes] == [s["oracle"]["found"] for s in two.scenes]
    assert two.workers == 2


def test_summary_excludes_unsolvable_scenes():
    res = runner.run_suite(workers=0, controllers=("cbf",), **SMALL).to_dict()
    res["scenes"][0]["oracle"]["found"] = False  # as if OMPL had found no path for scene 0
    s = report.summarize(res)
    assert s["unsolvable"] == [0] and s["counted"] == 2
    assert s["controllers"]["cbf"]["n"] == 2
    c = s["controllers"]["cbf"]
    assert c["reached"] + c["stuck"] + c["timeout"] == pytest.approx(100.0)


def test_bad_arguments():
    with pytest.raises(ValueError, match="controllers must be"):
        runner.run_suite(robot="ur5", suite="single", scenes=1, controllers=("mpc",), workers=0)
    with pytest.raises(ValueError, match="robot must be one of"):
        runner.run_suite(robot="ur10", suite="single", scenes=1, workers=0)


def test_cli_tiny_suite(tmp_path, capsys):
    out_json, out_png = tmp_path / "r.json", tmp_path / "r.png"
    rc = main(
        [
            "escape",
            "--robot",
            "point_2d",
            "--suite",
            "single",
            "--scenes",
            "2",
            "--workers",
            "0",
            "--duration",
            "5",
            "--oracle-time",
            "0.5",
            "--quiet",
            "--json",
            str(out_json),
            "--plot",
            str(out_png),
        ]
    )
    assert rc == 0
    text = capsys.readouterr().out
    assert "CCBF-QP auto" in text and "OMPL RRT-Connect" in text
    data = json.loads(out_json.read_text())
    assert len(data["result"]["scenes"]) == 2 and len(data["result"]["rollouts"]) == 6
    assert out_png.stat().st_size > 1000
