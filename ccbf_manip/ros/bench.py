"""``ccbf-manip ros-bench`` (``python -m ccbf_manip.ros.bench``): the filter node's latency at 500 Hz.

The node runs in this process (:mod:`.node`, the same code as ``ccbf-manip ros``) with the
benchmark scene of ``ccbf-manip bench`` (panda, fingers locked, convex hulls, self-collision; a
sphere, a box and a cylinder). ``ccbf-manip ros-sim`` runs in a second process and publishes
``/joint_states`` at ``--rate`` (500 Hz) and integrates the commands; a third publishes a
sinusoidal nominal at 100 Hz on ``~/nominal``. Per joint state it records

* receive → publish: from the joint-state callback's entry to the return of the command's
  ``publish`` (what the node adds to the loop);
* the filter step alone (``CCBFController.filter``) and the SafetyLoop step, in the same cycles;
* stamp → publish: from the stand-in's stamp (its publish time) to the command's publish
  (transport and executor included; same clock, one machine);
* the CPU time (``time.thread_time``) of the callback and of the filter step: the cost of a
  cycle without the waits for a core that a loaded machine adds to the wall-clock figures.

and counts the joint states published by the stand-in, received by the node, commands
published and received back. A dropped cycle is a joint state without its command. The
figures depend on the machine's load, printed with them.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import signal
import subprocess
import sys
import tempfile
import time
from collections.abc import Sequence
from pathlib import Path

import numpy as np

__all__ = ["main"]

_SCENE = """
[[obstacle]]
type = "sphere"
name = "ball"
radius = 0.08
position = [0.45, 0.25, 0.45]

[[obstacle]]
type = "box"
name = "table"
size = [0.6, 1.0, 0.04]
position = [0.6, 0.0, 0.1]

[[obstacle]]
type = "cylinder"
name = "post"
radius = 0.05
length = 0.6
position = [0.3, -0.45, 0.3]
"""


def build_parser() -> argparse.ArgumentParser:
    """Command-line parser of ``ccbf-manip ros-bench``."""
    ap = argparse.ArgumentParser(prog="ccbf-manip ros-bench", description=__doc__.split("\n\n")[0])
    ap.add_argument("--robot", default="panda")
    ap.add_argument("--rate", type=float, default=500.0, metavar="HZ", help="joint state rate (default 500)")
    ap.add_argument("--duration", type=float, default=60.0, metavar="S", help="measured seconds (default 60)")
    ap.add_argument("--warmup", type=float, default=2.0, metavar="S", help="unmeasured seconds first (default 2)")
    ap.add_argument("--executor", choices=("events", "single"), default="events")
    ap.add_argument(
        "--realtime-priority", type=int, default=0, metavar="P",
        help="the node and the stand-in under SCHED_FIFO at P (ccbf-manip ros --realtime-priority; default 0: off)",
    )  # fmt: skip
    ap.add_argument("--json", default="", metavar="FILE", help="write the figures as JSON")
    ap.add_argument("--nominal-publisher", default="", help=argparse.SUPPRESS)  # the helper process
    return ap


def _nominal_publisher(topic: str, n: int) -> int:
    """u_d(t) = 0.3 sin(0.5 t + k) on joint k, at 100 Hz, until SIGINT/SIGTERM."""
    from . import require_rclpy

    rclpy = require_rclpy()
    from rclpy.signals import SignalHandlerOptions
    from std_msgs.msg import Float64MultiArray

    context = rclpy.Context()
    rclpy.init(context=context, signal_handler_options=SignalHandlerOptions.NO)
    node = rclpy.create_node("ccbf_bench_nominal", context=context)
    pub = node.create_publisher(Float64MultiArray, topic, 10)
    stop: list[int] = []
    for s in (signal.SIGINT, signal.SIGTERM):
        signal.signal(s, lambda signum, frame: stop.append(signum))
    t0 = time.monotonic()
    while not stop:
        t = time.monotonic() - t0
        pub.publish(Float64MultiArray(data=[0.3 * math.sin(0.5 * t + k) for k in range(n)]))
        time.sleep(0.01)
    node.destroy_node()
    context.try_shutdown()
    return 0


def _default_scheduling() -> None:
    os.sched_setscheduler(0, os.SCHED_OTHER, os.sched_param(0))


def _stats(x: np.ndarray) -> dict[str, float]:
    if not x.size:
        return {"median": math.nan, "p95": math.nan, "p99": math.nan, "max": math.nan}
    return {
        "median": float(np.median(x)),
        "p95": float(np.percentile(x, 95)),
        "p99": float(np.percentile(x, 99)),
        "max": float(x.max()),
    }


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of ``ccbf-manip ros-bench``: run the benchmark, print (and optionally save) its figures."""
    args = build_parser().parse_args(list(sys.argv[1:] if argv is None else argv))  # --help needs no ROS
    from . import require_rclpy

    try:
        require_rclpy()
    except ImportError as exc:
        print(f"ccbf-manip ros-bench: {exc}", file=sys.stderr)
        return 1
    if args.nominal_publisher:
        return _nominal_publisher(args.nominal_publisher, 7)
    from ..loop import LoopStep
    from .node import create

    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    os.environ.setdefault("ROS_DOMAIN_ID", str(1 + os.getpid() % 100))
    tmp = Path(tempfile.mkdtemp(prefix="ccbf-ros-bench-"))
    scene = tmp / "scene.toml"
    scene.write_text(_SCENE)
    report = tmp / "sim.json"
    load_start = os.getloadavg()
    from ..bench.floor import python_speed

    speed = python_speed()
    context, executor, adapter = create(
        [
            args.robot,
            "--scene",
            str(scene),
            "--node-name",
            "ccbf_filter",
            "--executor",
            args.executor,
            "--rate",
            "100",
            "--status-rate",
            "10",
            "--realtime-priority",
            str(args.realtime_priority),
        ]
    )
    n_max = int(args.rate * (args.duration + args.warmup + 30.0))
    received = np.zeros(n_max)
    published = np.zeros(n_max)
    filter_time = np.zeros(n_max)
    loop_time = np.zeros(n_max)
    age = np.zeros(n_max)
    levels = np.zeros(n_max, dtype=int)
    count = [0]

    def on_cycle(t_received: float, t_published: float, step: LoopStep) -> None:
        k = count[0]
        if k < n_max:
            received[k], published[k] = t_received, t_published
            filter_time[k], loop_time[k] = step.status.filter_time, step.status.latency
            age[k] = step.status.state_age + (t_published - t_received)
            levels[k] = int(step.status.level)
        count[0] = k + 1

    adapter.on_cycle = on_cycle
    # CPU time of the callback and of the filter (time.thread_time: what the cycle costs without
    # the preemption a loaded machine adds to the wall-clock figures); ~1 µs of wrapping each
    cpu_cycle = np.zeros(n_max)
    cpu_filter = np.zeros(n_max)
    last_filter = [0.0]
    on_joint_state, controller = adapter.on_joint_state, adapter.loop.controller
    filter_step = controller.filter

    def timed_filter(q: np.ndarray, ud: np.ndarray) -> tuple[np.ndarray, object]:
        c0 = time.thread_time()
        out = filter_step(q, ud)
        last_filter[0] = time.thread_time() - c0
        return out

    def timed_callback(msg: object) -> None:
        c0 = time.thread_time()
        on_joint_state(msg)
        k = count[0] - 1
        if 0 <= k < n_max:
            cpu_cycle[k], cpu_filter[k] = time.thread_time() - c0, last_filter[0]

    controller.filter = timed_filter  # type: ignore[method-assign,assignment]
    adapter.on_joint_state = timed_callback  # type: ignore[method-assign]
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(Path(__file__).resolve().parents[2]), *sys.path])}
    sim = subprocess.Popen(
        [sys.executable, "-m", "ccbf_manip", "ros-sim", args.robot, "--rate", str(args.rate), "--report", str(report),
         "--wait-for-subscribers", "--command-topic", adapter.command_pub.topic_name,
         "--realtime-priority", str(args.realtime_priority)],
        env=env,
    )  # fmt: skip
    nominal = subprocess.Popen(  # SCHED_OTHER, not this process's inherited policy: only node and stand-in are RT
        [sys.executable, "-m", "ccbf_manip.ros.bench", "--nominal-publisher", "/ccbf_filter/nominal"],
        env=env,
        preexec_fn=_default_scheduling if args.realtime_priority else None,
    )
    print(f"ccbf-manip ros-bench: {args.robot} at {args.rate:g} Hz; waiting for the stand-in...", file=sys.stderr)
    try:
        deadline = time.monotonic() + 120.0
        while count[0] == 0 and time.monotonic() < deadline:
            executor.spin_once(timeout_sec=0.1)
        if count[0] == 0:
            print("ccbf-manip ros-bench: no joint state from the stand-in within 120 s", file=sys.stderr)
            return 1
        first = count[0]
        t_start = time.monotonic()
        start_measure = t_start + args.warmup
        end = start_measure + args.duration
        k_measure = None
        while time.monotonic() < end:
            executor.spin_once(timeout_sec=0.1)
            if k_measure is None and time.monotonic() >= start_measure:
                k_measure = count[0]
        k_end = count[0]
    finally:
        # keep answering until the stand-in has stopped: a joint state it publishes while this
        # process waits unspun would be counted as dropped (measured: ~25 at every stop)
        sim.send_signal(signal.SIGINT)
        deadline = time.monotonic() + 20.0
        while sim.poll() is None and time.monotonic() < deadline:
            executor.spin_once(timeout_sec=0.01)
        nominal.send_signal(signal.SIGINT)
        for p in (sim, nominal):
            try:
                p.wait(timeout=20)
            except subprocess.TimeoutExpired:
                p.kill()
        for _ in range(5):  # the stand-in's last joint states
            executor.spin_once(timeout_sec=0.02)
        counts = dict(adapter.counts)
        executor.shutdown()
        adapter.node.destroy_node()
        context.try_shutdown()
    sim_counts = json.loads(report.read_text()) if report.exists() else {}
    k0 = k_measure if k_measure is not None else first
    sl = slice(k0, min(k_end, n_max))
    lat = published[sl] - received[sl]
    gaps = np.diff(received[sl])
    period = 1.0 / args.rate
    out = {
        "robot": args.robot,
        "rate_hz": args.rate,
        "duration_s": args.duration,
        "executor": args.executor,
        "scheduling": adapter.scheduling,
        "cycles": int(lat.size),
        "receive_to_publish_s": _stats(lat),
        "filter_step_s": _stats(filter_time[sl]),
        "loop_step_s": _stats(loop_time[sl]),
        "stamp_to_publish_s": _stats(age[sl]),
        "cpu_callback_s": _stats(cpu_cycle[sl]),
        "cpu_filter_s": _stats(cpu_filter[sl]),
        "over_period": int((lat > period).sum()),
        "receive_gaps_over_1.5_periods": int((gaps > 1.5 * period).sum()),
        "error_cycles": int((levels[sl] == 2).sum()),
        "node_joint_states": counts["joint_states"],
        "node_commands": counts["commands"] - counts["watchdog"],
        "node_watchdog_commands": counts["watchdog"],
        "sim": sim_counts,
        "loadavg_start": load_start,
        "loadavg_end": os.getloadavg(),
        "cpus": os.cpu_count(),
        "python_loop_1e7_s": speed,
    }
    _print(out)
    if args.json:
        Path(args.json).write_text(json.dumps(out, indent=1))
    return 0


def _print(out: dict) -> None:
    print(f"\nros-bench: {out['robot']}, {out['rate_hz']:g} Hz joint states, {out['duration_s']:g} s measured, "
          f"{out['cycles']} cycles, {out['executor']} executor, node {out['scheduling']}, "
          f"stand-in {out['sim'].get('scheduling', '?')}")  # fmt: skip
    print(f"{'':28s} {'median':>9s} {'p95':>9s} {'p99':>9s} {'max':>9s}   (µs)")
    rows = [
        ("receive → publish", "receive_to_publish_s"),
        ("— SafetyLoop step", "loop_step_s"),
        ("— filter step alone", "filter_step_s"),
        ("stamp → publish", "stamp_to_publish_s"),
        ("CPU time: callback", "cpu_callback_s"),
        ("CPU time: filter step", "cpu_filter_s"),
    ]
    for label, key in rows:
        s = out[key]
        print(f"{label:28s} " + " ".join(f"{1e6 * s[k]:9.1f}" for k in ("median", "p95", "p99", "max")))
    r, f = out["receive_to_publish_s"], out["filter_step_s"]
    print(f"ratio receive→publish / filter step: median {r['median'] / f['median']:.2f}, p99 {r['p99'] / f['p99']:.2f}")
    rc, fc = out["cpu_callback_s"], out["cpu_filter_s"]
    print(f"ratio in CPU time: median {rc['median'] / fc['median']:.2f}, p99 {rc['p99'] / fc['p99']:.2f}")
    sim = out["sim"]
    print(
        f"joint states: stand-in published {sim.get('joint_states', '?')} (late ticks {sim.get('late_ticks', '?')}), "
        f"node received {out['node_joint_states']}; commands: node published {out['node_commands']} "
        f"(+ {out['node_watchdog_commands']} zeros of the watchdog), "
        f"stand-in received {sim.get('commands', '?')}"
    )
    print(
        f"cycles over one period: {out['over_period']}; receive gaps > 1.5 periods: "
        f"{out['receive_gaps_over_1.5_periods']}; ERROR cycles: {out['error_cycles']}"
    )
    print(
        f"load average (1, 5, 15 min) at start {out['loadavg_start']}, at end {out['loadavg_end']}; {out['cpus']} CPUs; "
        f"a 10⁷-iteration Python loop took {out['python_loop_1e7_s']:.2f} s before the run"
    )


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
