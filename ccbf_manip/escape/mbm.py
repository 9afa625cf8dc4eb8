r"""MotionBenchMaker (MBM) problems: MoveIt scenes and requests run through the filters on Dask.

A problem directory holds scenario folders of ``sceneNNNN.yaml`` / ``requestNNNN.yaml`` (the MBM
layout as VAMP ships it). :func:`discover` lists them, :func:`run_mbm` runs, per problem, one
OMPL RRT-Connect plan (:mod:`ccbf_manip.escape.oracle`: the planner users would pick instead,
and the path of ``"planned"``) and then one closed-loop rollout per controller on the
:mod:`~ccbf_manip.escape.runner`'s Dask two-stage loop. Tasks ship :class:`MbmSpec` dicts
(paths and numbers); each worker loads the robot once (hulls for the filter, triangle meshes
for the check).

Controllers (:data:`MBM_CONTROLLERS`): ``cbf`` (CBF-QP), ``ccbf`` (CCBF-QP, default Ω),
``auto`` (CCBF-QP, ``omega="auto"``) — all with the goal potential u_d = −(q ⊖ q_g) capped at
1 rad/s — and ``planned``: the RRT-Connect path (shortcut) followed by
:class:`~ccbf_manip.PathFollower` through the CBF-QP (plan, then execute through the safety
layer).

Field and gains: one benchmark-wide setting (:data:`SMOOTHING`, margin δ = h ln m + 1 mm, α gain
:data:`ALPHA_GAIN`, the library's goal-aware default β), never per problem; the filter's robot geometry
is :data:`COLLISION` (convex parts of a CoACD decomposition: concave links' hulls invent
contacts, docs/mbm.md).

Outcome of a run (MπNets / robometrics definition of success): ``reached`` — ‖q ⊖ q_g‖ <
:data:`GOAL_TOLERANCE` within the horizon; ``collided`` — the minimum distance on the **true
geometry** (the URDF's collision meshes as triangles, :mod:`.geometry_check`; primitives exact)
over robot–obstacle and SRDF self pairs reached 0 at some step (touching counts); ``joint_limit_violation``
— a joint left its limits (by more than 1e-6); ``success`` = reached and not collided and no
violation.
"""

from __future__ import annotations

import functools
import math
import re
import time
from collections.abc import Sequence
from dataclasses import asdict, dataclass
from dataclasses import field as dc_field
from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin

import ccbf_manip as cm

from .geometry_check import TrueGeometryCheck

__all__ = [
    "GOAL_TOLERANCE",
    "MBM_CONTROLLERS",
    "MbmProblem",
    "MbmSpec",
    "ProblemParameters",
    "build",
    "discover",
    "parse_problems",
    "plan_task",
    "rollout",
]

#: Controller names and labels.
MBM_CONTROLLERS: dict[str, str] = {
    "cbf": "CBF-QP",
    "ccbf": "CCBF-QP",
    "auto": "CCBF-QP auto",
    "planned": "RRT-Connect + CBF-QP",
}
#: ‖q ⊖ q_g‖ (rad) below which the goal counts as reached.
GOAL_TOLERANCE = 0.02
DT = 0.01
#: Default simulated horizon (s).
DURATION = 30.0
#: Default OMPL budget per problem: state-validity checks (≈ 0.3 ms each on one idle core; a
#: plan that RRT-Connect finds takes ~3–50 k on these scenes with the certified edge checks of
#: :mod:`~ccbf_manip.escape.motion_check`, median 6 k on panda problems 1–3) and a wall-time cap (s) that only
#: guards against a hang: with MBM's own 60 s cap, a loaded machine (2 ms per check) stopped
#: panda bookshelf_tall 1 at 29.8 k of its 50 k checks. Checks, not seconds, are the budget,
#: so a busy machine gets as many tries.
PLAN_CHECKS = 50_000
PLAN_TIME = 600.0
#: PathFollower look-ahead (rad) for ``planned``. The plan's clearance holds on its polyline
#: only; the default 0.25 rad cuts the corners of a shortcut path by centimetres in the
#: workspace, into the shelf the plan went around (panda bookshelf_small 1: stuck 1.2 mm from
#: shelf_bottom). The speed along the path is ≈ gain × look-ahead (0.2 rad/s with the default
#: gain 4: a 5 rad plan timed out at 30 s), hence the gain: 20 × 0.05 = 1 rad/s, the cap
#: (gain × dt = 0.2, a stable Euler step).
FOLLOW_LOOKAHEAD = 0.05
FOLLOW_GAIN = 20.0
#: RRT-Connect's extension range (rad). OMPL's default (a fifth of the extent, ≈ 3 rad) spends
#: most checks on long edges that fail in a shelf: measured at 0.5 rad, panda bookshelf_tall 1
#: 13.8 k checks (default: not found in 50 k), bookshelf_thin 1 9.3 k (14.7 k), ur5
#: bookshelf_tall 1 14.2 k (22.1 k).
PLAN_RANGE = 0.5
#: Extra planner clearance beyond δ (m; see :func:`plan_clearance`).
PLAN_EXTRA = 0.01
#: α(D) = −ALPHA_GAIN·D. The library's 0.5 lets the normalised barrier row approach at 0.5·D
#: rad/s (1 cm/s at D = 2 cm): runs far from the goal slowed to a stop at D of a few mm.
ALPHA_GAIN = 5.0
#: The filter's collision geometry (``load_robot(collision=...)``). Convex hulls of concave links
#: can overlap where the meshes do not ("phantom" contacts: 2 of 42 start/goal states on ur5
#: problems 1–3, 0 of 700 on panda; "decomposed": 0 of 42) — such pairs stay in the field (the
#: filter then pushes them apart) and are reported. "decomposed" (CoACD parts) removes them but
#: costs 31x per step on the ur5 (m = 428 → 25 320 pairs; 1.45 → 44.9 ms per evaluation,
#: docs/mbm.md), so it is an option (``--collision decomposed``), not the default.
COLLISION = "convex"
#: Softmin smoothing h (m) for every problem: δ = h ln m ≈ 5 mm at m ≈ 100–200 pairs, below the
#: goal clearance of 95 % of the development split's panda goals (p5 9.4 mm on the hulls; grasps
#: sit 3–10 mm from a shelf), so D(q_g) > 0. A goal closer than δ is refused, and counted.
SMOOTHING = 1e-3
#: Clearance (m) added to the margin: δ = h ln m + CLEARANCE. D ≥ 0 with δ = h ln m alone
#: only bounds min F ≥ 0 (one close pair: softmin ≈ min F + h ln m), and the discrete steps
#: touched (true distance −0.0, panda bookshelf_thin 1 ``auto``, box 1 ``auto``); with it
#: D ≥ 0 ⇒ min F ≥ CLEARANCE.
CLEARANCE = 1e-3

_FILE_RE = re.compile(r"^scene(\d+)\.ya?ml$")


@dataclass
class MbmSpec:
    """One problem: where its files are and how to run it (plain data for a Dask task)."""

    urdf: str
    srdf: str | None
    package_dirs: list[str]
    scenario: str
    problem: int
    scene: str
    request: str
    duration: float = DURATION
    plan_time: float = PLAN_TIME
    plan_checks: int = PLAN_CHECKS
    collision: str = COLLISION
    smoothing: float = SMOOTHING

    def to_dict(self) -> dict[str, Any]:
        """A JSON-able dict (inverse: ``MbmSpec(**d)``)."""
        return asdict(self)

    @property
    def key(self) -> str:
        """``scenario/NNNN``."""
        return f"{self.scenario}/{self.problem:04d}"


def parse_problems(text: str) -> list[int]:
    """``"1-5,8,10-12"`` → [1, 2, 3, 4, 5, 8, 10, 11, 12] (1-based problem numbers)."""
    out: set[int] = set()
    for part in (p.strip() for p in str(text).split(",")):
        if not part:
            continue
        m = re.fullmatch(r"(\d+)(?:-(\d+))?", part)
        if not m:
            raise ValueError(f"problems must look like '1-50' or '1,3,7-9', got {text!r}")
        a, b = int(m.group(1)), int(m.group(2) or m.group(1))
        if a < 1 or b < a:
            raise ValueError(f"problems: bad range {part!r} (1-based, increasing)")
        out.update(range(a, b + 1))
    if not out:
        raise ValueError(f"problems: no problem selected by {text!r}")
    return sorted(out)


def _scenario_names(folders: list[Path]) -> dict[Path, str]:
    """Folder → scenario name; a suffix every folder shares (``_panda``) is dropped."""
    names = [f.name for f in folders]
    tails = {n.rsplit("_", 1)[-1] for n in names if "_" in n}
    if len(folders) > 1 and len(tails) == 1 and all("_" in n for n in names):
        tail = "_" + tails.pop()
        return {f: f.name[: -len(tail)] for f in folders}
    return {f: f.name for f in folders}


def discover(
    directory: str | Path,
    *,
    urdf: str | Path,
    srdf: str | Path | None = None,
    package_dirs: Sequence[str | Path] = (),
    problems: Sequence[int] | None = None,
    scenarios: Sequence[str] | None = None,
    duration: float = DURATION,
    plan_time: float = PLAN_TIME,
    plan_checks: int = PLAN_CHECKS,
    collision: str = COLLISION,
    smoothing: float = SMOOTHING,
) -> list[MbmSpec]:
    """The problems under ``directory`` (scenario folders of ``sceneNNNN.yaml``/``requestNNNN.yaml``).

    Raises:
        FileNotFoundError
            No such directory, a scene without its request.
        ValueError
            No scenario folders, unknown ``scenarios`` (the known ones listed), no problem selected.
    """
    root = Path(directory)
    if not root.is_dir():
        raise FileNotFoundError(f"MBM directory not found: {root}")
    for what, f in (("URDF", urdf), ("SRDF", srdf)):
        if f is not None and not Path(f).is_file():
            raise FileNotFoundError(f"{what} not found: {f}")
    folders = sorted(p for p in root.iterdir() if p.is_dir() and any(_FILE_RE.match(f.name) for f in p.iterdir()))
    if not folders and any(_FILE_RE.match(f.name) for f in root.iterdir()):
        folders = [root]
    if not folders:
        raise ValueError(f"{root}: no scenario folders with sceneNNNN.yaml files")
    names = _scenario_names(folders)
    if scenarios:
        unknown = [s for s in scenarios if s not in names.values()]
        if unknown:
            raise ValueError(f"unknown scenarios {unknown}; {root} has: {', '.join(sorted(names.values()))}")
    wanted = set(problems) if problems is not None else None
    out = []
    for folder in folders:
        if scenarios and names[folder] not in scenarios:
            continue
        for f in sorted(folder.iterdir()):
            m = _FILE_RE.match(f.name)
            if not m or (wanted is not None and int(m.group(1)) not in wanted):
                continue
            req = folder / f"request{m.group(1)}{f.suffix}"
            if not req.is_file():
                raise FileNotFoundError(f"{f}: no matching request file {req.name}")
            out.append(
                MbmSpec(
                    str(urdf),
                    None if srdf is None else str(srdf),
                    [str(p) for p in package_dirs],
                    names[folder],
                    int(m.group(1)),
                    str(f),
                    str(req),
                    float(duration),
                    float(plan_time),
                    int(plan_checks),
                    str(collision),
                    float(smoothing),
                )
            )
    if not out:
        raise ValueError(f"{root}: no problems selected (problems {sorted(wanted or [])})")
    return out


@functools.lru_cache(maxsize=4)
def _robots(
    urdf: str, srdf: str | None, package_dirs: tuple[str, ...], collision: str
) -> tuple[cm.Robot, cm.Robot, cm.Robot]:
    """(filter robot, hull robot, triangle-mesh robot), loaded once per worker process."""
    kw: dict[str, Any] = {"srdf": srdf, "package_dirs": package_dirs}
    hull = cm.load_robot(urdf, **kw)
    if collision not in ("convex", "decomposed"):
        raise ValueError(f"collision must be 'convex' or 'decomposed', got {collision!r}")
    filt = hull if collision == "convex" else cm.load_robot(urdf, collision="decomposed", **kw)
    return filt, hull, cm.load_robot(urdf, collision="mesh", **kw)


@dataclass(frozen=True)
class ProblemParameters:
    """What the benchmark-wide settings give on one problem (reported with every run).

    ``phantom_pairs``: pairs (by link or obstacle name) that the filter's geometry puts in
    contact (< 0) at the start or goal while the triangle meshes do not. They are *kept* in the
    field (no pair is dropped: the filter pushes them apart, which may cost success) and reported
    with every run.
    """

    smoothing: float
    margin: float
    D_start: float
    D_goal: float
    phantom_pairs: tuple[tuple[str, str], ...] = ()

    def to_dict(self) -> dict[str, Any]:
        """The record as plain data (a Dask task argument)."""
        return asdict(self)


@dataclass
class MbmProblem:
    """The Pinocchio/Coal objects of one problem, built in the process that runs it."""

    spec: MbmSpec
    robot: cm.Robot
    scene: cm.Scene
    field: cm.DistanceField
    start: np.ndarray
    goal: np.ndarray
    check: TrueGeometryCheck
    params: ProblemParameters
    build_s: float = 0.0
    meta: dict[str, Any] = dc_field(default_factory=dict)


def build(spec: MbmSpec | dict[str, Any]) -> MbmProblem:
    """Load robot (cached), scene and request; the field of the benchmark-wide settings.

    Pairs that the filter's geometry puts in contact (< 0) at the start or the goal while the
    triangle meshes do not are *phantoms*: reported in ``params.phantom_pairs`` (and in every
    run's record) and kept in the field.
    """
    t0 = time.perf_counter()
    if isinstance(spec, dict):
        spec = MbmSpec(**spec)
    filt, hull, mesh = _robots(spec.urdf, spec.srdf, tuple(spec.package_dirs), spec.collision)
    scene = cm.load_moveit_scene(spec.scene)
    req = cm.load_motion_request(spec.request, filt)
    check = TrueGeometryCheck(hull, mesh, scene)
    m = cm.DistanceField(filt, scene, self_collision=True, smoothing=spec.smoothing).m
    margin = spec.smoothing * math.log(max(m, 2)) + CLEARANCE
    probe = cm.DistanceField(filt, scene, self_collision=True, smoothing=spec.smoothing, margin=margin)
    phantoms = check.phantoms_of(probe, req.q_start, req.q_goal)
    robot, dfield = filt, probe
    phantom_pairs = tuple(sorted({p["pair"] for p in phantoms}))
    p = ProblemParameters(
        dfield.h, dfield.margin, float(dfield(req.q_start).D), float(dfield(req.q_goal).D), phantom_pairs
    )
    prob = MbmProblem(spec, robot, scene, dfield, req.q_start, req.q_goal, check, p, time.perf_counter() - t0)
    prob.meta["phantoms"] = phantoms
    return prob


def plan_clearance(prob: MbmProblem) -> float:
    """The planner's clearance: δ + :data:`PLAN_EXTRA`, capped at 0.9 × the start/goal clearance.

    A plan only δ from an obstacle has D ≈ 0 there and the barrier (approach speed η·D) stalls
    the follower on it (panda bookshelf_small 2: stuck at D = 1.7 mm, 2.3 rad from the goal);
    a goal 3 mm from a shelf still needs a plan, hence the cap by the start and goal themselves.
    """
    d = min(float(np.min(prob.field.pair_distances(q))) for q in (prob.start, prob.goal))
    return float(max(0.0, min(prob.params.margin + PLAN_EXTRA, 0.9 * d)))


def plan_task(spec: dict[str, Any]) -> dict[str, Any]:
    """Plan the problem with RRT-Connect: ``{"spec", "oracle", "path", "params"}`` (a Dask task)."""
    from .oracle import plan_path

    prob = build(spec)
    res, path = plan_path(
        prob,
        time_limit=prob.spec.plan_time,
        clearance=plan_clearance(prob),
        max_checks=prob.spec.plan_checks,
        planner_range=PLAN_RANGE,
    )
    return {
        "spec": prob.spec.to_dict(),
        "oracle": res.to_dict(),
        "path": None if path is None else np.asarray(path).tolist(),
        "params": prob.params.to_dict(),
    }


def _controller(name: str, prob: MbmProblem) -> cm.CCBFController:
    # benchmark-wide α gain; the library's goal-aware default β (docs/defaults.md)
    opts: dict[str, Any] = {"velocity_limit": "urdf", "goal": prob.goal, "alpha": cm.LinearAlpha(ALPHA_GAIN)}
    n = prob.robot.nv
    if name in ("cbf", "planned"):
        return cm.CCBFController(prob.field, omega=cm.default_omega(n), circulation=False, **opts)
    if name == "ccbf":
        return cm.CCBFController(prob.field, omega=cm.default_omega(n), circulation=True, **opts)
    if name == "auto":
        return cm.CCBFController(prob.field, omega="auto", circulation=True, **opts)
    raise ValueError(f"controller must be one of {sorted(MBM_CONTROLLERS)}, got {name!r}")


def true_min_distance(prob: MbmProblem, q: np.ndarray, filter_min: np.ndarray) -> tuple[float, str]:
    """Minimum true-geometry distance along ``q`` (K, nq) and its pair.

    With ``collision="convex"`` a hull contains its mesh, so a step whose filter minimum (every
    pair of the field, none dropped) is ≥ the check's threshold is bounded below by it; every
    other step, every 10th step and the last one (pairs the field leaves out as invariant have a
    constant distance) are measured by :class:`TrueGeometryCheck`. With other geometries
    (CoACD parts need not contain the mesh) every step is measured.
    """
    best, label = math.inf, ""
    thr = prob.check.threshold
    bound = prob.spec.collision == "convex"
    for k in range(len(q)):
        fm = float(filter_min[k]) if np.isfinite(filter_min[k]) else -math.inf
        if bound and fm >= thr and k % 10 and k != len(q) - 1:
            if fm < best:
                best, label = fm, "(hull bound)"
            continue
        _, true = prob.check.distances(q[k])
        j = int(np.argmin(true))
        if true[j] < best:
            best, label = float(true[j]), prob.check.label(j)
    return best, label


def _path_length(model: pin.Model, q: np.ndarray) -> float:
    return float(sum(np.linalg.norm(pin.difference(model, q[k], q[k + 1])) for k in range(len(q) - 1)))


def rollout(planned: dict[str, Any], controller: str) -> dict[str, Any]:
    """One run of ``controller`` on the problem of ``planned`` (a :func:`plan_task` result): a JSON row."""
    t0 = time.perf_counter()
    prob = build(planned["spec"])
    spec = prob.spec
    row: dict[str, Any] = {
        "scenario": spec.scenario,
        "problem": spec.problem,
        "controller": controller,
        "reached": False,
        "collided": False,
        "min_distance": math.nan,
        "closest": "",
        "joint_limit_violation": False,
        "time_to_goal": None,
        "path_length": math.nan,
        "status": "",
        "min_D": math.nan,
        "D_start": prob.params.D_start,
        "D_goal": prob.params.D_goal,
    }
    if controller == "planned":
        if planned.get("path") is None:
            row.update(status="no plan", wall_s=time.perf_counter() - t0, success=False)
            return row
        nominal: Any = cm.PathFollower(
            np.asarray(planned["path"]), prob.robot, lookahead=FOLLOW_LOOKAHEAD, gain=FOLLOW_GAIN
        )
    else:
        nominal = cm.GoalPotential(prob.goal, gain=0.5, power=2.0, saturation=1.0, robot=prob.robot)
    try:
        ctrl = _controller(controller, prob)
        if getattr(ctrl, "circulation", False):
            ctrl.check_assumptions(goal=prob.goal)
    except ValueError as exc:  # the controller refuses the problem (e.g. β(D(q_g)) ≥ 0)
        row.update(status=f"refused: {exc}", wall_s=time.perf_counter() - t0, success=False)
        return row
    traj = cm.simulate(
        ctrl,
        nominal,
        prob.start,
        dt=DT,
        duration=spec.duration,
        goal=prob.goal,
        goal_tolerance=GOAL_TOLERANCE,
        stuck_speed=1e-3,
        stuck_time=1.0,
    )
    t_check = time.perf_counter()
    md, closest = true_min_distance(prob, traj.q, traj.min_distance)
    t_check = time.perf_counter() - t_check
    lo, hi = prob.robot.lower, prob.robot.upper
    jlv = bool(np.any(traj.q < lo - 1e-6) or np.any(traj.q > hi + 1e-6))
    reached = traj.status == "reached"
    row.update(
        reached=reached,
        collided=bool(md <= 0.0),  # Coal reports 0 for intersecting meshes
        min_distance=md,
        closest=closest,
        joint_limit_violation=jlv,
        time_to_goal=traj.time_to_goal,
        path_length=_path_length(prob.robot.model, traj.q),
        status=traj.status,
        min_D=float(np.min(traj.D)),
        fallbacks=int(sum(s == "fallback" for s in traj.filter_status)),
        sim_wall_s=float(traj.wall_time),
        check_wall_s=t_check,
        steps=len(traj.q),
        phantom_pairs=[list(p) for p in prob.params.phantom_pairs],
    )
    row["success"] = bool(reached and not row["collided"] and not jlv)
    row["wall_s"] = time.perf_counter() - t0
    return row
