"""Measure the library's defaults on the dev corpus of robots outside the registry.

For every robot of ``tests/data/corpus/manifest.json`` the harness follows the README's
"Your own robot" recipe literally — ``ccbf-manip inspect``, a generated self-collision matrix
(``compute_collision_matrix`` → ``write_srdf``, what ``ccbf-manip srdf`` runs), ``load_robot``
with that SRDF, ``DistanceField(robot, scene, self_collision=True)`` and the default
``CCBFController(field, goal=q_g)`` — and measures, with fixed seeds:

``D(q0)``
    D at the robot's reference posture in free space (must be > 0).
``goals``
    Of ``--goals`` random configurations, how many are collision-free, and for how many of
    those the default controller constructs with ``goal=``.
``free``, ``obstacle``
    ``simulate`` (``GoalPotential(q_g)``, dt 0.01 s) from random collision-free starts to random
    collision-free goals: the fraction that reaches the goal, in free space and with one sphere
    *on the way*: centred on the hand's position half-way along the nominal path (the joint-space
    line from start to goal, which u_d = −(q ⊖ q_g) follows when nothing is in the way), radius
    20 % of the hand's travel (clipped to 2–15 cm), kept at least half a radius clear of the robot
    at the start and at the goal. A pair the controller refuses to construct for counts as not
    reached. The "hand" is the body at the end of the longest kinematic chain (ties: farthest from
    the root at q0).
``pen``
    Runs whose trajectory penetrates: an independent Coal collision check (the robot's collision
    model as loaded, the generated SRDF's enabled link pairs, the obstacle) at every step.
``table ∇0`` (arms)
    The README's table scene (1.5 × 1.5 × 0.1 m box, top 5 mm under the base): fraction of
    collision-free random q with ‖∇D‖ < 1e-3, with the README's ``DistanceField(robot, scene)``
    and with ``self_collision=True`` (the larger of the two is shown).
``overlap`` (arms)
    A box overlapping the first moving link of the hand's chain (centred on that joint's axis):
    ``--overlap-steps`` filter calls with u_d = 0 from q0; the number of calls that return status
    ``ok`` while commanding motion (‖u‖∞ > 1e-3) — a constant overlap chased forever.

Protocol for floating-base robots (quadrupeds, humanoids, flying and mobile bases): the base is
bolted to the world (``base="fixed"``, the README's default), so every limb is measured as an
arm hanging from a fixed body; the manifest's ``base`` records how the robot really moves.

Run ``python tests/corpus/harness.py --help``; results go to ``--out`` as ``results.json`` and
``table.md``. It imports only ``ccbf_manip``'s public API (plus the collision-matrix function
the ``srdf`` command runs), so ``PYTHONPATH=<other worktree>`` measures other code.
"""

from __future__ import annotations

import argparse
import contextlib
import io
import json
import os
import subprocess
import sys
import time
import traceback
import warnings
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np
from corpus_checks import Truth, frame_position, hand_frame, joint_axis, world_aabb

HERE = Path(__file__).resolve().parent
CORPUS = HERE.parent / "data" / "corpus"
MANIFEST = CORPUS / "manifest.json"
ARM_KINDS = frozenset({"arm", "arm+gripper", "dual arm", "mobile manipulator"})

#: The must-show thresholds (fractions are of the runs attempted).
THRESHOLDS = {"reach_free": 0.95, "reach_obstacle": 0.85, "table_zero_gradient": 0.02}


@dataclass(frozen=True)
class Entry:
    """One manifest robot, paths resolved."""

    name: str
    urdf: Path
    package_dirs: tuple[Path, ...]
    srdf: Path | None
    base: str
    locked_joints: tuple[str, ...]
    kind: str
    available: bool
    raw: dict

    @property
    def is_arm(self) -> bool:
        return self.kind in ARM_KINDS


@dataclass
class Counts:
    """How much to measure (small for CI, larger for the report)."""

    goals: int = 20
    pairs: int = 20
    table: int = 400
    overlap_steps: int = 200
    srdf_samples: int = 10000
    duration: float = 20.0
    seed: int = 0


def _resolve(value: str) -> Path:
    if value.startswith("erd:"):
        import importlib.metadata

        share = Path(str(importlib.metadata.distribution("example-robot-data").locate_file("cmeel.prefix/share")))
        rest = value[len("erd:") :]
        return share / "example-robot-data" / "robots" / rest if rest else share
    if value.startswith("mbm:"):
        return Path(os.environ.get("CCBF_MBM_DIR", "/work/shared/mbm")) / value[len("mbm:") :]
    return CORPUS / value


def load_manifest(path: Path = MANIFEST) -> list[Entry]:
    """Every manifest entry (``available`` is False when its files are not on this machine)."""
    doc = json.loads(Path(path).read_text())
    out = []
    for r in doc["robots"]:
        urdf = _resolve(r["urdf"])
        out.append(
            Entry(
                name=r["name"],
                urdf=urdf,
                package_dirs=tuple(_resolve(p) for p in r["package_dirs"]),
                srdf=_resolve(r["srdf"]) if r.get("srdf") else None,
                base=r["base"],
                locked_joints=tuple(r.get("locked_joints", ())),
                kind=r["kind"],
                available=urdf.is_file(),
                raw=r,
            )
        )
    return out


# ------------------------------------------------------------------ the recipe
def prepare(entry: Entry, counts: Counts, workdir: Path) -> tuple[Any, Path, dict]:
    """README steps 1–3: inspect, generate the SRDF, load with it. Returns (robot, srdf, info)."""
    import ccbf_manip as cm
    from ccbf_manip.cli import main as cli_main
    from ccbf_manip.collision_matrix import compute_collision_matrix

    info: dict[str, Any] = {}
    t = time.perf_counter()
    argv = ["inspect", str(entry.urdf)] + [a for d in entry.package_dirs for a in ("--package-dir", str(d))]
    argv += [a for j in entry.locked_joints for a in ("--lock", j)]
    if entry.srdf:
        argv += ["--srdf", str(entry.srdf)]
    buf = io.StringIO()
    with contextlib.redirect_stdout(buf), contextlib.redirect_stderr(buf), warnings.catch_warnings():
        warnings.simplefilter("ignore")
        try:
            info["inspect_rc"] = int(cli_main(argv) or 0)
        except SystemExit as exc:
            info["inspect_rc"] = exc.code if isinstance(exc.code, int) else 1
        except Exception as exc:
            info["inspect_rc"] = f"{type(exc).__name__}: {exc}"
    info["inspect_seconds"] = round(time.perf_counter() - t, 2)
    kw: dict[str, Any] = {"package_dirs": [str(d) for d in entry.package_dirs], "base": "fixed"}
    if entry.locked_joints:
        kw["locked_joints"] = list(entry.locked_joints)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        first = cm.load_robot(entry.urdf, srdf=entry.srdf, **kw) if entry.srdf else cm.load_robot(entry.urdf, **kw)
    t = time.perf_counter()
    matrix = compute_collision_matrix(first, samples=counts.srdf_samples, seed=counts.seed)
    srdf = matrix.write_srdf(workdir / f"{entry.name}.srdf", base=entry.srdf)
    info["srdf_seconds"] = round(time.perf_counter() - t, 2)
    info["srdf_counts"] = matrix.counts()
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        robot = cm.load_robot(entry.urdf, srdf=srdf, **kw)
    info["load_warnings"] = [f"{w.category.__name__}: {str(w.message)[:300]}" for w in caught]
    info["nq"], info["nv"] = int(robot.nq), int(robot.nv)
    return robot, Path(srdf), info


def _controller(field, goal):
    import ccbf_manip as cm

    opts = {"omega": "auto"} if os.environ.get("CORPUS_OMEGA") == "auto" else {}  # --omega auto
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return cm.CCBFController(field, goal=goal, **opts)


def _draw_free(robot, truth: Truth, rng, tries: int = 200) -> np.ndarray | None:
    for _ in range(tries):
        q = robot.random_configuration(rng)
        if not truth.in_collision(q):
            return q
    return None


def _run(robot, field, truth: Truth, start, goal, counts: Counts) -> dict:
    import ccbf_manip as cm

    try:
        ctl = _controller(field, goal)
    except Exception as exc:
        return {"outcome": "refused", "message": f"{type(exc).__name__}: {str(exc)[:200]}", "penetrated": False}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        traj = cm.simulate(ctl, cm.GoalPotential(goal, robot=robot), start, dt=0.01, duration=counts.duration)
    pen = any(truth.in_collision(q) for q in traj.q)
    statuses: dict[str, int] = {}
    for s in traj.filter_status:
        statuses[s] = statuses.get(s, 0) + 1
    return {
        "start": [float(x) for x in start],
        "goal": [float(x) for x in goal],
        "outcome": str(traj.status),
        "penetrated": bool(pen),
        "steps": len(traj.t),
        "statuses": statuses,
        "final_error": float(traj.final_error),
        "min_D": float(np.nanmin(traj.D)) if len(traj.D) else None,
    }


def _obstacle_on_the_way(robot, hand: int, start, goal, truth_free: Truth, srdf: Path):
    """A sphere on the hand's nominal path, clear of the robot at start and goal (or None)."""
    import coal
    import pinocchio as pin

    p0, p1 = frame_position(robot, hand, start), frame_position(robot, hand, goal)
    travel = float(np.linalg.norm(p1 - p0))
    r0 = float(np.clip(0.2 * travel, 0.02, 0.15))
    dq = pin.difference(robot.model, start, goal)
    for s in (0.5, 0.4, 0.6, 0.3, 0.7):
        c = frame_position(robot, hand, pin.integrate(robot.model, start, s * dq))
        for r in (r0, 0.5 * r0):
            t = Truth(robot, srdf, [("obstacle", coal.Sphere(r), c)])
            if min(t.min_distance(start, obstacles_only=True), t.min_distance(goal, obstacles_only=True)) > 0.5 * r:
                return c, r, t
    return None


def measure(entry: Entry, counts: Counts, workdir: Path) -> dict:
    """Every column for one robot (exceptions are recorded, never raised)."""
    import ccbf_manip as cm

    res: dict[str, Any] = {"name": entry.name, "kind": entry.kind, "base": entry.base, "arm": entry.is_arm}
    t_all = time.perf_counter()
    step = "prepare"
    try:
        robot, srdf, info = prepare(entry, counts, workdir)
        res.update(info)
        step = "D(q0)"
        free_field = cm.DistanceField(robot, cm.Scene([]), self_collision=True)
        res["D_q0"] = float(free_field.evaluate(robot.q0).D)
        truth = Truth(robot, srdf)
        res["q0_in_collision"] = truth.in_collision(robot.q0)
        step = "goals"
        rng = np.random.default_rng(counts.seed)
        goals = [robot.random_configuration(rng) for _ in range(counts.goals)]
        free_goals = [q for q in goals if not truth.in_collision(q)]
        built, first_error = 0, None
        for g in free_goals:
            try:
                _controller(free_field, g)
                built += 1
            except Exception as exc:
                first_error = first_error or f"{type(exc).__name__}: {str(exc)[:300]}"
        positive = sum(float(free_field.evaluate(g).D) > 0 for g in free_goals)
        res.update(goals_free=len(free_goals), goals_positive=positive, goals_built=built, goal_error=first_error)
        step = "free"
        rng = np.random.default_rng(counts.seed + 1)
        runs = []
        for _ in range(counts.pairs):
            s, g = _draw_free(robot, truth, rng), _draw_free(robot, truth, rng)
            if s is None or g is None:
                runs.append({"outcome": "no collision-free sample", "penetrated": False})
                continue
            runs.append(_run(robot, free_field, truth, s, g, counts))
        res["free_runs"] = runs
        step = "obstacle"
        hand = hand_frame(robot)
        res["hand"] = robot.model.frames[hand].name
        rng = np.random.default_rng(counts.seed + 2)
        runs = []
        for _ in range(counts.pairs):
            placed = None
            for _attempt in range(30):
                s, g = _draw_free(robot, truth, rng), _draw_free(robot, truth, rng)
                if s is None or g is None:
                    break
                placed = _obstacle_on_the_way(robot, hand, s, g, truth, srdf)
                if placed is not None:
                    break
            if placed is None:
                runs.append({"outcome": "no obstacle placement", "penetrated": False})
                continue
            c, r, t_obs = placed
            scene = cm.Scene([cm.Sphere("obstacle", r, pose=c)])
            field_obs = cm.DistanceField(robot, scene, self_collision=True)
            run = _run(robot, field_obs, t_obs, s, g, counts)
            run["sphere"] = [*map(float, c), float(r)]
            runs.append(run)
        res["obstacle_runs"] = runs
        if entry.is_arm:
            step = "table"
            res.update(_table(robot, srdf, counts))
            step = "overlap"
            res.update(_overlap(robot, srdf, hand, counts))
    except Exception as exc:
        res["error"] = f"{step}: {type(exc).__name__}: {str(exc)[:400]}"
        res["traceback"] = traceback.format_exc()[-2000:]
    res["seconds"] = round(time.perf_counter() - t_all, 1)
    return summarize(res)


def _table(robot, srdf: Path, counts: Counts) -> dict:
    import coal

    import ccbf_manip as cm

    pose = np.array([0.0, 0.0, -0.055])
    table = cm.Box("table", (1.5, 1.5, 0.1), pose=pose)
    fields = {
        "readme": cm.DistanceField(robot, cm.Scene([table])),
        "self": cm.DistanceField(robot, cm.Scene([table]), self_collision=True),
    }
    truth = Truth(robot, srdf, [("table", coal.Box(1.5, 1.5, 0.1), pose)])
    rng = np.random.default_rng(counts.seed + 3)
    flat = {k: 0 for k in fields}
    kept = 0
    for _ in range(counts.table):
        q = robot.random_configuration(rng)
        if truth.in_collision(q):
            continue
        kept += 1
        for k, f in fields.items():
            flat[k] += float(np.linalg.norm(f.evaluate(q).gradient)) < 1e-3
    return {
        "table_free": kept,
        "table_zero_gradient_readme": flat["readme"] / kept if kept else None,
        "table_zero_gradient_self": flat["self"] / kept if kept else None,
    }


def _overlap(robot, srdf: Path, hand: int, counts: Counts) -> dict:
    import coal
    import pinocchio as pin

    import ccbf_manip as cm

    model = robot.model
    chain = [j for j in model.supports[model.frames[hand].parentJoint] if j > 0 and model.joints[j].nv > 0]
    gos = robot.collision_model.geometryObjects
    for j in chain:
        geoms = [i for i, go in enumerate(gos) if go.parentJoint == j]
        if geoms:
            break
    else:
        return {"overlap_error": "no moving link with geometry on the hand's chain"}
    lo, hi = world_aabb(robot, geoms[0], robot.q0)
    data = model.createData()
    pin.forwardKinematics(model, data, robot.q0)
    M = data.oMi[j]
    axis_local = joint_axis(model.joints[j])
    centre = (lo + hi) / 2
    if axis_local is not None:
        a = M.rotation @ axis_local
        centre = M.translation + a * float(a @ (centre - M.translation))
    side = max(0.01, 0.5 * float(np.min(hi - lo)))
    for _ in range(6):
        t = Truth(robot, srdf, [("box", coal.Box(side, side, side), centre)])
        if t.min_distance(robot.q0, obstacles_only=True) < 0:
            break
        centre, side = (lo + hi) / 2, side * 1.5
    field = cm.DistanceField(robot, cm.Scene([cm.Box("box", (side, side, side), pose=centre)]), self_collision=True)
    out: dict[str, Any] = {"overlap_box": [*map(float, centre), side], "overlap_link": robot.geometry_link(geoms[0])}
    try:
        ctl = _controller(field, None)
    except Exception as exc:
        out["overlap_refused"] = f"{type(exc).__name__}: {str(exc)[:200]}"
        out["overlap_ok_moving"] = 0
        return out
    q = robot.q0.copy()
    ok_moving, Ds = 0, []
    statuses: dict[str, int] = {}
    for _ in range(counts.overlap_steps):
        u, info = ctl.filter(q, np.zeros(robot.nv))
        s = str(info.status)
        statuses[s] = statuses.get(s, 0) + 1
        Ds.append(float(info.D))
        ok_moving += s == "ok" and float(np.max(np.abs(u))) > 1e-3
        q = robot.integrate(q, 0.01 * u)
    out.update(overlap_ok_moving=int(ok_moving), overlap_statuses=statuses, overlap_D=[min(Ds), max(Ds)])
    return out


# ------------------------------------------------------------------ summary, thresholds, table
def _rate(runs: list[dict]) -> float | None:
    return sum(r["outcome"] == "reached" for r in runs) / len(runs) if runs else None


def summarize(res: dict) -> dict:
    """Add the table's columns (rates, penetrations) to one robot's raw result."""
    free, obs = res.get("free_runs", []), res.get("obstacle_runs", [])
    res["reach_free"] = _rate(free)
    res["reach_obstacle"] = _rate(obs)
    res["penetrations"] = sum(r["penetrated"] for r in free + obs)
    grads = [
        float(g) for g in (res.get("table_zero_gradient_readme"), res.get("table_zero_gradient_self")) if g is not None
    ]
    res["table_zero_gradient"] = max(grads) if grads else None
    for key, runs in (("outcomes_free", free), ("outcomes_obstacle", obs)):
        outcomes: dict[str, int] = {}
        for r in runs:
            outcomes[r["outcome"]] = outcomes.get(r["outcome"], 0) + 1
        res[key] = outcomes
    return res


def failures(res: dict) -> list[str]:
    """The must-show thresholds this robot's result misses (empty: it passes)."""
    if "error" in res:
        return [res["error"]]
    out = []
    if not res["D_q0"] > 0:
        out.append(f"D(q0) = {res['D_q0']:.4f} <= 0")
    if res["goals_free"] == 0:
        out.append("no collision-free random goal")
    elif res["goals_built"] < res["goals_free"]:
        out.append(
            f"controller refused {res['goals_free'] - res['goals_built']}/{res['goals_free']} goals: {res['goal_error']}"
        )
    for key in ("reach_free", "reach_obstacle"):
        if res[key] is None or res[key] < THRESHOLDS[key]:
            out.append(f"{key} = {res[key]} < {THRESHOLDS[key]} ({res['outcomes_' + key[len('reach_') :]]})")
    if res["penetrations"]:
        out.append(f"{res['penetrations']} penetrating runs")
    if res["arm"]:
        tz = res.get("table_zero_gradient")
        if tz is None or tz > THRESHOLDS["table_zero_gradient"]:
            out.append(f"table scene: ‖∇D‖ < 1e-3 at {tz} of collision-free q")
        if res.get("overlap_refused"):
            out.append(f"overlap box: default controller refused: {res['overlap_refused']}")
        elif res.get("overlap_ok_moving", 1):
            out.append(f"overlap box: {res.get('overlap_ok_moving')} 'ok' calls with motion")
    return out


def _fmt(x, pct: bool = False) -> str:
    if x is None:
        return "—"
    if pct:
        return f"{100 * x:.0f} %"
    return f"{x:.3f}" if isinstance(x, float) else str(x)


def markdown(results: list[dict]) -> str:
    head = "| robot | kind | nv | D(q0) | goals built/free (D>0) | N | reach free | reach obstacle | pen | table ∇0 | overlap ok+moving | s |"
    rows = [head, "|" + "---|" * 12]
    for r in results:
        if "error" in r:
            rows.append(f"| {r['name']} | {r['kind']} | {r.get('nv', '—')} | error: {r['error'][:90]} |" + " |" * 8)
            continue
        arm = r["arm"]
        rows.append(
            f"| {r['name']} | {r['kind']} | {r['nv']} | {r['D_q0']:.3f} | {r['goals_built']}/{r['goals_free']} ({r.get('goals_positive', '—')}) | {len(r.get('free_runs', []))} | "
            f"{_fmt(r['reach_free'], True)} | {_fmt(r['reach_obstacle'], True)} | {r['penetrations']} | "
            f"{_fmt(r.get('table_zero_gradient'), True) if arm else 'n/a'} | "
            f"{r.get('overlap_ok_moving', '—') if arm else 'n/a'} | {r['seconds']:.0f} |"
        )
    passed = sum(not failures(r) for r in results)
    rows.append("")
    rows.append(f"{passed}/{len(results)} robots meet every must-show threshold.")
    return "\n".join(rows) + "\n"


def _code_version() -> dict:
    import ccbf_manip

    root = Path(ccbf_manip.__file__).resolve().parents[1]
    try:
        rev = subprocess.run(["git", "-C", str(root), "rev-parse", "--short", "HEAD"], capture_output=True, text=True)
        head = rev.stdout.strip()
        dirty = subprocess.run(["git", "-C", str(root), "status", "--porcelain"], capture_output=True, text=True).stdout
    except OSError:
        head, dirty = "", ""
    return {"ccbf_manip": str(root), "commit": head, "dirty": bool(dirty.strip())}


def _worker(args: tuple[Entry, Counts, str]) -> dict:
    entry, counts, workdir = args
    with contextlib.suppress(OSError):
        os.nice(10)
    return measure(entry, counts, Path(workdir))


def run(entries: list[Entry], counts: Counts, out: Path, *, jobs: int = 1, progress: bool = True) -> list[dict]:
    """Measure every entry (``jobs`` processes); writes ``results.json`` and ``table.md`` to ``out``."""
    out.mkdir(parents=True, exist_ok=True)
    (out / "srdf").mkdir(exist_ok=True)
    todo = [(e, counts, str(out / "srdf")) for e in entries]
    results: dict[str, dict] = {}
    meta = {"counts": asdict(counts), "code": _code_version(), "thresholds": THRESHOLDS}

    def save() -> None:
        ordered = [results[e.name] for e in entries if e.name in results]
        (out / "results.json").write_text(json.dumps({"meta": meta, "robots": ordered}, indent=1, default=str))
        (out / "table.md").write_text(markdown(ordered))

    if jobs > 1:
        import multiprocessing as mp

        with mp.get_context("spawn").Pool(jobs, maxtasksperchild=1) as pool:
            for res in pool.imap_unordered(_worker, todo):
                results[res["name"]] = res
                save()
                if progress:
                    print(f"{res['name']}: {failures(res) or 'pass'} ({res['seconds']} s)", flush=True)
    else:
        for item in todo:
            res = _worker(item)
            results[res["name"]] = res
            save()
            if progress:
                print(f"{res['name']}: {failures(res) or 'pass'} ({res['seconds']} s)", flush=True)
    save()
    return [results[e.name] for e in entries if e.name in results]


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description="Measure the defaults on the dev corpus (module docstring).")
    ap.add_argument("--out", type=Path, default=Path("corpus_results"))
    ap.add_argument("--robots", default="", help="comma-separated names (default: every available entry)")
    ap.add_argument("--kinds", default="", help="comma-separated kinds to keep (e.g. arm,arm+gripper)")
    ap.add_argument("--jobs", type=int, default=1)
    ap.add_argument("--goals", type=int, default=Counts.goals)
    ap.add_argument("--pairs", type=int, default=Counts.pairs)
    ap.add_argument("--table", type=int, default=Counts.table)
    ap.add_argument("--overlap-steps", type=int, default=Counts.overlap_steps)
    ap.add_argument("--srdf-samples", type=int, default=Counts.srdf_samples)
    ap.add_argument("--duration", type=float, default=Counts.duration)
    ap.add_argument("--seed", type=int, default=Counts.seed)
    ap.add_argument("--phantom", action="store_true", help="measure convex-hull phantom contacts instead (arms)")
    ap.add_argument(
        "--render", type=Path, nargs="+", help="only re-render earlier results.json files (merged by robot)"
    )
    args = ap.parse_args(argv)
    if args.render:
        merged: dict[str, dict] = {}
        for path in args.render:
            doc = json.loads(path.read_text())
            for r in doc["robots"]:
                merged[r["name"]] = {**r, "code": doc["meta"]["code"]["commit"]}
        print(markdown([summarize(r) for r in merged.values()]))
        return 0
    entries = [e for e in load_manifest() if e.available]
    if args.robots:
        names = set(args.robots.split(","))
        unknown = names - {e.name for e in entries}
        if unknown:
            ap.error(f"unknown or unavailable robots: {', '.join(sorted(unknown))}")
        by_name = {e.name: e for e in entries}
        entries = [by_name[n] for n in dict.fromkeys(args.robots.split(","))]  # in the order given
    if args.kinds:
        entries = [e for e in entries if e.kind in set(args.kinds.split(","))]
    counts = Counts(
        goals=args.goals,
        pairs=args.pairs,
        table=args.table,
        overlap_steps=args.overlap_steps,
        srdf_samples=args.srdf_samples,
        duration=args.duration,
        seed=args.seed,
    )
    if args.phantom:
        from phantom import run_phantom

        run_phantom([e for e in entries if e.is_arm], counts, args.out, jobs=args.jobs)
        return 0
    results = run(entries, counts, args.out, jobs=args.jobs)
    print(markdown(results))
    print(f"wrote {args.out / 'results.json'} and {args.out / 'table.md'}")
    return 0


if __name__ == "__main__":
    sys.path.insert(0, str(HERE))
    raise SystemExit(main())
