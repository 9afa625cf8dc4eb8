"""MotionBenchMaker runner (ccbf_manip.escape.mbm, mbm_report, geometry_check) and ``ccbf-manip mbm``."""

from __future__ import annotations

import json
import math
import shutil
from pathlib import Path

import numpy as np
import pytest

from ccbf_manip.escape import mbm, mbm_report

MBM = Path(__file__).resolve().parents[3] / "shared" / "mbm"
if not MBM.is_dir():
    MBM = Path("/work/shared/mbm")
needs_mbm = pytest.mark.skipif(not MBM.is_dir(), reason="MotionBenchMaker development split not available")


def test_parse_problems():
    assert mbm.parse_problems("1-3,7, 9-10") == [1, 2, 3, 7, 9, 10]
    for bad in ("", "3-1", "a", "0-2"):
        with pytest.raises(ValueError, match="problems"):
            mbm.parse_problems(bad)


def test_scenario_names_drop_a_shared_suffix(tmp_path):
    folders = [tmp_path / "box_panda", tmp_path / "cage_panda"]
    assert list(mbm._scenario_names(folders).values()) == ["box", "cage"]
    mixed = [tmp_path / "box_panda", tmp_path / "cage"]
    assert list(mbm._scenario_names(mixed).values()) == ["box_panda", "cage"]


def test_discover_errors(tmp_path):
    with pytest.raises(FileNotFoundError):
        mbm.discover(tmp_path / "missing", urdf="r.urdf")
    with pytest.raises(FileNotFoundError, match="URDF not found"):
        mbm.discover(tmp_path, urdf=tmp_path / "r.urdf")
    (tmp_path / "r.urdf").write_text("<robot name='r'/>")
    urdf = tmp_path / "r.urdf"
    with pytest.raises(ValueError, match="no scenario folders"):
        mbm.discover(tmp_path, urdf=urdf)
    (tmp_path / "box_x").mkdir()
    (tmp_path / "box_x" / "scene0001.yaml").write_text("world: {}\n")
    with pytest.raises(FileNotFoundError, match="no matching request"):
        mbm.discover(tmp_path, urdf=urdf)
    (tmp_path / "box_x" / "request0001.yaml").write_text("{}\n")
    with pytest.raises(ValueError, match="unknown scenarios"):
        mbm.discover(tmp_path, urdf=urdf, scenarios=["cage"])
    with pytest.raises(ValueError, match="no problems selected"):
        mbm.discover(tmp_path, urdf=urdf, problems=[2])
    (spec,) = mbm.discover(tmp_path, urdf=urdf)
    assert (spec.scenario, spec.problem, spec.key) == ("box_x", 1, "box_x/0001")


def test_summary_statistics():
    runs = [
        {
            "scenario": "a",
            "controller": "cbf",
            "success": s,
            "collided": False,
            "joint_limit_violation": False,
            "time_to_goal": t,
            "path_length": 1.0,
            "wall_s": 1.0,
        }
        for s, t in ((True, 1.0), (True, 3.0), (False, None))
    ]
    plans = [{"spec": {"scenario": "a"}, "oracle": {"found": True, "time": 0.5, "path_length": 2.0}}]
    s = mbm_report.summarize({"controllers": ["cbf"], "runs": runs, "plans": plans})
    g = s["overall"]["cbf"]
    assert math.isclose(g["success"], 200 / 3) and g["time_to_goal"]["n"] == 2
    assert g["time_to_goal"]["mean"] == 2.0 and g["time_to_goal"]["median"] == 2.0
    assert s["a"]["rrt_connect"]["success"] == 100.0
    table = mbm_report.format_table({"controllers": ["cbf"], "runs": runs, "plans": plans}, summary=s)
    assert "| overall | CBF-QP | 3 | 66.7 |" in table and "2.00 ± 1.00" in table


@pytest.fixture(scope="module")
def ur5_problem():
    d = MBM / "ur5"
    (spec,) = mbm.discover(
        d / "problems",
        urdf=d / "ur5.urdf",
        srdf=d / "ur5.srdf",
        package_dirs=[d],
        problems=[1],
        scenarios=["table_under_pick"],
    )
    return mbm.build(spec)


@needs_mbm
def test_true_geometry_check_and_phantom_pairs(ur5_problem):
    """The ur5 forearm hull overlaps wrist 2 at the start; the triangle meshes do not touch."""
    p = ur5_problem
    hull, true = p.check.distances(p.start)
    k = int(np.argmin(hull))
    assert p.check.label(k) == "forearm_link | wrist_2_link"
    assert hull[k] < 0 < true[k]
    assert np.all(true >= hull - 1e-9)  # a hull contains its mesh
    # reported, and kept in the filter's field (no pair is dropped)
    assert ("forearm_link", "wrist_2_link") in p.params.phantom_pairs
    assert any("forearm" in lab and "wrist_2" in lab for lab in p.field.labels)
    assert p.params.D_start < 0


@needs_mbm
def test_benchmark_wide_settings_give_a_reachable_goal():
    """One smoothing for every problem (δ = h ln m) and the library's goal-aware default β."""
    d = MBM / "panda"
    specs = mbm.discover(
        d / "problems", urdf=d / "panda.urdf", srdf=d / "panda.srdf", package_dirs=[d], problems=[1], scenarios=["box"]
    )
    p = mbm.build(specs[0])
    assert p.params.smoothing == mbm.SMOOTHING
    assert math.isclose(p.params.margin, mbm.SMOOTHING * math.log(p.field.m) + mbm.CLEARANCE)
    assert p.params.D_goal > 0 and p.params.D_start > 0 and not p.params.phantom_pairs
    ctrl = mbm._controller("ccbf", p)
    ctrl.check_assumptions(goal=p.goal)  # β(D(q_g)) < 0 and β(0) < r with the defaults
    assert 0 < mbm.plan_clearance(p) <= p.params.margin + mbm.PLAN_EXTRA


@needs_mbm
@pytest.mark.slow
def test_cli_end_to_end(tmp_path, capsys):
    """``ccbf-manip mbm`` on a handful of problems: table, plot, one JSON record per run."""
    from ccbf_manip.cli import main

    d = MBM / "panda"
    root = tmp_path / "problems"
    for sc in ("box_panda", "table_pick_panda"):
        (root / sc).mkdir(parents=True)
        for f in ("scene0001.yaml", "request0001.yaml"):
            shutil.copy(d / "problems" / sc / f, root / sc / f)
    out, png = tmp_path / "out.json", tmp_path / "out.png"
    argv = ["mbm", str(root), "--robot", str(d / "panda.urdf"), "--srdf", str(d / "panda.srdf")]
    argv += ["--package-dir", str(d), "--controllers", "cbf,auto,planned", "--workers", "0", "--quiet"]
    argv += ["--duration", "20", "--json", str(out), "--plot", str(png)]
    assert main(argv) == 0
    text = capsys.readouterr().out
    assert "| overall | CBF-QP | 2 |" in text and "OMPL RRT-Connect alone" in text
    data = json.loads(out.read_text())
    assert len(data["records"]) == 2 * 3
    for r in data["records"]:
        assert set(mbm_report.RECORD_KEYS) <= set(r)
        assert r["joint_limit_violation"] is False
    # box 1 `auto` collided before the guard rows (docs/mbm.md, "Collisions": the filter's own D
    # went below 0 while circulating, and one pair with it); with them no run collides
    collided = {(r["scenario"], r["controller"]) for r in data["records"] if r["collided"]}
    assert collided == set()
    assert png.stat().st_size > 0
    assert main(["mbm", str(root), "--robot", str(d / "panda.urdf"), "--controllers", "nope"]) == 2


def test_two_stage_in_process_reports_every_result():
    from ccbf_manip.escape.runner import run_two_stage

    seen = []
    first = [(lambda x: {"x": x}, (i,), f"a{i}") for i in range(3)]
    done, rows = run_two_stage(
        first,
        lambda v: [(lambda y: y * 10, (v["x"],), f"b{v['x']}")],
        workers=0,
        on_result=lambda stage, value: seen.append((stage, value)),
    )
    assert [d["x"] for d in done] == [0, 1, 2] and rows == [0, 10, 20]
    assert seen[:2] == [(1, {"x": 0}), (2, 0)] and len(seen) == 6
