"""Soak run of ``CCBFController.filter``: many calls, no exception, no NaN, no memory growth.

100 000 ``filter`` calls (by default) with random nominal commands on the 4-DoF planar arm
among three obstacles, the configuration integrated with the returned command (and
re-drawn at random, sometimes in penetration, every ``restart`` calls). Checks that no call
raises and that no NaN leaves ``filter``; measures the memory growth with ``tracemalloc``
(traced Python allocations after a warm-up, so caches are excluded) and the process RSS.

    python -m ccbf_manip.soak                 # 100 000 calls
    python -m ccbf_manip.soak --calls 3000 --robot point_2d

While it runs, a progress line goes to stderr every ``--progress-every`` calls (default: every
5 %; the 100 000-call run takes ~90 s here): calls done, elapsed time, exceptions, NaN outputs,
traced memory growth and the maximum RSS. ``--quiet`` turns it off. At the end it prints calls,
wall time, time per call, memory growth and the status counts. The tests
(tests/contract/test_hardening_runtime.py) run a 3 000-call version.
"""

from __future__ import annotations

import argparse
import gc
import resource
import sys
import time
import tracemalloc
import warnings
from collections import Counter
from typing import TextIO

import numpy as np


def _scene(robot_name: str):
    import ccbf_manip as cm

    if robot_name == "point_2d":
        return cm.Scene(
            [
                cm.Sphere("ball", 0.5, pose=[1.0, 0.0, 0.0]),
                cm.Box(
                    "crate", (0.4, 0.6, 0.2), rounding=0.05, pose={"position": [-0.8, 0.5, 0.0], "rpy": [0, 0, 0.4]}
                ),
                cm.Cylinder("pole", 0.2, 1.0, pose=[0.0, -1.0, 0.0]),
            ]
        )
    return cm.Scene(
        [
            cm.Cylinder("circle", 0.25, 1.0, pose=[1.2, 0.9, 0.0]),
            cm.Box("crate", (0.3, 0.3, 0.3), pose={"position": [-0.9, -1.2, 0.0], "rpy": [0, 0, 0.3]}),
            cm.Sphere("ball", 0.2, pose=[0.3, -1.6, 0.0]),
        ]
    )


def soak(
    calls: int = 100_000,
    *,
    seed: int = 0,
    robot=None,
    robot_name: str = "planar_4dof",
    restart: int = 500,
    warmup: int = 200,
    dt: float = 0.01,
    circulation: bool = True,
    progress_every: int = 0,
    progress_stream: TextIO | None = None,
) -> dict:
    """Run ``calls`` filter calls; return a dict of figures (see the module docstring).

    Args:
        calls:
            Number of filter calls.
        seed:
            Seed of the scene and of the configurations.
        robot_name:
            Registry name of the robot when ``robot`` is ``None``.
        dt:
            Euler step of the closed loop between two calls (s).
        circulation:
            Use the circulation row (the CCBF-QP) or not (the CBF-QP).
        progress_stream:
            Where progress lines go (default stderr).
        robot:
            A loaded :class:`~ccbf_manip.robot.Robot` (its name picks the scene), or ``None`` to
            load ``robot_name``.
        restart:
            Every ``restart`` calls q is re-drawn uniformly in the joint limits (possibly in
            penetration).
        warmup:
            Calls made before tracemalloc's baseline (they fill caches, solver workspaces).
        progress_every:
            If > 0, write a progress line (:func:`_progress_line`) to ``progress_stream`` (default
            stderr) after every ``progress_every`` calls and after the last one.
    """
    if progress_every < 0:
        raise ValueError(f"progress_every must be >= 0, got {progress_every}")
    stream = sys.stderr if progress_stream is None else progress_stream
    import ccbf_manip as cm

    warnings.simplefilter("ignore", DeprecationWarning)
    robot = cm.load_robot(robot_name) if robot is None else robot
    field = cm.DistanceField(robot, _scene(robot.name), self_collision=robot.name != "point_2d")
    ctrl = cm.CCBFController(field, circulation=circulation)
    rng = np.random.default_rng(seed)
    n = robot.nv
    box = ctrl.box if ctrl.box is not None else np.ones(n)

    def nominal() -> np.ndarray:
        kind = rng.random()
        if kind < 0.05:
            return np.zeros(n)
        if kind < 0.10:
            return rng.standard_normal(n) * 1e3  # far outside the box
        if kind < 0.15:
            return rng.standard_normal(n) * 1e-9
        return rng.uniform(-2.0, 2.0, n) * box

    q = robot.random_configuration(rng)
    statuses: Counter[str] = Counter()
    exceptions: list[str] = []
    nan_outputs = 0
    max_call, max_call_status = 0.0, ""
    growth_samples: list[int] = []
    baseline = 0
    t_start = 0.0
    gc.collect()
    for k in range(warmup + calls):
        done = k - warmup
        if progress_every and done > 0 and done % progress_every == 0:
            print(_progress_line(done, calls, t_start, len(exceptions), nan_outputs, baseline), file=stream, flush=True)
        if k == warmup:
            gc.collect()
            tracemalloc.start()
            baseline = tracemalloc.get_traced_memory()[0]
            rss0 = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
            t_start = time.perf_counter()
        if k % restart == 0:
            q = robot.random_configuration(rng)
        t0 = time.perf_counter()
        try:
            u, info = ctrl.filter(q, nominal())
        except Exception as exc:  # the soak's whole point: there must be none
            exceptions.append(f"call {k}: {type(exc).__name__}: {exc}")
            q = robot.random_configuration(rng)
            continue
        if k >= warmup and time.perf_counter() - t0 > max_call:
            max_call, max_call_status = time.perf_counter() - t0, f"{info.status}, {info.iterations} QP iterations"
        statuses[info.status] += 1
        if not (np.all(np.isfinite(u)) and np.all(np.isfinite(info.N)) and np.all(np.isfinite(info.T))):
            nan_outputs += 1
            u = np.zeros(n)
        q = robot.integrate(q, u * dt)
        q = np.clip(q, robot.lower, robot.upper)
        if k >= warmup and (k - warmup) % max(1, calls // 10) == 0:
            growth_samples.append(tracemalloc.get_traced_memory()[0] - baseline)
    wall = time.perf_counter() - t_start
    if progress_every and calls > 0:
        print(_progress_line(calls, calls, t_start, len(exceptions), nan_outputs, baseline), file=stream, flush=True)
    gc.collect()
    current, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    rss1 = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    return {
        "robot": robot.name,
        "calls": calls,
        "wall_time_s": wall,
        "time_per_call_us": 1e6 * wall / max(calls, 1),
        "max_call_ms": 1e3 * max_call,
        "max_call_status": max_call_status,
        "memory_growth_bytes": current - baseline,
        "memory_peak_bytes": peak - baseline,
        "growth_samples_bytes": growth_samples,
        "max_rss_growth_kb": rss1 - rss0,
        "exceptions": len(exceptions),
        "exception_messages": exceptions[:5],
        "nan_outputs": nan_outputs,
        "statuses": dict(statuses),
    }


def _progress_line(done: int, calls: int, t_start: float, exceptions: int, nan_outputs: int, baseline: int) -> str:
    """``soak: 5000/100000 calls (5%), 4.6 s, 0 exceptions, 0 NaN, traced +1.2 KiB, max RSS 210 MiB``."""
    traced = (tracemalloc.get_traced_memory()[0] - baseline) / 1024 if tracemalloc.is_tracing() else float("nan")
    rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024  # KiB on Linux
    return (
        f"soak: {done}/{calls} calls ({100 * done / max(calls, 1):.0f}%), {time.perf_counter() - t_start:.1f} s, "
        f"{exceptions} exceptions, {nan_outputs} NaN, traced {traced:+.1f} KiB, max RSS {rss:.0f} MiB"
    )


def main(argv=None) -> int:
    """Command-line entry point; returns the exit status."""
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--calls", type=int, default=100_000)
    p.add_argument("--robot", default="planar_4dof", choices=["planar_4dof", "point_2d"])
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--cbf", action="store_true", help="CBF-QP (no circulation row)")
    p.add_argument(
        "--progress-every",
        type=int,
        default=None,
        metavar="N",
        help="a progress line on stderr every N calls (default: every 5%% of --calls)",
    )
    p.add_argument("--quiet", action="store_true", help="no progress lines")
    a = p.parse_args(argv)
    if a.calls < 1:
        p.error(f"--calls must be >= 1, got {a.calls}")
    every = 0 if a.quiet else (a.progress_every if a.progress_every is not None else max(1, a.calls // 20))
    if every < 0:
        p.error(f"--progress-every must be >= 0, got {every}")
    s = soak(a.calls, seed=a.seed, robot_name=a.robot, circulation=not a.cbf, progress_every=every)
    print(f"robot            {s['robot']}  ({'CBF' if a.cbf else 'CCBF'}-QP)")
    print(f"calls            {s['calls']}")
    print(
        f"wall time        {s['wall_time_s']:.2f} s  ({s['time_per_call_us']:.0f} µs/call under tracemalloc,"
        f" slowest call {s['max_call_ms']:.1f} ms: {s['max_call_status']})"
    )
    print(
        f"memory growth    {s['memory_growth_bytes'] / 1024:.1f} KiB traced after warm-up"
        f" (peak {s['memory_peak_bytes'] / 1024:.1f} KiB; max-RSS growth {s['max_rss_growth_kb']} KiB)"
    )
    print(f"growth samples   {[round(b / 1024, 1) for b in s['growth_samples_bytes']]} KiB")
    print(f"exceptions       {s['exceptions']}  {s['exception_messages']}")
    print(f"NaN outputs      {s['nan_outputs']}")
    print(f"statuses         {s['statuses']}")
    return 0 if s["exceptions"] == 0 and s["nan_outputs"] == 0 else 1


if __name__ == "__main__":
    raise SystemExit(main())
