"""Command line of the benchmarks: ``python -m ccbf_manip.bench`` and ``ccbf-manip bench``.

Without ``--obstacles`` it runs the per-step benchmark (:mod:`.step`); with it, the scaling
benchmark (:mod:`.scale`); with ``--cloud``, the point-cloud benchmark (:mod:`.cloud`); with
``--lift``, the plateau lift's cost (:mod:`.lift`).
"""

from __future__ import annotations

import argparse
import sys

from .scale import obstacles_main
from .step import step_main

__all__ = ["main"]


def main(argv=None) -> dict:
    """Command-line entry point; returns the summary figures (µs) as a dict."""
    args_in = list(sys.argv[1:] if argv is None else argv)
    if "--cloud" in args_in:  # the point-cloud benchmark (.cloud) has its own options
        from .cloud import main as cloud_main

        return cloud_main([a for a in args_in if a != "--cloud"])
    if "--lift" in args_in:  # the plateau lift's cost (.lift) has its own options
        from .lift import lift_main

        return lift_main([a for a in args_in if a != "--lift"])
    ap = argparse.ArgumentParser(
        prog="python -m ccbf_manip.bench",
        description="Per-step cost of CCBFController.filter and, in the same run, its C++ floor "
        "(kinematics + geometry placements + Coal distances + one QP solve).",
    )
    ap.add_argument(
        "--steps", type=int, default=3000, help="timed steps along the path (default 3000, min 2000 recommended)"
    )
    ap.add_argument("--robot", default="panda", help="registry name or URDF (default: panda)")
    ap.add_argument("--no-self-collision", action="store_true", help="drop the robot-robot pairs")
    ap.add_argument("--warmup", type=int, default=300, help="untimed steps first (default 300)")
    ap.add_argument("--seed", type=int, default=0, help="seed of the reference path (default 0)")
    ap.add_argument(
        "--obstacles",
        default=None,
        metavar="K1,K2,...",
        help="scale the scene instead: K random obstacles per run (e.g. 1,3,30,100,300)",
    )
    ap.add_argument(
        "--memory",
        type=int,
        default=0,
        metavar="N",
        help="with --obstacles: also run N filter calls at the largest K and print the memory growth",
    )
    ap.add_argument(
        "--block",
        type=int,
        default=50,
        metavar="B",
        help="with --obstacles: interleave the timings in blocks of B steps (default 50; 1: step by step)",
    )
    ap.add_argument(
        "--hz",
        action="store_true",
        help="also print the loop rates: mean Hz (1/mean step) and worst-case Hz (1/longest step)",
    )
    args = ap.parse_args(argv)
    if args.steps < 1:
        ap.error("--steps must be >= 1")
    if args.block < 1:
        ap.error("--block must be >= 1")
    if args.obstacles is not None:
        try:
            Ks = [int(x) for x in args.obstacles.split(",") if x.strip()]
        except ValueError:
            ap.error(f"--obstacles must be comma-separated integers, got {args.obstacles!r}")
        if not Ks or min(Ks) < 1:
            ap.error(f"--obstacles needs integers >= 1, got {args.obstacles!r}")
        if "--steps" not in (argv or sys.argv):
            args.steps = 1000
        if "--warmup" not in (argv or sys.argv):
            args.warmup = 100
        return obstacles_main(args, Ks)
    return step_main(args)
