"""Goals on joint limits on the corpus arms: ``goal_limits="rows"`` against ``"terms"``.

Per arm (the harness's recipe SRDF, self-collision, no obstacles): 6 random collision-free goals
with one or two joints set to a limit, starts drawn free, the default controller, 20 s runs.
Counts per mode: built without a ``GoalWarning``, limit rows used, reached, limit violations,
penetrations (the independent :class:`~corpus_checks.Truth` check every 5th step).

    python tests/corpus/limit_goals.py [--robots a,b] [--mode rows|terms] [--out limit_goals.json]
"""

from __future__ import annotations

import argparse
import json
import time
import warnings
from pathlib import Path

import harness
import numpy as np
from corpus_checks import Truth

ARMS = {"arm", "arm+gripper"}
KEYS = ("runs", "built_clean", "released", "reached", "limit_violation", "penetrated")


def _limited(m) -> list[int]:
    out = []
    for j in range(1, m.njoints):
        lo, hi = m.lowerPositionLimit[m.idx_qs[j]], m.upperPositionLimit[m.idx_qs[j]]
        if m.nqs[j] == 1 and np.isfinite(lo) and np.isfinite(hi) and hi - lo < 1e9:
            out.append(j)
    return out


def measure(entry, mode: str, workdir: Path, trials: int = 6) -> dict:
    import ccbf_manip as cm
    from ccbf_manip.control import GoalWarning

    robot, srdf, _ = harness.prepare(entry, harness.Counts(), workdir)
    truth, m, rng = Truth(robot, srdf), robot.model, np.random.default_rng(0)
    rec = dict.fromkeys(KEYS, 0) | {"robot": entry.name}
    lim = _limited(m)
    for trial in range(trials):
        start, goal = harness._draw_free(robot, truth, rng), None
        for _ in range(50):
            g = robot.random_configuration(rng)
            for j in (int(x) for x in rng.choice(lim, size=min(len(lim), 1 + trial % 2), replace=False)):
                iq = m.idx_qs[j]
                g[iq] = m.lowerPositionLimit[iq] if rng.random() < 0.5 else m.upperPositionLimit[iq]
            if not truth.in_collision(g):
                goal = g
                break
        if start is None or goal is None:
            continue
        field = cm.DistanceField(robot, cm.Scene([]), self_collision=True)
        rec["runs"] += 1
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            ctl = cm.CCBFController(field, goal=goal, goal_limits=mode)
            traj = cm.simulate(ctl, cm.GoalPotential(goal, robot=robot), start, dt=0.01, duration=20.0)
        q = np.asarray(traj.q)
        rec["built_clean"] += not any(issubclass(w.category, GoalWarning) for w in caught)
        rec["released"] += bool(ctl.limit_rows)
        rec["reached"] += traj.status == "reached"
        rec["limit_violation"] += bool(np.any(q < robot.lower - 1e-9) or np.any(q > robot.upper + 1e-9))
        rec["penetrated"] += any(truth.in_collision(x) for x in q[::5])
    return rec


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--robots", default="")
    ap.add_argument("--mode", default="rows", choices=("rows", "terms"))
    ap.add_argument("--out", type=Path, default=Path("limit_goals.json"))
    args = ap.parse_args()
    names = set(filter(None, args.robots.split(",")))
    entries = [e for e in harness.load_manifest() if e.available and e.kind in ARMS and (not names or e.name in names)]
    workdir = args.out.with_suffix("")
    workdir.mkdir(parents=True, exist_ok=True)
    out = []
    for e in entries:
        t0 = time.perf_counter()
        rec = measure(e, args.mode, workdir) | {"s": 0.0}
        rec["s"] = round(time.perf_counter() - t0, 1)
        print(json.dumps(rec), flush=True)
        out.append(rec)
    args.out.write_text(json.dumps(out, indent=1))
    print("TOTAL", {k: sum(r[k] for r in out) for k in KEYS})
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
