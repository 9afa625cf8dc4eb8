"""The dodge demo: a ball at 0.6 m/s thrown at the panda's hand, u_d = 0, dt = 5 ms.

With the velocity term (time-varying barrier row) both filters keep min distance > 0; the
same runs without it (the paper's quasi-static row) penetrate.
"""

from __future__ import annotations

import pytest

from ccbf_manip.scenarios import dodge as dg


@pytest.fixture(scope="module")
def setup(get_robot):
    return dg.DodgeSetup.panda(get_robot("panda"))


@pytest.fixture(scope="module")
def runs(setup):
    return dg.compare(speed=0.6, direction="front", setup=setup)


def test_velocity_term_avoids_the_ball_the_quasi_static_filter_is_hit(runs):
    out = {label: dg.outcome(tr) for label, tr in runs.items()}
    for with_term in ("CBF-QP + dD/dt", "CCBF-QP + dD/dt"):
        assert out[with_term]["min_distance"] > 0.0 and not out[with_term]["penetrated"]
    for without in ("CBF-QP, quasi-static", "CCBF-QP, quasi-static"):
        assert out[without]["penetrated"]
    tr = runs["CBF-QP + dD/dt"]
    assert tr.t[1] == pytest.approx(0.005)  # dt (the guarded step may halve a step near contact)
    assert len(tr.obstacle_poses) == len(tr.t)
    table = dg.format_table(runs)
    assert "CCBF-QP + dD/dt" in table and "yes" in table and "no" in table


def test_absorbable_speed_is_the_box_speed_of_the_closest_pair(setup):
    v = dg.absorbable_speed(setup, "front")
    # the panda's URDF box (≤ 2.61 rad/s) at a reach of ≲ 0.6 m: between 0.6 and 6 m/s
    assert 0.6 < v < 6.0


def test_bad_arguments(setup):
    with pytest.raises(ValueError, match="direction"):
        dg.dodge(direction="sideways", setup=setup)
    with pytest.raises(ValueError, match="speed"):
        dg.dodge(speed=0.0, setup=setup)
    with pytest.raises(ValueError, match="nominal"):
        dg.dodge(nominal="run", setup=setup)
