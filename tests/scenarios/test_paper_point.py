"""Paper Fig. 1 (point robot): the CCBF-QP reaches from more starts than the CBF-QP."""

from __future__ import annotations

import numpy as np
import pytest

from ccbf_manip.scenarios import point


@pytest.fixture(scope="module")
def sc():
    return point.scenario()


@pytest.fixture(scope="module")
def grids(sc):
    starts = point.start_grid(7, 6)  # x = -3..3 step 1, y = -2.5..2.5 step 1
    return {c: point.run_grid(sc, starts, c) for c in (False, True)}


def test_set_up_matches_the_paper(sc):
    assert sc.robot.nv == 2
    assert sc.field.m == 1 and sc.field.margin == 0.0  # D is the sphere–box distance itself
    assert sc.ccbf.box is None and sc.cbf.box is None  # Fig. 1 disregards A mu >= b
    np.testing.assert_allclose(sc.goal, [1.0, 0.0])
    # the goal is outside the circulation band: beta(D(goal)) < 0
    assert sc.ccbf.beta(sc.field(sc.goal).D) < 0


def test_ccbf_reaches_from_every_start_the_cbf_reaches_and_more(grids):
    cbf, ccbf = grids[False], grids[True]
    assert np.array_equal(cbf.free, ccbf.free)
    free = cbf.free
    assert free.sum() >= 35  # the grid is mostly collision-free
    missing = cbf.reached & ~ccbf.reached
    assert not missing.any(), f"CCBF misses starts the CBF reaches: {cbf.starts[missing].tolist()}"
    gained = ccbf.reached & ~cbf.reached
    assert gained.sum() >= 3, "the CCBF should reach from strictly more starts (the basin behind the obstacle)"
    # the CBF failures are spurious equilibria (stuck), not timeouts
    assert all(s in ("reached", "stuck") for s, f in zip(cbf.status, free) if f)
    assert ccbf.fraction() == 1.0
    assert cbf.fraction() < 0.95


def test_no_trajectory_enters_the_obstacle(grids, sc):
    for res in grids.values():
        for path, _st in zip(res.paths, res.status):
            if path is None:
                continue
            D = np.array([sc.field(q).D for q in path[:: max(1, len(path) // 50)]])
            assert D.min() > -1e-3
        assert np.nanmin(res.min_D) > -1e-3  # explicit Euler, dt = 0.05 s: O(dt^2) at most


def test_spurious_point_is_on_the_left_face_and_circulation_removes_it(grids, sc):
    sp = point.spurious_points(grids[False])
    assert sp.shape[0] >= 1
    x_face = -point.OBSTACLE_SIZE[0] / 2
    for p in sp:
        assert x_face - 0.05 < p[0] < x_face and abs(p[1]) < 0.05
    p = sp[0]
    u_cbf, _ = sc.cbf.filter(p, sc.nominal(p))
    u_ccbf, info = sc.ccbf.filter(p, sc.nominal(p))
    assert np.linalg.norm(u_cbf) < 1e-2
    assert np.linalg.norm(u_ccbf) > 0.3 and info.active["circulation"]
    assert len(point.spurious_points(grids[True])) == 0


def test_runs_do_not_depend_on_the_previous_run(sc):
    """Regression: a warm-started QP must not return the previous run's stale solution."""
    fresh = point.scenario().run(False, q0=np.array([-2.0, 0.0]), duration=3.0)
    sc.run(False, q0=np.array([-3.0, 0.0]))  # ends stuck at the spurious point, barrier active
    after = sc.run(False, q0=np.array([-2.0, 0.0]), duration=3.0)
    np.testing.assert_allclose(after.q, fresh.q, atol=1e-6)
    assert after.q[-1, 0] > -1.0  # it moved towards the obstacle
