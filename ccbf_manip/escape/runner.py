r"""Escape sweeps on ``dask.distributed``: scenes × controllers, results independent of the workers.

:func:`run_suite` submits one task per scene (generate the seeded scene, then plan it with the
OMPL oracle) and, as each scene spec comes back, one task per (scene, controller) rollout.
Tasks ship :class:`~ccbf_manip.escape.suites.SceneSpec` dicts (numbers and strings), never
Pinocchio objects; each worker process loads a robot once (``suites.robot_for`` is cached per
process). A rollout is a deterministic function of its spec, so the controller results do not
depend on the number of workers or on the order in which tasks run (checked by
``tests/escape/test_runner.py``). Planner *times* are wall-clock measurements and do vary.

By default a :class:`distributed.LocalCluster` of ``workers`` processes with one thread each is
started and closed; ``scheduler="tcp://HOST:8786"`` uses an existing cluster instead (start one
with ``dask scheduler`` and ``dask worker tcp://HOST:8786 --nthreads 1`` on each machine, with
ccbf-manip installed there). ``workers=0`` runs everything in this process (no Dask).
"""

from __future__ import annotations

import os
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

from .._optional import require
from .rollout import CONTROLLERS, run_rollout
from .suites import SUITES, generate_scene

__all__ = ["SuiteResult", "run_suite", "run_two_stage", "scene_task"]


@dataclass
class SuiteResult:
    """Everything a sweep produced (JSON-able through :meth:`to_dict`).

    Attributes:
        robot, suite, seed, controllers:
            What was run.
        scenes:
            One dict per scene, in index order: ``spec`` (a SceneSpec dict) and ``oracle``
            (an OracleResult dict, or None when the oracle was off).
        rollouts:
            One row per (scene, controller) (see :func:`~ccbf_manip.escape.rollout.run_rollout`),
            sorted by scene index then controller order.
        workers, scheduler, wall_time:
            How it ran.
    """

    robot: str
    suite: str
    seed: int
    controllers: tuple[str, ...]
    scenes: list[dict[str, Any]] = field(default_factory=list)
    rollouts: list[dict[str, Any]] = field(default_factory=list)
    workers: int = 0
    scheduler: str | None = None
    wall_time: float = 0.0
    options: dict[str, Any] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        """JSON-able dict."""
        return {
            "robot": self.robot,
            "suite": self.suite,
            "seed": self.seed,
            "controllers": list(self.controllers),
            "scenes": self.scenes,
            "rollouts": self.rollouts,
            "workers": self.workers,
            "scheduler": self.scheduler,
            "wall_time": self.wall_time,
            "options": self.options,
        }

    def outcomes(self) -> list[tuple[Any, ...]]:
        """(index, controller, status, penetration, steps) per rollout: the worker-independent part."""
        return [(r["index"], r["controller"], r["status"], r["penetration"], r["steps"]) for r in self.rollouts]


def scene_task(
    robot: str, suite: str, seed: int, index: int, duration: float | None, oracle_time: float | None
) -> dict[str, Any]:
    """Generate scene ``index`` and (if ``oracle_time``) plan it: ``{"spec": ..., "oracle": ...}``."""
    spec = generate_scene(robot, suite, seed=seed, index=index, duration=duration)
    result: dict[str, Any] = {"spec": spec.to_dict(), "oracle": None}
    if oracle_time:
        from .oracle import solvable

        result["oracle"] = solvable(spec, time_limit=oracle_time).to_dict()
    return result


def rollout_task(spec: dict[str, Any], controller: str, duration: float | None) -> dict[str, Any]:
    """One rollout (a Dask task)."""
    return run_rollout(spec, controller, duration=duration)


def _check(robot: str, suite: str, scenes: int, controllers: Sequence[str]) -> None:
    from .suites import ROBOTS

    if robot not in ROBOTS:
        raise ValueError(f"robot must be one of {sorted(ROBOTS)}, got {robot!r}")
    if suite not in SUITES:
        raise ValueError(f"suite must be one of {sorted(SUITES)}, got {suite!r}")
    if not (isinstance(scenes, int) and scenes >= 1):
        raise ValueError(f"scenes must be an int >= 1, got {scenes!r}")
    bad = [c for c in controllers if c not in CONTROLLERS]
    if bad or not controllers:
        raise ValueError(f"controllers must be a non-empty subset of {sorted(CONTROLLERS)}, got {list(controllers)!r}")


def _bar(total: int, progress: bool, desc: str):
    if not progress:
        return None
    from tqdm import tqdm

    return tqdm(total=total, desc=desc, unit="task", leave=False, disable=None)


def run_suite(
    *,
    robot: str,
    suite: str,
    scenes: int,
    seed: int = 0,
    controllers: Sequence[str] = ("cbf", "ccbf", "ccbf_auto"),
    workers: int | None = None,
    scheduler: str | None = None,
    progress: bool = True,
    duration: float | None = None,
    oracle_time: float | None = 3.0,
) -> SuiteResult:
    """Run ``controllers`` on scenes 0 … ``scenes`` − 1 of ``(robot, suite, seed)``.

    Args:
        robot:
            Registry name of the robot.
        suite:
            Name of the suite (:func:`~ccbf_manip.escape.suites.generate_scene`).
        scenes:
            How many scenes of the suite to run.
        seed:
            Seed of the scene generator.
        controllers:
            Subset of :data:`~ccbf_manip.escape.rollout.CONTROLLERS`.
        workers:
            Worker processes of the LocalCluster (default: ``os.cpu_count()``); ``0``: run in this
            process without Dask. Ignored with ``scheduler``.
        scheduler:
            Address of an existing Dask scheduler (``"tcp://HOST:8786"``).
        progress:
            Show a tqdm progress bar (tasks done).
        duration:
            Simulated horizon (s); default per suite (20 s ``single``, 30 s otherwise).
        oracle_time:
            OMPL budget per scene (s); ``None`` or 0 skips the oracle.
    """
    controllers = tuple(controllers)
    _check(robot, suite, scenes, controllers)
    t0 = time.perf_counter()
    res = SuiteResult(
        robot,
        suite,
        int(seed),
        controllers,
        scheduler=scheduler,
        options={"duration": duration, "oracle_time": oracle_time},
    )
    desc = f"escape {robot}/{suite}"
    n = 0 if (scheduler is None and workers == 0) else (workers if workers is not None else (os.cpu_count() or 1))
    if n < 1 and scheduler is None and workers != 0:
        raise ValueError(f"workers must be >= 0, got {workers}")
    res.workers = n if scheduler is None else 0
    res.scenes, res.rollouts = _run(
        robot,
        suite,
        scenes,
        seed,
        controllers,
        duration,
        oracle_time,
        n,
        scheduler,
        _bar(scenes * (1 + len(controllers)), progress, desc),
    )
    order = {c: k for k, c in enumerate(controllers)}
    res.rollouts.sort(key=lambda r: (r["index"], order[r["controller"]]))
    res.wall_time = time.perf_counter() - t0
    return res


def _report(on_result: Any, stage: int, value: Any) -> None:
    if on_result is not None:
        on_result(stage, value)


def _tick(bar) -> None:
    if bar is not None:
        bar.update(1)


def _close(bar) -> None:
    if bar is not None:
        bar.close()


Task = tuple[Any, tuple[Any, ...], str]  # (function, arguments, Dask key)


def run_two_stage(
    first: Sequence[Task],
    expand: Any,
    *,
    workers: int,
    scheduler: str | None = None,
    bar: Any = None,
    on_result: Any = None,
) -> tuple[list[Any], list[Any]]:
    """Run ``first`` tasks and, as each result comes back, the tasks ``expand(result)`` returns.

    ``on_result(stage, value)`` (stage 1 or 2), if given, is called in this process as each
    result arrives (e.g. to save partial results of a long sweep).

    On a :class:`distributed.LocalCluster` of ``workers`` one-thread processes (closed at the
    end), on the cluster at ``scheduler``, or in this process when ``workers == 0`` and no
    scheduler is given. Returns (first-stage results in completion order, second-stage results
    in completion order); callers sort them.
    """
    if scheduler is None and workers == 0:
        done: list[Any] = []
        rows: list[Any] = []
        for fn, args, _ in first:
            value = fn(*args)
            done.append(value)
            _report(on_result, 1, value)
            _tick(bar)
            for fn2, args2, _ in expand(value):
                rows.append(fn2(*args2))
                _report(on_result, 2, rows[-1])
                _tick(bar)
        _close(bar)
        return done, rows
    require("distributed", extra="escape", needed_by="the Dask runner (ccbf_manip.escape.runner)")
    from distributed import Client, LocalCluster, as_completed

    cluster = None
    if scheduler is None:
        cluster = LocalCluster(
            n_workers=workers, threads_per_worker=1, processes=True, dashboard_address=None, silence_logs=40
        )
        client = Client(cluster)
    else:
        client = Client(scheduler)
    try:
        stage1 = {client.submit(fn, *args, key=key, pure=False) for fn, args, key in first}
        done, rows = [], []
        ac = as_completed(list(stage1))
        for fut in ac:
            value = fut.result()
            if fut in stage1:
                done.append(value)
                _report(on_result, 1, value)
                for fn2, args2, key2 in expand(value):
                    ac.add(client.submit(fn2, *args2, key=key2, pure=False))
            else:
                rows.append(value)
                _report(on_result, 2, value)
            _tick(bar)
            fut.release()
        return done, rows
    finally:
        _close(bar)
        _shutdown(client, cluster)


def _shutdown(client: Any, cluster: Any) -> None:
    """Close the client and the local cluster.

    A slow shutdown (a loaded machine: nannies time out) warns instead of discarding the
    results already collected.
    """
    import warnings

    try:
        client.close()
        if cluster is not None:
            cluster.close()
    except (TimeoutError, OSError) as exc:
        warnings.warn(
            f"Dask cluster did not shut down cleanly ({type(exc).__name__}: {exc})", RuntimeWarning, stacklevel=2
        )


def _run(
    robot: str,
    suite: str,
    scenes: int,
    seed: int,
    controllers: Sequence[str],
    duration: float | None,
    oracle_time: float | None,
    n: int,
    scheduler: str | None,
    bar: Any,
) -> tuple[list[dict[str, Any]], list[dict[str, Any]]]:
    tag = f"{robot}-{suite}-{seed}"
    first = [(scene_task, (robot, suite, seed, i, duration, oracle_time), f"scene-{tag}-{i}") for i in range(scenes)]

    def expand(value: dict[str, Any]) -> list[Task]:
        i = int(value["spec"]["index"])
        return [(rollout_task, (value["spec"], c, duration), f"rollout-{tag}-{i}-{c}") for c in controllers]

    done, rows = run_two_stage(first, expand, workers=n, scheduler=scheduler, bar=bar)
    by_index = {int(v["spec"]["index"]): v for v in done}
    return [by_index[i] for i in range(scenes)], rows
