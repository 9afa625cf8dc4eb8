"""This checkout's filter step against another checkout's, in one run (the before/after figures).

``python -m ccbf_manip.bench.against OTHER_CHECKOUT [--obstacles K1,K2,...] [--no-self-collision]
[--steps N] [--reps R]``

Each case (the per-step scene of :mod:`.step`, or K random obstacles of :mod:`.scale`) is timed in
fresh processes, alternating the two checkouts R times (``PYTHONPATH`` set to each in turn), so that
the slow drifts of a shared machine hit both alike. A process builds the case with the public
set-up functions both checkouts have, runs 200 untimed warm-up steps and times ``filter`` on N
consecutive steps (``time.perf_counter_ns``). Printed per checkout: median / p95 / p99 / longest
step (µs, the median over the R processes of each figure), mean Hz (1 / mean step) and worst-case
Hz (1 / longest step), and the ratio of the medians, this checkout / the other. A checkout's
private build of the compiled module (``.native_build/`` at its root, an unzipped wheel) comes
first on its ``PYTHONPATH``; which reader each side used is printed at the end.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np

__all__ = ["compare", "main"]

_PROGRAM = r"""
import json, sys, time
import numpy as np
K, steps, self_collision = int(sys.argv[1]), int(sys.argv[2]), sys.argv[3] == "1"
if K == 0:
    from ccbf_manip.bench.step import make_setup
    s = make_setup("panda", steps=steps, self_collision=self_collision)
    ctrl, qs, vs = s.controller, s.q_ref, s.v_ref
    move = lambda k: s.scene.set_pose("sphere", s.sphere_path[k])
else:
    from ccbf_manip.bench.scale import make_obstacle_setup
    from ccbf_manip.robot import load_robot
    s = make_obstacle_setup(load_robot("panda"), K, steps=steps, self_collision=self_collision)
    ctrl, qs, vs = s.controller, s.q_ref, s.v_ref
    move = lambda k: None
perf = time.perf_counter_ns
out = np.zeros(steps, dtype=np.int64)
for timed, ks in ((False, range(min(200, steps))), (True, range(steps))):
    for k in ks:
        move(k)
        t0 = perf()
        ctrl.filter(qs[k], vs[k])
        t = perf() - t0
        if timed:
            out[k] = t
import ccbf_manip
from ccbf_manip.terms.coal_results import compiled_status
print(json.dumps({"ns": out.tolist(), "package": ccbf_manip.__file__, "native": compiled_status()}))
"""


def _run(tree: Path, K: int, steps: int, self_collision: bool) -> tuple[np.ndarray, str, str]:
    # a checkout's private build of the compiled module (tree/.native_build, unzipped wheel) first
    private = tree / ".native_build"
    path = [str(private)] if private.is_dir() else []
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([*path, str(tree)]))
    cmd = [sys.executable, "-c", _PROGRAM, str(K), str(steps), "1" if self_collision else "0"]
    done = subprocess.run(cmd, cwd=tree, env=env, capture_output=True, text=True, check=False)
    if done.returncode != 0:
        raise RuntimeError(f"the benchmark process of {tree} failed:\n{done.stderr[-2000:]}")
    res = json.loads(done.stdout.strip().splitlines()[-1])
    return np.asarray(res["ns"], dtype=float), res["package"], res.get("native", "?")


def _figures(ns: np.ndarray) -> dict[str, float]:
    us = ns * 1e-3
    return {
        "median": float(np.median(us)),
        "p95": float(np.percentile(us, 95)),
        "p99": float(np.percentile(us, 99)),
        "max": float(us.max()),
        "mean_hz": 1e6 / float(us.mean()),
        "worst_hz": 1e6 / float(us.max()),
    }


def compare(other: Path, K: int, *, steps: int, reps: int, self_collision: bool) -> dict[str, dict[str, float]]:
    """The figures of both checkouts on one case (K = 0: the per-step scene), alternating processes."""
    here = Path(__file__).resolve().parents[2]
    runs: dict[str, list[dict[str, float]]] = {"other": [], "this": []}
    for _ in range(reps):
        for name, tree in (("other", other), ("this", here)):
            ns, package, native = _run(tree, K, steps, self_collision)
            if not package.startswith(str(tree)):
                raise RuntimeError(f"{tree}: the process imported ccbf_manip from {package}")
            _NATIVE[name] = native
            runs[name].append(_figures(ns))
    return {name: {k: float(np.median([r[k] for r in rs])) for k in rs[0]} for name, rs in runs.items()}


_NATIVE: dict[str, str] = {}  # which Coal reader each checkout's processes used (printed once)


def main(argv: list[str] | None = None) -> dict:
    """Command-line entry point; prints the table and returns the figures per case."""
    ap = argparse.ArgumentParser(prog="python -m ccbf_manip.bench.against", description=__doc__.split("\n")[0])
    ap.add_argument("other", type=Path, help="root of the other checkout (the directory holding ccbf_manip/)")
    ap.add_argument("--obstacles", default="", metavar="K1,K2,...", help="K random obstacles (default: the step scene)")
    ap.add_argument("--no-self-collision", action="store_true", help="drop the robot-robot pairs")
    ap.add_argument("--steps", type=int, default=1000, help="timed steps per process (default 1000)")
    ap.add_argument("--reps", type=int, default=2, help="processes per checkout and case (default 2)")
    args = ap.parse_args(argv)
    other = args.other.resolve()
    if not (other / "ccbf_manip" / "__init__.py").is_file():
        ap.error(f"{other} holds no ccbf_manip package")
    if args.steps < 10 or args.reps < 1:
        ap.error("--steps must be >= 10 and --reps >= 1")
    try:
        Ks = [int(x) for x in args.obstacles.split(",") if x.strip()] or [0]
    except ValueError:
        ap.error(f"--obstacles must be comma-separated integers, got {args.obstacles!r}")
    sc = not args.no_self_collision
    print(
        f"filter step, this checkout against {other}; panda, self-collision {'on' if sc else 'off'}, "
        f"{args.steps} steps x {args.reps} processes each, alternating [µs]"
    )
    print(
        f"{'case':>14s} {'checkout':>8s}{'median':>9s}{'p95':>9s}{'p99':>9s}{'max':>9s}{'mean Hz':>9s}{'worst Hz':>9s}"
    )
    out: dict = {}
    for K in Ks:
        res = compare(other, K, steps=args.steps, reps=args.reps, self_collision=sc)
        case = "3 (step scene)" if K == 0 else f"K = {K}"
        for name in ("other", "this"):
            f = res[name]
            print(
                f"{case:>14s} {name:>8s}{f['median']:9.1f}{f['p95']:9.1f}{f['p99']:9.1f}{f['max']:9.0f}"
                f"{f['mean_hz']:9.0f}{f['worst_hz']:9.0f}",
                flush=True,
            )
        ratio = res["this"]["median"] / res["other"]["median"]
        p99 = res["this"]["p99"] / res["other"]["p99"]
        print(f"{case:>14s} ratio this/other: median {ratio:.2f}, p99 {p99:.2f}", flush=True)
        out[K] = dict(res, ratio_median=ratio, ratio_p99=p99)
    for name in ("other", "this"):
        print(f"  {name}: {_NATIVE.get(name, '?')}")
    return out


if __name__ == "__main__":
    main()
