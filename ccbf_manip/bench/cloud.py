r"""Cost of point-cloud obstacles: ``set_points`` and the filter step, against 3 primitives, in one run.

``python -m ccbf_manip.bench --cloud [--points 2000,20000,200000] [--steps N] [--memory N]``
(also ``python -m ccbf_manip.bench.cloud``).

Set-up: the panda among three primitives (a box, a sphere, a cylinder) near the arm, and, for each
point count N, one :class:`~ccbf_manip.scene.PointCloud` of N points sampled on the surfaces of the
same primitives (1 mm noise) as the only obstacle. The configuration follows a smooth sinusoid
around ``robot.q0`` (:func:`~.floor.reference_path`) with u_d its velocity. At every step, at the
same q, the benchmark times, interleaved: ``filter(q, u_d)`` with the primitives (the baseline)
and with each cloud, ``scene.set_points`` of a fresh N-point frame (voxelising and the
voxel blocks), and the NumPy reference voxelisation of the same frame
(:func:`~ccbf_manip.scene.cloud.voxels_at`, what ``set_points`` runs without the compiled
``voxelize``). It prints median and p95 of each, the ratio of the cloud's filter median to the
baseline's, and how each median grows from one point count to the next. ``--memory N``: N more ``set_points`` + ``filter`` cycles at the largest cloud and the
resident-memory growth between the first and the last tenth.
"""

from __future__ import annotations

import argparse
import itertools
import time
from typing import Any

import numpy as np

from ..control.filter import CCBFController
from ..field import DistanceField
from ..robot import load_robot
from ..scene.cloud import CompiledVoxels, PointCloud, choose_voxels, voxels_at
from ..scene.scene import Scene
from ..scene.shapes import Box, Capsule, Cylinder, Sphere
from .floor import reference_path

__all__ = ["cloud_main", "primitives", "surface_cloud", "surface_samples"]


def primitives() -> list[Any]:
    """The three primitives of the baseline (clear of the reference path)."""
    return [
        Box("box", size=(0.2, 0.3, 0.2), pose=[0.55, -0.35, 0.2]),
        Sphere("sphere", radius=0.1, pose=[0.45, 0.35, 0.55]),
        Cylinder("cylinder", radius=0.06, length=0.4, pose=[-0.3, 0.4, 0.4]),
    ]


def surface_cloud(obstacles: list[Any], n: int, rng: np.random.Generator, noise: float = 0.001) -> np.ndarray:
    """``n`` world points on the surfaces of boxes, spheres, cylinders and capsules (area-weighted), noisy."""
    areas = []
    for o in obstacles:
        if isinstance(o, Box):
            a, b, c = o.size
            areas.append(2 * (a * b + b * c + a * c))
        elif isinstance(o, Sphere):
            areas.append(4 * np.pi * o.radius**2)
        elif isinstance(o, Cylinder):
            areas.append(2 * np.pi * o.radius * (o.length + o.radius))
        else:
            areas.append(2 * np.pi * o.radius * (o.length + 2 * o.radius))
    counts = rng.multinomial(n, np.array(areas) / sum(areas))
    pts = np.concatenate([surface_samples(o, int(k), rng) for o, k in zip(obstacles, counts, strict=True)])
    return pts + rng.normal(0.0, noise, pts.shape) if noise > 0 else pts


def surface_samples(obstacle: Any, n: int, rng: np.random.Generator) -> np.ndarray:
    """``n`` world points uniformly on the surface of a box, sphere, cylinder or capsule."""
    if isinstance(obstacle, Box):
        h = np.asarray(obstacle.size) / 2.0
        area = np.array([h[1] * h[2], h[0] * h[2], h[0] * h[1]])
        axis = rng.choice(3, n, p=area / area.sum())
        pts = rng.uniform(-h, h, (n, 3))
        pts[np.arange(n), axis] = rng.choice([-1.0, 1.0], n) * h[axis]
    elif isinstance(obstacle, Sphere):
        u = rng.normal(size=(n, 3))
        pts = obstacle.radius * u / np.linalg.norm(u, axis=1, keepdims=True)
    elif isinstance(obstacle, (Cylinder, Capsule)):
        r, half = obstacle.radius, obstacle.length / 2.0
        th = rng.uniform(0.0, 2 * np.pi, n)
        # side 2πr·2h against the caps 2πr² (cylinder) or the two half spheres 4πr² (capsule)
        p_side = 2 * half / (2 * half + (r if isinstance(obstacle, Cylinder) else 2 * r))
        pts = np.stack((r * np.cos(th), r * np.sin(th), rng.uniform(-half, half, n)), axis=1)
        k = rng.random(n) >= p_side
        m = int(k.sum())
        if isinstance(obstacle, Cylinder):
            rad = r * np.sqrt(rng.random(m))
            pts[k] = np.stack((rad * np.cos(th[k]), rad * np.sin(th[k]), rng.choice([-half, half], m)), axis=1)
        else:
            u = rng.normal(size=(m, 3))
            u = r * u / np.linalg.norm(u, axis=1, keepdims=True)
            u[:, 2] += np.sign(u[:, 2]) * half
            pts[k] = u
    else:
        raise TypeError(type(obstacle).__name__)
    R, t = np.asarray(obstacle.pose.rotation), np.asarray(obstacle.pose.translation)
    return pts @ R.T + t


def _rss() -> int:
    """Resident memory (bytes) of this process (Linux /proc; 0 elsewhere)."""
    try:
        with open("/proc/self/statm") as f:
            import os

            return int(f.read().split()[1]) * os.sysconf("SC_PAGE_SIZE")
    except (OSError, ValueError, IndexError):
        return 0


def _ms(ns: np.ndarray) -> tuple[float, float]:
    p = np.percentile(ns, [50, 95]) * 1e-6
    return float(p[0]), float(p[1])


def cloud_main(args: argparse.Namespace, counts: list[int]) -> dict:
    """Run the benchmark (module doc) and print its table; returns the figures (ms)."""
    robot = load_robot(args.robot)
    rng = np.random.default_rng(args.seed)
    prims = primitives()
    base_ctrl = CCBFController(DistanceField(robot, Scene(prims), self_collision=True))
    frames = {n: [surface_cloud(prims, n, rng) for _ in range(4)] for n in counts}
    clouds: dict[int, tuple[Scene, CCBFController, PointCloud]] = {}
    for n in counts:
        cloud = PointCloud("camera", frames[n][0], resolution=args.resolution)
        scene = Scene([cloud])
        clouds[n] = (scene, CCBFController(DistanceField(robot, scene, self_collision=True)), cloud)
    steps = args.steps
    q_ref, v_ref = reference_path(robot, steps + args.warmup, 0.01, rng, 0.35)
    t_base = np.zeros(steps, dtype=np.int64)
    t_filter = {n: np.zeros(steps, dtype=np.int64) for n in counts}
    t_set = {n: np.zeros(steps, dtype=np.int64) for n in counts}
    t_ref = {n: np.zeros(steps, dtype=np.int64) for n in counts}
    statuses: dict[int, set[str]] = {n: set() for n in counts}
    clock = time.perf_counter_ns
    for k in range(steps + args.warmup):
        q, ud = q_ref[k], v_ref[k]
        j = k - args.warmup
        t0 = clock()
        base_ctrl.filter(q, ud)
        t1 = clock()
        if j >= 0:
            t_base[j] = t1 - t0
        for n in counts:
            scene, ctrl, _ = clouds[n]
            frame = frames[n][k % 4]
            t0 = clock()
            scene.set_points("camera", frame, stamp=k)
            t1 = clock()
            _, info = ctrl.filter(q, ud)
            t2 = clock()
            voxels_at(frame, clouds[n][2].voxel_size)
            t3 = clock()
            if j >= 0:
                t_set[n][j], t_filter[n][j], t_ref[n][j] = t1 - t0, t2 - t1, t3 - t2
                statuses[n].add(str(info.status))
    base = _ms(t_base)
    print(f"robot {robot.name}, {steps} steps (after {args.warmup} warm-up), resolution {args.resolution} m")
    term = clouds[counts[0]][1].field.clouds
    search = "compiled (ccbf_manip_native.CloudSearch)" if term.compiled_search else "NumPy"
    print(f"point-cloud search: {search}")
    compiled = isinstance(choose_voxels(), CompiledVoxels)
    print(f"voxelisation in set_points: {'compiled (ccbf_manip_native.voxelize)' if compiled else 'NumPy'}")
    print(f"baseline: 3 primitives, filter step median {base[0]:.3f} ms, p95 {base[1]:.3f} ms")
    print(
        f"{'points':>8} {'voxels':>7} {'set_points med':>15} {'p95':>7} {'NumPy ref med':>14} {'filter med':>11} "
        f"{'p95':>7} {'ratio':>6}  status"
    )
    out: dict[str, Any] = {"baseline_filter_ms": base}
    for n in counts:
        s, f, r = _ms(t_set[n]), _ms(t_filter[n]), _ms(t_ref[n])
        voxels = int(clouds[n][2].centres.shape[0])
        ratio = f[0] / base[0]
        print(
            f"{n:>8} {voxels:>7} {s[0]:>12.3f} ms {s[1]:>7.3f} {r[0]:>11.3f} ms {f[0]:>8.3f} ms {f[1]:>7.3f} "
            f"{ratio:>6.2f}  {','.join(sorted(statuses[n]))}"
        )
        out[str(n)] = {"set_points_ms": s, "filter_ms": f, "reference_voxels_ms": r, "ratio": ratio, "voxels": voxels}
    for a, b in itertools.pairwise(counts):
        sa, sb = out[str(a)], out[str(b)]
        print(
            f"{a} -> {b} points (x{b / a:g}): set_points x{sb['set_points_ms'][0] / sa['set_points_ms'][0]:.2f}, "
            f"NumPy reference x{sb['reference_voxels_ms'][0] / sa['reference_voxels_ms'][0]:.2f}, "
            f"filter step x{sb['filter_ms'][0] / sa['filter_ms'][0]:.2f}"
        )
    if args.memory:
        n = max(counts)
        scene, ctrl, _ = clouds[n]
        rss = np.zeros(args.memory, dtype=np.int64)
        for k in range(args.memory):
            scene.set_points("camera", frames[n][k % 4], stamp=k)
            ctrl.filter(q_ref[k % len(q_ref)], v_ref[k % len(v_ref)])
            rss[k] = _rss()
        tenth = max(1, args.memory // 10)
        growth = (float(np.median(rss[-tenth:])) - float(np.median(rss[:tenth]))) / 2**20
        print(f"memory: {args.memory} set_points + filter cycles at {n} points, resident growth {growth:+.1f} MiB")
        out["memory_growth_mib"] = growth
    return out


def main(argv: list[str] | None = None) -> dict:
    """``python -m ccbf_manip.bench.cloud`` (the same as ``python -m ccbf_manip.bench --cloud``)."""
    ap = argparse.ArgumentParser(prog="python -m ccbf_manip.bench.cloud", description=__doc__.splitlines()[0])
    add_arguments(ap)
    args = ap.parse_args(argv)
    return cloud_main(args, parse_counts(ap, args.points))


def add_arguments(ap: argparse.ArgumentParser) -> None:
    """The benchmark's own options."""
    ap.add_argument("--points", default="2000,20000,200000", help="point counts (default 2000,20000,200000)")
    ap.add_argument("--resolution", type=float, default=0.02, help="the clouds' resolution (m, default 0.02)")
    ap.add_argument("--steps", type=int, default=300, help="timed steps (default 300)")
    ap.add_argument("--warmup", type=int, default=20, help="untimed steps first (default 20)")
    ap.add_argument("--memory", type=int, default=0, metavar="N", help="N more cycles: print the memory growth")
    ap.add_argument("--robot", default="panda", help="registry name or URDF (default: panda)")
    ap.add_argument("--seed", type=int, default=0, help="seed (default 0)")


def parse_counts(ap: argparse.ArgumentParser, text: str) -> list[int]:
    """The ``--points`` list, or an argparse error."""
    try:
        counts = [int(x) for x in text.split(",") if x.strip()]
    except ValueError:
        ap.error(f"--points must be comma-separated integers, got {text!r}")
    if not counts or min(counts) < 1:
        ap.error(f"--points needs integers >= 1, got {text!r}")
    return counts


if __name__ == "__main__":
    main()
