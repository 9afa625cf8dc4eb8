r"""Cost of one filter over two arms against the two single arms' filters, in one run.

``python -m ccbf_manip.bench.combined [--cell dual_panda] [--steps N]``

Set-up: the registered cell (:func:`ccbf_manip.combine.load_cell`) and, loaded the same way, its
two arms on their own. Each arm follows the smooth joint-space sinusoid of
:func:`~ccbf_manip.bench.floor.reference_path` (its own seed); the cell's configuration is the two
arms' configurations side by side, and u_d the reference velocities. Self-collision on
everywhere: each single arm has its own pairs, the cell has both arms' pairs plus every
inter-robot pair. At every step, interleaved, it times ``filter`` on the cell and ``filter`` on
each single arm at the same joint values, and prints median / p95 (µs) of the cell's step and of
the sum of the two single steps, and the ratio of the medians. The ratio above 1 is the price of
the inter-robot pairs and of the 2n-dimensional QP.
"""

from __future__ import annotations

import argparse
import time
import warnings

import numpy as np

from ..combine import load_cell
from ..control.filter import CCBFController
from ..field import DistanceField
from ..registry import cell_spec
from ..robot import load_robot
from .floor import reference_path, stats

__all__ = ["main", "run"]


def run(cell: str = "dual_panda", *, steps: int = 1000, warmup: int = 100, seed: int = 0) -> dict:
    """Time the cell's filter step against the sum of its arms' steps; returns the figures (µs)."""
    combined = load_cell(cell)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        arms = [load_robot(p.robot) for p in cell_spec(cell).parts]
    ctrls = [CCBFController(DistanceField(r, None, self_collision=True)) for r in (combined, *arms)]
    paths = [reference_path(r, steps + warmup, 0.01, np.random.default_rng(seed + k), 0.5) for k, r in enumerate(arms)]
    q_cell = np.concatenate([p[0] for p in paths], axis=1)
    v_cell = np.concatenate([p[1] for p in paths], axis=1)
    t = np.zeros((steps, 3), dtype=np.int64)
    statuses: dict[str, int] = {}
    for k in range(steps + warmup):
        calls = [(ctrls[0], q_cell[k], v_cell[k])] + [
            (c, p[0][k], p[1][k]) for c, p in zip(ctrls[1:], paths, strict=True)
        ]
        for j, (ctrl, q, v) in enumerate(calls):
            t0 = time.perf_counter_ns()
            _, info = ctrl.filter(q, v)
            dt = time.perf_counter_ns() - t0
            if k >= warmup:
                t[k - warmup, j] = dt
                if j == 0:
                    statuses[str(info.status)] = statuses.get(str(info.status), 0) + 1
    cell_t, single_sum = t[:, 0], t[:, 1] + t[:, 2]
    c50, c95, _ = stats(cell_t)
    s50, s95, _ = stats(single_sum)
    a50, _, _ = stats(t[:, 1])
    b50, _, _ = stats(t[:, 2])
    return {
        "cell": cell,
        "n": combined.nv,
        "pairs_cell": len(ctrls[0].field.labels),
        "pairs_arms": [len(c.field.labels) for c in ctrls[1:]],
        "cell_median": c50,
        "cell_p95": c95,
        "sum_median": s50,
        "sum_p95": s95,
        "arm_medians": [a50, b50],
        "ratio": float(np.median(cell_t) / np.median(single_sum)),
        "statuses": statuses,
        "steps": steps,
    }


def format_result(r: dict) -> str:
    """The printed table."""
    return "\n".join(
        [
            f"combined-model filter step — {r['cell']} (n = {r['n']}, {r['pairs_cell']} terms) vs its two arms "
            f"({' + '.join(map(str, r['pairs_arms']))} terms), {r['steps']} interleaved steps",
            f"{'':28s} {'median':>10s} {'p95':>10s}",
            f"{'cell filter step':28s} {r['cell_median']:8.0f}µs {r['cell_p95']:8.0f}µs",
            f"{'arm A + arm B filter steps':28s} {r['sum_median']:8.0f}µs {r['sum_p95']:8.0f}µs",
            f"{'  (arm A, arm B medians)':28s} {r['arm_medians'][0]:8.0f}µs {r['arm_medians'][1]:8.0f}µs",
            f"ratio median(cell) / median(A + B) = {r['ratio']:.2f}; cell statuses {r['statuses']}",
        ]
    )


def main(argv=None) -> dict:
    """Command-line entry point; prints the table and returns the figures."""
    ap = argparse.ArgumentParser(prog="python -m ccbf_manip.bench.combined", description=__doc__.splitlines()[0])
    ap.add_argument("--cell", default="dual_panda", help="registered cell (default dual_panda)")
    ap.add_argument("--steps", type=int, default=1000, help="timed steps (default 1000)")
    ap.add_argument("--warmup", type=int, default=100, help="untimed steps first (default 100)")
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args(argv)
    if args.steps < 1:
        ap.error("--steps must be >= 1")
    r = run(args.cell, steps=args.steps, warmup=args.warmup, seed=args.seed)
    print(format_result(r))
    return r


if __name__ == "__main__":
    main()
