r"""Cost of the plateau lift (:mod:`ccbf_manip.terms.scaling`): the filter step with it on and off, one run.

``python -m ccbf_manip.bench --lift [--obstacles 3,100,300] [--steps N] [--block B]``

Set-up: the scaling benchmark's scene (:func:`~.scale.make_obstacle_setup`: panda, self-collision,
K random obstacles, its reference path). Two fields on the same scene, ``plateau_lift=True`` (the
default) and ``False``, each with a default :class:`~ccbf_manip.control.filter.CCBFController`;
at the same q sequence the two filters are timed in alternating blocks of B steps (the order
swapped every block). It prints per K the pairs, the lifted pairs, median / p95 / p99 of each, the
ratio of the medians (on/off) and the machine's speed (a 10⁷-iteration Python loop).
"""

from __future__ import annotations

import argparse
import time
from typing import Any

import numpy as np

from ..control.filter import CCBFController
from ..field import DistanceField
from ..robot import load_robot
from .floor import python_speed
from .scale import make_obstacle_setup

__all__ = ["lift_main", "run_lift"]


def run_lift(robot, K: int, *, steps: int, block: int, warmup: int, seed: int = 0) -> dict:
    """Timings (µs) of the filter with the lift on and off at K obstacles, and the pair counts."""
    setup = make_obstacle_setup(robot, K, steps=steps + warmup, seed=seed)
    scene = setup.field.scene
    fields = {lift: DistanceField(robot, scene, self_collision=True, plateau_lift=lift) for lift in (True, False)}
    ctrls = {lift: CCBFController(f) for lift, f in fields.items()}
    times: dict[bool, list[int]] = {True: [], False: []}
    ud = np.full(robot.nv, 0.3)
    perf = time.perf_counter_ns
    qs = setup.q_ref
    for b, start in enumerate(range(0, len(qs), block)):
        for lift in (True, False) if b % 2 == 0 else (False, True):
            ctrl, out = ctrls[lift], times[lift]
            for q in qs[start : start + block]:
                t0 = perf()
                ctrl.filter(q, ud)
                out.append(perf() - t0)
    res: dict = {"K": K, "pairs": len(fields[True].pairs.labels), "lifted": len(fields[True].pairs.plateau_pairs)}
    for lift, name in ((True, "on"), (False, "off")):
        a = np.asarray(times[lift][warmup:], dtype=float) / 1e3
        res[name] = {p: float(np.percentile(a, q)) for p, q in (("median", 50), ("p95", 95), ("p99", 99))}
    res["ratio"] = res["on"]["median"] / res["off"]["median"]
    return res


def lift_main(argv: list[str] | None = None) -> dict:
    """The command line of the lift benchmark; prints the table and returns the figures."""
    ap = argparse.ArgumentParser(prog="python -m ccbf_manip.bench --lift", description=__doc__.splitlines()[0])
    ap.add_argument("--obstacles", default="3,100,300", metavar="K1,K2,...", help="obstacle counts (default 3,100,300)")
    ap.add_argument("--steps", type=int, default=1800, help="timed steps per K and setting (default 1800)")
    ap.add_argument("--warmup", type=int, default=200, help="untimed steps first (default 200)")
    ap.add_argument("--block", type=int, default=20, help="steps per alternating block (default 20)")
    args = ap.parse_args(argv)
    try:
        Ks = [int(x) for x in args.obstacles.split(",") if x.strip()]
    except ValueError:
        ap.error(f"--obstacles must be comma-separated integers, got {args.obstacles!r}")
    if not Ks or min(Ks) < 1 or args.steps < 1 or args.block < 1 or args.warmup < 0:
        ap.error("--obstacles needs integers >= 1; --steps and --block >= 1; --warmup >= 0")
    robot = load_robot("panda")
    print(f"ccbf_manip.bench --lift — panda, self-collision, K random obstacles; filter with plateau_lift on and off, "
          f"same q, alternating blocks of {args.block} steps, {args.steps} timed steps each (µs)")  # fmt: skip
    print("| K | pairs | lifted | on: median / p95 / p99 | off: median / p95 / p99 | on/off (median) |")
    print("|---:|---:|---:|---|---|---:|")
    out: dict[str, Any] = {"runs": []}
    for K in Ks:
        r = run_lift(robot, K, steps=args.steps, block=args.block, warmup=args.warmup)
        on, off = r["on"], r["off"]
        print(f"| {K} | {r['pairs']} | {r['lifted']} | {on['median']:.0f} / {on['p95']:.0f} / {on['p99']:.0f} | "
              f"{off['median']:.0f} / {off['p95']:.0f} / {off['p99']:.0f} | {r['ratio']:.3f} |", flush=True)  # fmt: skip
        out["runs"].append(r)
    out["python_speed_s"] = python_speed()
    print(f"machine speed: {out['python_speed_s']:.3f} s for a 10⁷-iteration Python loop (the figures scale with it)")
    return out
