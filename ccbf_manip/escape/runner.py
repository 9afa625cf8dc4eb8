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

from .rollout import CONTROLLERS, run_rollout
from .suites import SUITES, generate_scene

__all__ = ["SuiteResult", "run_suite", "scene_task"]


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
    if scheduler is None and workers == 0:
        res.scenes, res.rollouts = _run_local(
            robot,
            suite,
            scenes,
            seed,
            controllers,
            duration,
            oracle_time,
            _bar(scenes * (1 + len(controllers)), progress, desc),
        )
    else:
        n = workers if workers is not None else (os.cpu_count() or 1)
        if n < 1 and scheduler is None:
            raise ValueError(f"workers must be >= 0, got {workers}")
        res.workers = n if scheduler is None else 0
        res.scenes, res.rollouts = _run_dask(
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


def _run_local(
    robot: str,
    suite: str,
    scenes: int,
    seed: int,
    controllers: Sequence[str],
    duration: float | None,
    oracle_time: float | None,
    bar: Any,
) -> tuple[list[dict[str, Any]], list[dict[str, Any]]]:
    out_scenes: list[dict[str, Any]] = []
    rows: list[dict[str, Any]] = []
    for i in range(scenes):
        sc = scene_task(robot, suite, seed, i, duration, oracle_time)
        out_scenes.append(sc)
        _tick(bar)
        for c in controllers:
            rows.append(rollout_task(sc["spec"], c, duration))
            _tick(bar)
    _close(bar)
    return out_scenes, rows


def _tick(bar) -> None:
    if bar is not None:
        bar.update(1)


def _close(bar) -> None:
    if bar is not None:
        bar.close()


def _run_dask(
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
    from distributed import Client, LocalCluster, as_completed

    cluster = None
    if scheduler is None:
        cluster = LocalCluster(
            n_workers=n, threads_per_worker=1, processes=True, dashboard_address=None, silence_logs=40
        )
        client = Client(cluster)
    else:
        client = Client(scheduler)
    try:
        tag = f"{robot}-{suite}-{seed}"
        futures = [
            client.submit(scene_task, robot, suite, seed, i, duration, oracle_time, key=f"scene-{tag}-{i}", pure=False)
            for i in range(scenes)
        ]
        by_index: dict[int, dict[str, Any]] = {}
        rows: list[dict[str, Any]] = []
        ac = as_completed(futures)
        for fut in ac:
            value = fut.result()
            if "spec" in value:
                i = int(value["spec"]["index"])
                by_index[i] = value
                for c in controllers:
                    ac.add(
                        client.submit(
                            rollout_task, value["spec"], c, duration, key=f"rollout-{tag}-{i}-{c}", pure=False
                        )
                    )
            else:
                rows.append(value)
            _tick(bar)
            fut.release()
        return [by_index[i] for i in range(scenes)], rows
    finally:
        _close(bar)
        client.close()
        if cluster is not None:
            cluster.close()
