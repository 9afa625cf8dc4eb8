r"""Per-step cost of :meth:`CCBFController.filter`, against the C++ floor, in one run.

``python -m ccbf_manip.bench [--steps N] [--robot NAME] [--no-self-collision]``

Set-up (defaults): panda from the registry (fingers locked, convex-hull collision meshes),
three obstacles near the arm — a sphere that moves on a small circle every step
(``scene.set_pose``), a box and a cylinder — and self-collision on. The configuration
follows a smooth joint-space sinusoid around ``robot.q0`` (each joint its own amplitude,
frequency and phase), checked collision-free beforehand, and u_d is the reference
velocity q̇_ref(t), so the barrier and circulation rows switch on and off along the way.

At every step, at the same q and obstacle pose, the benchmark times

* ``filter(q, u_d)`` in total, split into the distance evaluation (``field.evaluate``),
  the QP (``FilterInfo.solve_time``: update + solve) and the rest (Python glue);
* the **floor**: ``pinocchio.computeJointJacobians`` (kinematics with the joint
  Jacobians the gradient needs) + ``updateGeometryPlacements`` + ``computeDistances`` on
  the field's own geometry model/data (the same pairs) + one solve of the same QP (same
  rows, same data) by a second instance of the controller's QP backend
  (:mod:`ccbf_manip.control.backends`, same settings).

It prints median / p95 / p99 in µs and the ratios median(filter) / median(floor) and
median(filter) / median(distance floor without the QP) (the target: ≤ 3). Timings use
``time.perf_counter_ns`` after a warm-up.

``--hz`` also prints the loop rates: mean Hz (1 / mean step) and worst-case Hz (1 / longest step),
as OSCBF reports them. ``--obstacles K1,K2,...`` and ``--memory N``: the scaling benchmark of :mod:`ccbf_manip.bench.scale`.
"""

from __future__ import annotations

import argparse
import math
import time
from dataclasses import dataclass
from typing import Any

import numpy as np
import pinocchio as pin

from ..control.backends import BACKENDS
from ..control.filter import CCBFController
from ..control.qp import QPRows
from ..field import DistanceField
from ..robot import Robot, load_robot
from ..scene.scene import Scene
from ..scene.shapes import Box, Cylinder, Sphere
from ..terms.coal_results import compiled_status
from .floor import NS, floor_geometry_data, floor_qp, floor_times, rate_line, rates, reference_path, stats

__all__ = ["BenchSetup", "make_setup", "run", "step_main"]


@dataclass
class BenchSetup:
    """Everything a run needs: robot, scene, field, controller and the reference path."""

    robot: Robot
    scene: Scene
    field: DistanceField
    controller: CCBFController
    q_ref: np.ndarray  # (K, nq)
    v_ref: np.ndarray  # (K, nv)
    sphere_path: np.ndarray  # (K, 3) positions of the moving sphere
    min_distance: float  # along the path


def _workspace(robot: Robot) -> tuple[np.ndarray, float, bool]:
    """Centre and radius of the collision geometries at q0, and whether they lie in z = const."""
    data = robot.model.createData()
    gdata = pin.GeometryData(robot.collision_model)
    pin.updateGeometryPlacements(robot.model, data, robot.collision_model, gdata, robot.q0)
    pts = np.array([m.translation for m in gdata.oMg]) if len(gdata.oMg) else np.zeros((1, 3))
    centre = pts.mean(axis=0)
    radius = max(float(np.linalg.norm(pts - centre, axis=1).max()), 0.2)
    planar = bool(np.ptp(pts[:, 2]) < 1e-9 and robot.nv > 1)
    return centre, radius, planar


def make_setup(
    robot_name: str = "panda",
    *,
    steps: int = 3000,
    self_collision: bool = True,
    dt: float = 0.005,
    seed: int = 0,
    clearance: float = 0.02,
) -> BenchSetup:
    """Build the benchmark scene and a collision-free moving reference path."""
    robot = load_robot(robot_name)
    rng = np.random.default_rng(seed)
    centre, radius, planar = _workspace(robot)
    s = radius
    # three obstacles around the arm, pushed outwards until the whole path is clear
    # (in the plane of motion for a planar robot: an obstacle above it gives ∇D = 0)
    dirs = {
        "sphere": np.array([0.6, 0.6, 0.0]),
        "box": np.array([0.6, -0.6, -0.3]),
        "cylinder": np.array([-0.7, 0.0, 0.2]),
    }
    if planar:
        dirs = {k: v * [1.0, 1.0, 0.0] for k, v in dirs.items()}
    dirs = {k: v / np.linalg.norm(v) for k, v in dirs.items()}
    circle = 0.1 * s
    for scale in (1.0, 0.7, 0.5, 0.35, 0.25):
        q_ref, v_ref = reference_path(robot, steps, dt, rng, scale)
        ang = 2 * np.pi * np.arange(steps) * dt / 4.0  # one turn every 4 s
        offsets = {k: 0.35 * s for k in dirs}
        ok = False
        for _ in range(25):
            scene = Scene(
                [
                    Sphere("sphere", 0.12 * s, pose=centre + dirs["sphere"] * offsets["sphere"]),
                    Box("box", (0.25 * s, 0.25 * s, 0.25 * s), pose=centre + dirs["box"] * offsets["box"]),
                    Cylinder("cylinder", 0.08 * s, 0.6 * s, pose=centre + dirs["cylinder"] * offsets["cylinder"]),
                ]
            )
            sphere0 = scene["sphere"].pose.translation.copy()
            path = sphere0 + circle * np.stack([np.cos(ang), np.sin(ang), np.zeros_like(ang)], axis=1)
            probe = DistanceField(robot, scene, self_collision=self_collision, joint_limits=False)
            worst: dict[str, float] = {k: math.inf for k in dirs}
            worst_self = math.inf
            for k in range(0, steps, 10):
                scene.set_pose("sphere", path[k])
                ev = probe(q_ref[k])
                for lab, val in zip(probe.labels, ev.values, strict=True):
                    obs = lab.rsplit(" | ", 1)[-1]
                    if obs in worst:
                        worst[obs] = min(worst[obs], val)
                    else:
                        worst_self = min(worst_self, val)
            if worst_self < clearance:
                break  # the arm hits itself: smaller amplitude
            near = [name for name, v in worst.items() if v < clearance]
            if not near:
                ok = True
                break
            for name in near:
                offsets[name] += max(clearance - worst[name], 0.0) + 0.02 * s
        if ok:
            break
    else:
        raise RuntimeError(f"could not find a collision-free benchmark path for {robot_name}")
    scene.set_pose("sphere", path[0])
    field = DistanceField(robot, scene, self_collision=self_collision)
    ctrl = CCBFController(field)
    mind = math.inf
    for k in range(steps):
        scene.set_pose("sphere", path[k])
        mind = min(mind, field(q_ref[k]).min_distance)
    if not mind > 0:
        raise RuntimeError(f"benchmark path collides (min distance {mind:.3g} m)")
    return BenchSetup(robot, scene, field, ctrl, q_ref, v_ref, path, mind)


class _TimedField:
    """Wraps ``field.evaluate`` to time the distance part inside ``filter``."""

    def __init__(self, field: DistanceField) -> None:
        self.inner = field.evaluate
        self.last_ns = 0

    def __call__(self, q, **kw):
        t0 = time.perf_counter_ns()
        ev = self.inner(q, **kw)
        self.last_ns = time.perf_counter_ns() - t0
        return ev


def run(setup: BenchSetup, *, warmup: int = 300) -> dict:
    """Time ``filter`` and the floor at every step; return the raw per-step arrays (ns)."""
    robot, scene, field, ctrl = setup.robot, setup.scene, setup.field, setup.controller
    model, data = robot.model, field.data
    gmodel, gdata = field.geometry_model, floor_geometry_data(field)
    timed = _TimedField(field)
    field.evaluate = timed  # type: ignore[method-assign]  # instance attribute: the controller calls self.field.evaluate
    qp = floor_qp(ctrl)
    # every backend solves the same QP at every step (the default is picked by these figures)
    others = {name: floor_qp(ctrl, name) for name in sorted(BACKENDS)}
    rows = QPRows(ctrl.n, ctrl._n_user)  # user rows (none in this bench) stay free: l = -INF
    K = setup.q_ref.shape[0]
    names = ("filter", "evaluate", "qp", "kin", "place", "dist", "floor_qp", "computed")
    out: dict[str, Any] = {k: np.zeros(K, dtype=np.int64) for k in (*names, *(f"qp:{b}" for b in others))}
    statuses: dict[str, int] = {}
    active = {"barrier": 0, "circulation": 0, "box": 0}
    perf = time.perf_counter_ns
    try:
        order = list(range(min(warmup, K))) + list(range(K))
        for it, k in enumerate(order):
            timing = it >= min(warmup, K)
            q = setup.q_ref[k]
            ud = setup.v_ref[k]
            scene.set_pose("sphere", setup.sphere_path[k])
            t0 = perf()
            _, info = ctrl.filter(q, ud)
            t_filter = perf() - t0
            # ---- floor at the same q (the field's own model/geometry data and pairs)
            t_kin, t_place, t_dist, t_qp, g = floor_times(model, data, gmodel, gdata, q, ud, info, ctrl, rows, qp)
            t_backend = {}
            for name, other in others.items():
                t6 = perf()
                other.solve(g, rows.C, rows.lower)
                t_backend[name] = perf() - t6
            if not timing:
                continue
            out["filter"][k] = t_filter
            out["evaluate"][k] = timed.last_ns
            out["qp"][k] = int(info.solve_time * 1e9)
            out["kin"][k], out["place"][k], out["dist"][k], out["floor_qp"][k] = t_kin, t_place, t_dist, t_qp
            out["computed"][k] = field.n_computed
            for name, t in t_backend.items():
                out[f"qp:{name}"][k] = t
            statuses[str(info.status)] = statuses.get(str(info.status), 0) + 1
            for a in active:
                active[a] += bool(info.active.get(a, False))
    finally:
        del field.evaluate  # back to the class method
    out["floor"] = out["kin"] + out["place"] + out["dist"] + out["floor_qp"]
    out["rest"] = out["filter"] - out["evaluate"] - out["qp"]
    out["statuses"] = statuses
    out["active"] = active
    return out


def step_main(args: argparse.Namespace) -> dict:
    """The per-step benchmark of the parsed command line: prints the table, returns the figures (µs)."""
    t_setup = time.perf_counter()
    setup = make_setup(args.robot, steps=args.steps, self_collision=not args.no_self_collision, seed=args.seed)
    t_setup = time.perf_counter() - t_setup
    field = setup.field
    n_pairs = len(field.geometry_model.collisionPairs)
    n_obs_pairs = sum(1 for lab in field.labels[:n_pairs] if lab.rsplit(" | ", 1)[-1] in setup.scene)
    res = run(setup, warmup=args.warmup)
    K = args.steps

    print(
        f"ccbf_manip.bench — robot {setup.robot.name} (n = {setup.robot.nv}), "
        f"obstacles: sphere (moving), box, cylinder; self-collision {'off' if args.no_self_collision else 'on'}"
    )
    print(
        f"  terms m = {field.m}: {n_obs_pairs} obstacle pairs, {n_pairs - n_obs_pairs} self pairs, "
        f"{field.m - n_pairs} joint-limit/user terms; QP: {setup.controller.n} variables, "
        f"{2 + setup.controller._n_user} rows + box; Coal results: {compiled_status()}"
    )
    print(
        f"  {K} timed steps after {min(args.warmup, K)} warm-up steps (set-up {t_setup:.1f} s); "
        f"min distance along the path {setup.min_distance * 1e3:.1f} mm"
    )
    act = ", ".join(f"{k} {100 * v / K:.0f}%" for k, v in res["active"].items())
    print(f"  filter status: {res['statuses']}; steps with active rows: {act}")
    rows = [
        ("filter (total)", "filter"),
        ("  distance evaluation", "evaluate"),
        ("  QP (update + solve)", "qp"),
        ("  rest (Python glue)", "rest"),
        ("floor (total)", "floor"),
        ("  computeJointJacobians", "kin"),
        ("  updateGeometryPlacements", "place"),
        (f"  computeDistances ({n_pairs} pairs)", "dist"),
        (f"  QP solve ({setup.controller.solver.name})", "floor_qp"),
        *(
            (f"QP solve, backend {b}{' (default)' if b == setup.controller.solver.name else ''}", f"qp:{b}")
            for b in sorted(BACKENDS)
        ),
    ]
    print(f"  {'':34s}{'median':>9s}{'p95':>9s}{'p99':>9s}   [µs]")
    summary: dict = {}
    for label, key in rows:
        med, p95, p99 = stats(res[key])
        summary[key] = {"median": med, "p95": p95, "p99": p99}
        print(f"  {label:34s}{med:9.1f}{p95:9.1f}{p99:9.1f}")
    med_f = summary["filter"]["median"]
    med_floor = summary["floor"]["median"]
    ratio = med_f / med_floor
    share = {k: 100 * summary[k]["median"] / med_f for k in ("evaluate", "qp", "rest")}
    print(
        f"  breakdown of the median filter step: distance evaluation {share['evaluate']:.0f}%, "
        f"QP {share['qp']:.0f}%, rest {share['rest']:.0f}%"
    )
    overhead = summary["evaluate"]["median"] - (
        summary["kin"]["median"] + summary["place"]["median"] + summary["dist"]["median"]
    )
    print(f"  distance evaluation beyond its C++ floor (NumPy/Python): {overhead:.1f} µs")
    print(f"  ratio median(filter) / median(floor) = {med_f:.1f} / {med_floor:.1f} = {ratio:.2f}")
    dist_floor = float(np.median(res["kin"] + res["place"] + res["dist"])) * NS
    ratio_d = med_f / dist_floor
    print(
        f"  ratio median(filter) / median(distance floor, no QP) = {med_f:.1f} / {dist_floor:.1f} = {ratio_d:.2f}  "
        f"(target ≤ 3: {'met' if ratio_d <= 3 else 'NOT met'}); pairs queried by the filter: "
        f"median {np.median(res['computed']):.0f} of {n_pairs}"
    )
    if getattr(args, "hz", False):
        print("  loop rates (1/mean and 1/max step, OSCBF's figures):")
        print(rate_line("filter         ", res["filter"]))
        print(rate_line("C++ floor      ", res["floor"]))
        summary["hz"] = {"filter": rates(res["filter"]), "floor": rates(res["floor"])}
    summary.update(
        ratio_distance_floor=ratio_d,
        ratio=ratio,
        steps=K,
        statuses=res["statuses"],
        active=res["active"],
        min_distance=setup.min_distance,
    )
    return summary
