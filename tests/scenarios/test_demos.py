"""The example-robot-data demos, headless: the plain CBF-QP stops at a spurious equilibrium,
the CCBF-QP reaches the goal — from the demo's start and from a perturbed one — and the
"filter any velocity" teleoperation loop keeps the robot out of the obstacles."""

from __future__ import annotations

import numpy as np
import pytest

from ccbf_manip.scenarios import demos


@pytest.fixture(scope="module", params=sorted(demos.DEMOS))
def scenario(request):
    return demos.load_demo(request.param)


def _check_outcomes(runs, sc):
    cbf, ccbf = runs["CBF-QP"], runs["CCBF-QP"]
    assert cbf.status == "stuck", f"{sc.name}: CBF-QP {cbf.summary()}"
    assert cbf.final_error > 0.5  # stopped far from the goal
    assert ccbf.status == "reached", f"{sc.name}: CCBF-QP {ccbf.summary()}"
    assert ccbf.time_to_goal < sc.duration
    for tr in (cbf, ccbf):
        assert np.min(tr.D) > -1e-6  # the barrier holds
        assert np.min(tr.min_distance) > 0.015  # clearance 2 cm (minus the softmin slack)
        assert set(tr.filter_status) <= {"ok", "tangent_degenerate"}
    # both runs pressed against the obstacle, not just a joint limit
    obstacle = sc.scene.names[0]
    assert any(lab.endswith(f"| {obstacle}") for lab in cbf.closest)
    assert any(lab.endswith(f"| {obstacle}") for lab in ccbf.closest)


def test_cbf_stuck_ccbf_reaches(scenario):
    runs = demos.compare(scenario)
    _check_outcomes(runs, scenario)


def test_outcomes_hold_from_a_perturbed_start(scenario):
    rows = demos.robustness(scenario, n=1, amplitude=0.15, seed=7)
    assert rows[0]["CBF-QP"]["status"] == "stuck"
    assert rows[0]["CCBF-QP"]["status"] == "reached"


def test_demo_parameters_satisfy_assumption_1(scenario):
    a, b = scenario.notes["beta"]
    assert 0 < a < scenario.ccbf.radius  # β(0) < r
    assert a - b * scenario.notes["D_goal"] < 0  # β(D(q_g)) < 0
    assert scenario.notes["D_start"] > 0 and scenario.notes["D_goal"] > 0
    if scenario.robot.nv % 2:  # odd n: Ω has a kernel (paper §IV-C)
        assert np.linalg.matrix_rank(scenario.ccbf.omega) == scenario.robot.nv - 1


def test_teleop_filter_any_velocity():
    res = demos.teleop(duration=12.0)
    tr = res.trajectory
    assert len(tr.t) == 1201 and res.rate == 100.0
    assert np.min(tr.min_distance) > 0.015  # the operator drives through the crate; the filter does not
    assert np.min(tr.D) > -1e-3
    du = np.linalg.norm(tr.u - tr.u_nominal, axis=1)
    assert 0.2 < res.modified < 0.9 and du.max() > 0.1  # it intervened, but not all the time
    assert any("crate" in lab for lab in tr.closest)
    poses = tr.meta["obstacle_poses"]
    assert len(poses) == len(tr.t) and not np.allclose(poses[0]["ball"], poses[-300]["ball"])


def test_teleop_paced_runs_at_its_rate():
    res = demos.teleop(duration=1.0, realtime=True)
    assert res.paced and len(res.trajectory.t) == 101
    assert 80.0 <= res.achieved_rate <= 105.0  # behaviour, not a benchmark (headless unpaced: ~1000-2000 Hz)
    assert res.max_step_time <= res.max_loop_time < 1.0  # the whole step includes the filter call
    assert not demos.teleop(duration=0.2).paced  # no viewer: unpaced by default
