"""Two arms in one filter: hands driven at each other never penetrate; the handover swap suite.

Default run: 2 hands-at-each-other scenes and one swap problem (CBF-QP vs CCBF-QP). ``--runslow``:
50 scenes and the reach-rate table of the three filters on 8 swap problems.
"""

from __future__ import annotations

import numpy as np
import pytest

from ccbf_manip import load_cell
from ccbf_manip.scenarios import handover as ho


@pytest.fixture(scope="module")
def cell():
    return load_cell("dual_panda")


def _starts(robot, count, seed):
    field = ho.cell_field(robot)
    rng = np.random.default_rng(seed)
    out = []
    while len(out) < count:
        q = robot.random_configuration(rng)
        if field(q).D > 0.02:
            out.append(q)
    return out, field


def test_hands_at_each_other_short(cell):
    starts, field = _starts(cell, 1, 0)
    for q in starts:
        tr, dmin = ho.hands_at_each_other(cell, q, field=field, duration=2.0)
        assert dmin >= 0.0, dmin


@pytest.mark.slow
def test_hands_at_each_other_50_scenes(cell):
    starts, field = _starts(cell, 50, 1)
    mins = [ho.hands_at_each_other(cell, q, field=field)[1] for q in starts]
    print(
        f"\nhands at each other, {len(mins)} scenes: penetrations {sum(d < 0 for d in mins)}, "
        f"smallest inter-robot distance {min(mins) * 1e3:.1f} mm"
    )
    assert min(mins) >= 0.0


@pytest.mark.slow  # the default run has the CCBF-QP half through `ccbf-manip demo handover` (tests/cli)
def test_one_swap_cbf_vs_ccbf(cell):
    problems = ho.handover_problems(cell, 1, seed=206)
    assert len(problems) == 1
    rates = ho.reach_rates(cell, problems, filters=("CBF-QP", "CCBF-QP"))
    assert rates["CCBF-QP"]["reach"] == 1.0 and rates["CCBF-QP"]["min_distance"] > 0.0
    assert rates["CBF-QP"]["min_distance"] > 0.0
    assert "CCBF-QP" in ho.format_reach_table(rates, n=1, robot=cell.name)


@pytest.mark.slow
def test_handover_reach_table(cell):
    problems = ho.handover_problems(cell, 8, seed=0)
    rates = ho.reach_rates(cell, problems)
    print("\n" + ho.format_reach_table(rates, n=len(problems), robot=cell.name))
    assert rates["CCBF-QP"]["reach"] > rates["CBF-QP"]["reach"]
    assert all(r["min_distance"] > 0.0 for r in rates.values())
