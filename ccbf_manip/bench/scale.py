"""Scaling benchmark: the filter step against the C++ floor as obstacles are added.

``python -m ccbf_manip.bench --obstacles K1,K2,... [--memory N]``.

``--obstacles K1,K2,...`` instead scales the scene: panda, K random small
obstacles (spheres, boxes, cylinders, capsules of 2–6 cm, seeded) in a 2 m cube around the
robot, kept clear of the reference path. For each K, every step times, at the same q: the
filter (culling on, the default), the filter with ``culling=False``, the C++ floor on all pairs (computeJointJacobians + updateGeometryPlacements + computeDistances, + one
warm QP) and the *culled floor*: the same on the pairs closer than the culling threshold
only (F_i < min F + cutoff·h, read from the all-pairs results: an oracle no bound can beat).
It prints pairs, pairs the filter queried (median), median/p95/p99 and the ratios.

The four are interleaved in blocks of ``--block`` consecutive steps (default :data:`BLOCK`):
the filter on steps k…k+B−1, then the unculled filter on the same steps, then the floors, so
that slow drifts of the machine hit all four alike while each runs with its own data in the
caches, as it would in a control loop. ``--block 1`` interleaves them step by step.

``--memory N`` runs N filter calls at the largest K and prints the tracemalloc and RSS growth.
"""

from __future__ import annotations

import argparse
import math
import os
import time
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from ..control.filter import CCBFController
from ..control.qp import QPRows
from ..field import DistanceField
from ..robot import Robot, load_robot
from ..scene.scene import Scene
from ..scene.shapes import Box, Capsule, Cylinder, Sphere
from ..terms.coal_results import compiled_status
from .floor import NS, floor_geometry_data, floor_qp, floor_times, rate_line, rates, reference_path

__all__ = ["BLOCK", "ObstacleSetup", "make_obstacle_setup", "obstacles_main", "run_obstacles"]

#: steps per interleaved block (module doc). Per-step interleaving (``--block 1``) runs three
#: other geometry models of 1.6k–4.8k pairs between two filter steps, whose data evicts the
#: filter's from the caches: measured at K = 100 (same code, quiet machine), filter median
#: 378 µs step by step against 281 µs in blocks of 50 (the floors: 910 and 896 µs).
BLOCK = 50


@dataclass
class ObstacleSetup:
    """K random obstacles around the panda, two controllers (culling on / off), the path."""

    K: int
    scene: Scene
    field: DistanceField
    controller: CCBFController
    baseline: CCBFController  # culling=False
    q_ref: np.ndarray
    v_ref: np.ndarray


def _random_obstacle(name: str, rng: np.random.Generator, centre: np.ndarray, half: float):
    pose = centre + rng.uniform(-half, half, 3)
    size = rng.uniform(0.02, 0.06)
    kind = int(rng.integers(4))
    if kind == 0:
        return Sphere(name, size / 2, pose=pose)
    if kind == 1:
        return Box(name, tuple(rng.uniform(0.02, 0.06, 3)), pose=pose)
    if kind == 2:
        return Cylinder(name, size / 3, size, pose=pose)
    return Capsule(name, size / 4, size, pose=pose)


def make_obstacle_setup(
    robot: Robot,
    K: int,
    *,
    steps: int,
    seed: int = 0,
    self_collision: bool = True,
    dt: float = 0.005,
    clearance: float = 0.03,
) -> ObstacleSetup:
    """Panda and K random small obstacles in a 2 m cube around it (seeded).

    None is closer than ``clearance`` to the robot along the reference path (checked every
    20th step).
    """
    rng = np.random.default_rng(seed)
    q_ref, v_ref = reference_path(robot, steps, dt, np.random.default_rng(seed), 0.5)
    centre = np.array([0.0, 0.0, 0.5])
    obstacles = [_random_obstacle(f"obs{i}", rng, centre, 1.0) for i in range(K)]
    for _ in range(50):
        probe = DistanceField(robot, Scene(obstacles), joint_limits=False)
        worst = np.full(K, math.inf)
        obs_of_pair = np.array([int(lab.rsplit(" | obs", 1)[1]) for lab in probe.labels])
        for k in range(0, steps, 20):
            d = probe.pair_distances(q_ref[k])
            np.minimum.at(worst, obs_of_pair, d)
        bad = np.flatnonzero(worst < clearance)
        if not bad.size:
            break
        for i in bad:
            obstacles[i] = _random_obstacle(f"obs{i}", rng, centre, 1.0)
    else:
        raise RuntimeError(f"could not place {K} obstacles clear of the path")
    scene = Scene(obstacles)
    field = DistanceField(robot, scene, self_collision=self_collision)
    base = DistanceField(robot, scene, self_collision=self_collision, culling=False)
    return ObstacleSetup(K, scene, field, CCBFController(field), CCBFController(base), q_ref, v_ref)


def run_obstacles(setup: ObstacleSetup, *, warmup: int = 100, block: int = BLOCK) -> dict:
    """Per-step timings (ns) of the filter, with and without culling, and of both floors.

    The filter (culling on/off), the all-pairs floor and the culled floor run at the same q,
    interleaved in blocks of ``block`` consecutive steps (module doc).
    """
    field, ctrl = setup.field, setup.controller
    model = field.robot.model
    data = model.createData()
    gm = field.geometry_model
    g_all, g_cull = floor_geometry_data(field), floor_geometry_data(field)
    n_pairs = len(gm.collisionPairs)
    slack = field.cutoff * field.h
    qp = floor_qp(ctrl)
    rows = QPRows(ctrl.n, ctrl._n_user)
    results = list(g_all.distanceResults)
    K = setup.q_ref.shape[0]
    keys = ("filter", "baseline", "kin", "place", "dist", "qp", "cull_dist", "computed", "oracle")
    out = {k: np.zeros(K, dtype=np.int64) for k in keys}
    perf = time.perf_counter_ns
    block = max(int(block), 1)
    n_warm = min(warmup, K)
    # (steps, timed): the warm-up blocks first, untimed
    chunks = [(range(i, min(i + block, n_warm)), False) for i in range(0, n_warm, block)]
    chunks += [(range(i, min(i + block, K)), True) for i in range(0, K, block)]
    for ks, timed in chunks:
        infos, near_sets = {}, {}
        for k in ks:
            t0 = perf()
            _, infos[k] = ctrl.filter(setup.q_ref[k], setup.v_ref[k])
            t1 = perf()
            if timed:
                out["filter"][k], out["computed"][k] = t1 - t0, field.n_computed
        for k in ks:
            t0 = perf()
            setup.baseline.filter(setup.q_ref[k], setup.v_ref[k])
            t1 = perf()
            if timed:
                out["baseline"][k] = t1 - t0
        for k in ks:
            info = infos[k]
            times = floor_times(model, data, gm, g_all, setup.q_ref[k], setup.v_ref[k], info, ctrl, rows, qp)
            # the culled floor's pairs: F_i < min F + cutoff·h (oracle, from the all-pairs results)
            d = np.fromiter((r.min_distance for r in results), float, n_pairs)
            f = field.pairs._to_values(d)
            f_min = (
                float(f.min()) if info.evaluation is None else min(float(f.min()), float(info.evaluation.values.min()))
            )
            near_sets[k] = np.flatnonzero(f < f_min + slack)
            if timed:
                out["kin"][k], out["place"][k], out["dist"][k], out["qp"][k] = times[:4]
                out["oracle"][k] = near_sets[k].size
        for k in ks:
            g_cull.deactivateAllCollisionPairs()
            for i in near_sets[k].tolist():
                g_cull.activateCollisionPair(i)
            t0 = perf()
            pin.computeJointJacobians(model, data, setup.q_ref[k])
            pin.updateGeometryPlacements(model, data, gm, g_cull)
            pin.computeDistances(gm, g_cull)
            t1 = perf()
            if timed:
                out["cull_dist"][k] = t1 - t0
    out["dist_floor"] = out["kin"] + out["place"] + out["dist"]
    out["floor"] = out["dist_floor"] + out["qp"]
    out["cull_floor"] = out["cull_dist"] + out["qp"]
    return out


def obstacles_main(args: argparse.Namespace, Ks: list[int]) -> dict:
    """The scaling benchmark of the parsed command line, for each K: prints the table, returns the figures (µs)."""
    robot = load_robot("panda")
    print(
        f"ccbf_manip.bench --obstacles — panda (n = {robot.nv}), K random obstacles (2–6 cm) in a 2 m cube, "
        f"self-collision {'off' if args.no_self_collision else 'on'}, {args.steps} timed steps per K "
        f"after {args.warmup} warm-up; medians, the four timings interleaved in blocks of "
        f"{getattr(args, 'block', BLOCK)} steps [µs]; Coal results: {compiled_status()}"
    )
    head = (
        f"{'K':>5s}{'pairs':>7s}{'queried':>8s}{'oracle':>7s} | {'filter':>7s}{'p95':>7s}{'p99':>7s} | "
        f"{'no cull':>8s} | {'floor':>7s}{'dist fl':>8s}{'cull fl':>8s} | "
        f"{'f/floor':>8s}{'f/dist':>7s}{'f/cull':>7s}{'nocull/fl':>10s}"
    )
    print(head)
    summary: dict = {}
    for K in Ks:
        setup = make_obstacle_setup(
            robot, K, steps=args.steps, seed=args.seed, self_collision=not args.no_self_collision
        )
        res = run_obstacles(setup, warmup=args.warmup, block=getattr(args, "block", BLOCK))
        med = {k: float(np.median(v)) * (1.0 if k in ("computed", "oracle") else NS) for k, v in res.items()}
        p95, p99 = (float(np.percentile(res["filter"], p)) * NS for p in (95, 99))
        n_pairs = len(setup.field.geometry_model.collisionPairs)
        row = dict(med, pairs=n_pairs, p95=p95, p99=p99)
        row["ratio_floor"] = med["filter"] / med["floor"]
        row["ratio_dist_floor"] = med["filter"] / med["dist_floor"]
        row["ratio_cull_floor"] = med["filter"] / med["cull_floor"]
        summary[K] = row
        print(
            f"{K:5d}{n_pairs:7d}{med['computed']:8.0f}{med['oracle']:7.0f} | {med['filter']:7.0f}{p95:7.0f}{p99:7.0f} | "
            f"{med['baseline']:8.0f} | {med['floor']:7.0f}{med['dist_floor']:8.0f}{med['cull_floor']:8.0f} | "
            f"{row['ratio_floor']:8.2f}{row['ratio_dist_floor']:7.2f}{row['ratio_cull_floor']:7.2f}"
            f"{med['baseline'] / med['floor']:10.2f}",
            flush=True,
        )
        if getattr(args, "hz", False):
            row.update(rates(res["filter"]))
            print(rate_line(f"K = {K} filter", res["filter"]), flush=True)
    print(
        "  queried: pairs Coal was asked for by the filter; oracle: pairs with F_i < min F + cutoff·h; floor: "
        "kinematics + placements + computeDistances on all pairs + 1 warm QP; dist fl: the same without the QP; "
        "cull fl: the floor on the oracle pairs only"
    )
    for K, target in ((100, 0.35), (300, 0.25)):
        if K in summary:
            r = summary[K]["ratio_dist_floor"]
            print(
                f"  K = {K}: filter / unculled distance floor = {r:.2f} (target ≤ {target}: "
                f"{'met' if r <= target else 'NOT met'})"
            )
    if args.memory:
        summary["memory"] = _memory(
            robot, max(Ks), args.memory, seed=args.seed, self_collision=not args.no_self_collision
        )
    return summary


def _rss_kib() -> int:
    with open("/proc/self/statm") as fh:
        return int(fh.read().split()[1]) * (os.sysconf("SC_PAGE_SIZE") // 1024)


def _memory(robot: Robot, K: int, calls: int, *, seed: int, self_collision: bool) -> dict:
    """Memory growth over ``calls`` filter calls at K obstacles (after a warm-up).

    tracemalloc (the Python heap) slows every call ~5x, so it traces only the first
    ``min(calls, 10000)`` calls; the process's resident set size is read at 10 %, 50 % and 100 %.
    """
    import tracemalloc

    setup = make_obstacle_setup(robot, K, steps=1000, seed=seed, self_collision=self_collision)
    ctrl, qs, vs = setup.controller, setup.q_ref, setup.v_ref
    for k in range(1000):
        ctrl.filter(qs[k], vs[k])
    traced = min(calls, 10_000)
    tracemalloc.start()
    base_py, base_rss = tracemalloc.get_traced_memory()[0], _rss_kib()
    print(f"  memory, K = {K}: {calls} filter calls (tracemalloc over the first {traced}; RSS: the process)")
    marks = sorted({calls // 10, calls // 2, calls})
    out: dict = {}
    t0 = time.perf_counter()
    for i in range(calls):
        k = i % 1000
        ctrl.filter(qs[k], vs[k])
        if i + 1 == traced:
            py = tracemalloc.get_traced_memory()[0] - base_py
            tracemalloc.stop()
            out["python_bytes"] = {traced: py}
            print(f"    after {traced:7d} calls: Python heap {py / 1024:+8.1f} KiB (tracemalloc stopped)", flush=True)
        if i + 1 in marks:
            rss = _rss_kib() - base_rss
            out[i + 1] = {"rss_kib": rss}
            print(f"    after {i + 1:7d} calls: RSS {rss:+7d} KiB ({time.perf_counter() - t0:.0f} s)", flush=True)
    if tracemalloc.is_tracing():
        tracemalloc.stop()
    return out
