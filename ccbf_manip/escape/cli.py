"""``ccbf-manip escape``: run an escape suite on Dask and print/write its report.

Example::

    ccbf-manip escape --robot ur5 --suite clutter --scenes 500 --workers 8 --json out.json --plot out.png
    ccbf-manip escape --robot panda --suite single --scenes 200 --scheduler tcp://10.0.0.5:8786
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence

__all__ = ["build_parser", "main"]


def build_parser() -> argparse.ArgumentParser:
    """Options of ``ccbf-manip escape``."""
    from .rollout import CONTROLLERS
    from .suites import ROBOTS, SUITES

    p = argparse.ArgumentParser(
        prog="ccbf-manip escape",
        description="Escape benchmark: CBF-QP vs CCBF-QP vs CCBF-QP auto on generated, "
        "seeded scenes, each checked for solvability with OMPL, run on Dask.",
    )
    p.add_argument("--robot", required=True, choices=sorted(ROBOTS))
    p.add_argument("--suite", required=True, choices=sorted(SUITES))
    p.add_argument("--scenes", type=int, default=50, help="number of scenes (default 50)")
    p.add_argument("--seed", type=int, default=0, help="suite seed (default 0)")
    p.add_argument(
        "--workers",
        type=int,
        default=None,
        help="LocalCluster worker processes (default: CPU count; 0: no Dask, run in this process)",
    )
    p.add_argument("--scheduler", metavar="tcp://HOST:8786", help="use an existing Dask scheduler")
    p.add_argument(
        "--controllers",
        default=",".join(CONTROLLERS),
        help=f"comma-separated subset of {','.join(CONTROLLERS)} (default: all)",
    )
    p.add_argument("--duration", type=float, default=None, help="simulated horizon (s; default 20 single, 30 others)")
    p.add_argument("--oracle-time", type=float, default=3.0, help="OMPL budget per scene (s; 0: no oracle)")
    p.add_argument("--json", metavar="FILE", help="write the results and summary as JSON")
    p.add_argument("--plot", metavar="FILE", help="save the outcome plot (PNG/PDF/SVG)")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    return p


def main(argv: Sequence[str] | None = None) -> int:
    """Run the sweep; 0 on success, 2 on bad arguments."""
    args = build_parser().parse_args(list(sys.argv[1:] if argv is None else argv))
    from .report import format_table, plot, summarize, write_json
    from .runner import run_suite

    controllers = tuple(c.strip() for c in args.controllers.split(",") if c.strip())
    try:
        res = run_suite(
            robot=args.robot,
            suite=args.suite,
            scenes=args.scenes,
            seed=args.seed,
            controllers=controllers,
            workers=args.workers,
            scheduler=args.scheduler,
            progress=not args.quiet,
            duration=args.duration,
            oracle_time=args.oracle_time or None,
        )
    except ValueError as exc:
        print(f"ccbf-manip escape: error: {exc}", file=sys.stderr)
        return 2
    summary = summarize(res)
    print(format_table(res, summary=summary))
    how = f"{res.workers} Dask workers" if res.workers else ("in-process" if res.scheduler is None else res.scheduler)
    print(f"\nwall time {res.wall_time:.1f} s ({how})")
    if args.json:
        print(f"wrote {write_json(res, args.json)}")
    if args.plot:
        print(f"wrote {plot(res, args.plot)}")
    return 0
