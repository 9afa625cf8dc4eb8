"""The ``ccbf-manip`` command (also ``python -m ccbf_manip``).

Subcommands::

    ccbf-manip robots                      the robot registry
    ccbf-manip inspect ROBOT_OR_URDF       joints, limits, collision geometry and pairs, Ω
    ccbf-manip srdf ROBOT_OR_URDF -o F     self-collision matrix (MoveIt-style sampling) → SRDF
    ccbf-manip demo [NAME] [options]       a demo scenario (default: panda_wall, CBF vs CCBF)
    ccbf-manip run SCENE.toml [options]    a scenario from a scene file
    ccbf-manip bench [options]             the filter-step benchmark
    ccbf-manip escape [options]            escape benchmark suites on Dask
    ccbf-manip mbm DIR --robot URDF        MotionBenchMaker problems (MoveIt YAML) on Dask
    ccbf-manip ros ROBOT [options]         the ROS 2 safety-filter node (the [ros] extra)
    ccbf-manip ros-sim ROBOT [options]     a ROS 2 stand-in robot (integrates the command)
    ccbf-manip ros-bench [options]         joint state → command latency of the node at 500 Hz

``ccbf-manip demo`` with no argument is the headless "main job": it runs the default demo
with the plain CBF-QP and with the CCBF-QP from the same start and prints the outcome table.
"""

from __future__ import annotations

import argparse
import contextlib
import signal
import sys
import threading
from collections.abc import Iterator, Sequence
from typing import Any

from .demos import _add_run_options, _list_demos, cmd_demo, cmd_run
from .robots import cmd_inspect, cmd_robots, cmd_srdf

__all__ = ["build_parser", "main"]


def cmd_bench(args: argparse.Namespace, rest: list[str]) -> int:
    try:
        from .. import bench
    except ImportError as exc:
        print(f"ccbf-manip bench: the benchmark module is not available ({exc})", file=sys.stderr)
        return 1
    bench.main(rest)
    return 0


_ROS_COMMANDS = {
    "ros": "ROS 2 safety-filter node over /joint_states (see 'ros --help'; needs the [ros] extra)",
    "ros-sim": "ROS 2 stand-in robot: integrates the command, publishes /joint_states (see 'ros-sim --help')",
    "ros-bench": "latency of the ROS 2 node at 500 Hz joint states (see 'ros-bench --help')",
}
_ROS_MODULES = {"ros": "node", "ros-sim": "sim", "ros-bench": "bench"}


def build_parser() -> argparse.ArgumentParser:
    """The ``ccbf-manip`` argument parser with its subcommands."""
    ap = argparse.ArgumentParser(
        prog="ccbf-manip",
        description="CCBF-QP safety filters for URDF robots (Pinocchio, Coal, daqp/proxsuite, meshcat).",
    )
    from .. import __version__

    ap.add_argument("--version", action="version", version=f"ccbf-manip {__version__}")
    sub = ap.add_subparsers(dest="command", metavar="COMMAND")
    sub.add_parser("robots", help="list the robot registry (name, DoF, source, SRDF)")
    p = sub.add_parser("inspect", help="joints, limits, collision geometry and pairs, Ω, URDF check of a robot")
    p.add_argument("robot", metavar="ROBOT_OR_URDF")
    p.add_argument("--srdf", help="SRDF file (disabled collision pairs, postures)")
    p.add_argument(
        "--package-dir", action="append", default=[], metavar="DIR", help="where package:// URIs resolve (repeatable)"
    )
    p.add_argument("--lock", action="append", default=None, metavar="JOINT", help="lock a joint (repeatable)")
    p.add_argument("--all-pairs", action="store_true", help="list every self-collision pair and warning")
    p.add_argument(
        "--base",
        choices=("fixed", "free", "planar"),
        default="fixed",
        help="root joint: fixed to the world (default), free-flyer or planar",
    )
    p = sub.add_parser(
        "srdf",
        help="generate a self-collision matrix (SRDF disable_collisions), MoveIt-style",
        description="Sample random configurations and write an SRDF disabling the link pairs that are "
        "adjacent, in collision at q0, always (≥ --always) or never in collision.",
    )
    p.add_argument("robot", metavar="ROBOT_OR_URDF")
    p.add_argument("-o", "--output", required=True, metavar="OUT.srdf", help="SRDF file to write")
    p.add_argument("--samples", type=int, default=10000, help="random configurations (default 10000, MoveIt's)")
    p.add_argument("--seed", type=int, default=0, help="random seed (default 0)")
    p.add_argument(
        "--always",
        type=float,
        default=0.95,
        metavar="F",
        help="'Always' threshold: fraction of samples in collision (default 0.95, MoveIt's)",
    )
    p.add_argument("--srdf", help="existing SRDF: its postures (q0) and disabled pairs are kept in the output")
    p.add_argument(
        "--package-dir", action="append", default=[], metavar="DIR", help="where package:// URIs resolve (repeatable)"
    )
    p.add_argument("--lock", action="append", default=None, metavar="JOINT", help="lock a joint (repeatable)")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p = sub.add_parser(
        "demo",
        help="run a demo scenario (default: panda_wall, CBF-QP vs CCBF-QP)",
        description="Run a demo. Without NAME: the default demo, CBF-QP vs CCBF-QP, headless. "
        "'ccbf-manip demo --list' lists the demos.",
    )
    p.add_argument("name", nargs="?", metavar="NAME")
    p.add_argument("--list", action="store_true", help="list the demos")
    p.add_argument(
        "--no-pace",
        action="store_true",
        help="teleop: run the loop as fast as it can instead of pacing it at 100 Hz (same 10 ms time step)",
    )
    p.add_argument(
        "--sweep",
        action="store_true",
        help="dodge: sweep ball speeds (0.1-12 m/s) and directions, print the collision-free fractions",
    )
    p.add_argument("--ball-speed", type=float, default=0.6, help="dodge: ball speed in m/s (default 0.6)")
    p.add_argument(
        "--direction",
        default="front",
        help="dodge: where the ball comes from (front, left, right, above, front-above, diagonal; default front)",
    )
    p.add_argument(
        "--nominal",
        choices=("zero", "home"),
        default="zero",
        help="dodge: u_d = 0 (hold still, default) or P-control back to the start pose",
    )
    p.add_argument(
        "--problems", type=int, default=None, metavar="N", help="handover: number of swap problems (default 5)"
    )
    _add_run_options(p)
    p = sub.add_parser("run", help="run a scenario from a scene file (robot, obstacles, start, goal, controller)")
    p.add_argument("scene", metavar="SCENE.toml")
    _add_run_options(p)
    sub.add_parser(
        "bench",
        help="filter-step benchmark (options after 'bench' go to the benchmark; see 'bench --help')",
        add_help=False,
    )
    sub.add_parser("escape", help="escape benchmark suites on Dask (see 'escape --help')", add_help=False)
    for name, text in _ROS_COMMANDS.items():
        sub.add_parser(name, help=text, add_help=False)
    sub.add_parser("mbm", help="MotionBenchMaker problems on Dask (see 'mbm --help')", add_help=False)
    return ap


@contextlib.contextmanager
def _exit_on_termination() -> Iterator[None]:
    """SIGTERM and SIGHUP raise ``SystemExit(128 + signal)`` while the command runs.

    Without this, ``timeout``, systemd or a closed terminal kill the process without unwinding:
    no ``finally``, no ``atexit``, and a viewer's meshcat server is left running (the
    server also exits by itself when its parent dies, see :mod:`ccbf_manip.viewer.server`).
    """
    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def terminate(signum: int, frame: Any) -> None:
        raise SystemExit(128 + signum)

    wanted = [signal.SIGTERM] + ([signal.SIGHUP] if hasattr(signal, "SIGHUP") else [])
    previous = {s: signal.signal(s, terminate) for s in wanted}
    try:
        yield
    finally:
        for s, handler in previous.items():
            signal.signal(s, handler)


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``ccbf-manip`` console script."""
    argv = list(sys.argv[1:] if argv is None else argv)
    ap = build_parser()
    if argv and argv[0] == "bench":
        return cmd_bench(argparse.Namespace(), argv[1:])
    if argv and argv[0] in _ROS_COMMANDS:  # ROS 2 adapters; rclpy is imported lazily (the [ros] extra)
        import importlib

        module = importlib.import_module(f"..ros.{_ROS_MODULES[argv[0]]}", __package__)
        return int(module.main(argv[1:]))
    if argv and argv[0] == "escape":  # imported lazily (OMPL, Dask)
        from ..escape.cli import main as escape_main

        return escape_main(argv[1:])
    if argv and argv[0] == "mbm":  # imported lazily (OMPL, Dask)
        from ..escape.mbm_report import main as mbm_main

        return mbm_main(argv[1:])
    args = ap.parse_args(argv)
    if args.command is None:
        ap.print_help()
        return 0
    with _exit_on_termination():
        return _dispatch(ap, args)


def _dispatch(ap: argparse.ArgumentParser, args: argparse.Namespace) -> int:
    try:
        if args.command == "robots":
            return cmd_robots(args)
        if args.command == "inspect":
            return cmd_inspect(args)
        if args.command == "srdf":
            return cmd_srdf(args)
        if args.command == "demo":
            if args.list:
                _list_demos()
                return 0
            return cmd_demo(args)
        if args.command == "run":
            return cmd_run(args)
    except KeyboardInterrupt:
        print("\ninterrupted", file=sys.stderr)
        return 130
    except (ValueError, FileNotFoundError, KeyError) as exc:
        msg = exc.args[0] if isinstance(exc, KeyError) and exc.args else exc
        print(f"ccbf-manip {args.command}: error: {msg}", file=sys.stderr)
        return 2
    ap.print_help()
    return 2


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
