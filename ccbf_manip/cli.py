"""The ``ccbf-manip`` command (also ``python -m ccbf_manip``).

Subcommands::

    ccbf-manip robots                      the robot registry
    ccbf-manip inspect ROBOT_OR_URDF       joints, limits, collision geometry and pairs, Ω
    ccbf-manip srdf ROBOT_OR_URDF -o F     self-collision matrix (MoveIt-style sampling) → SRDF
    ccbf-manip demo [NAME] [options]       a demo scenario (default: panda_wall, CBF vs CCBF)
    ccbf-manip run SCENE.toml [options]    a scenario from a scene file
    ccbf-manip bench [options]             the filter-step benchmark

``ccbf-manip demo`` with no argument is the headless "main job": it runs the default demo
with the plain CBF-QP and with the CCBF-QP from the same start and prints the outcome table.
"""

from __future__ import annotations

import argparse
import contextlib
import math
import signal
import sys
import threading
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any, Sequence

import numpy as np

__all__ = ["main", "build_parser"]


# ----------------------------------------------------------------------------------------
# helpers
# ----------------------------------------------------------------------------------------
def _table(rows: Sequence[Sequence[Any]], header: Sequence[str]) -> str:
    cells = [[str(c) for c in header]] + [[str(c) for c in r] for r in rows]
    widths = [max(len(r[i]) for r in cells) for i in range(len(header))]
    lines = ["  ".join(c.ljust(w) for c, w in zip(r, widths)).rstrip() for r in cells]
    lines.insert(1, "  ".join("-" * w for w in widths))
    return "\n".join(lines)


def _fmt(v, spec=".3f") -> str:
    if v is None:
        return "—"
    if isinstance(v, float) and not math.isfinite(v):
        return "inf" if v > 0 else "—"
    return format(v, spec)


# ----------------------------------------------------------------------------------------
# robots
# ----------------------------------------------------------------------------------------
def cmd_robots(args: argparse.Namespace) -> int:
    import pinocchio as pin

    from . import registry

    rows = []
    for name in registry.robot_names():
        spec = registry.robot_spec(name)
        try:
            urdf, srdf, _ = registry.resolve_paths(name)
            model = pin.buildModelFromUrdf(str(urdf))  # kinematics only: fast
            locked = [j for j in spec.locked_joints if model.existJointName(j)]
            nv = model.nv - sum(model.nvs[model.getJointId(j)] for j in locked)
            nq = model.nq - sum(model.nqs[model.getJointId(j)] for j in locked)
            dof = f"{nv}" + (f" (nq {nq})" if nq != nv else "")
            has_srdf = "yes" if srdf is not None and Path(srdf).is_file() else "no"
        except Exception as exc:  # missing example-robot-data, broken file
            dof, has_srdf = "?", "?"
            spec = registry.RobotSpec(spec.urdf, description=f"unavailable: {exc}")
        rows.append((name, dof, spec.source, has_srdf, spec.description))
    print(_table(rows, ("name", "DoF", "source", "SRDF", "description")))
    print("\nLoad one with ccbf_manip.load_robot(NAME); details: ccbf-manip inspect NAME")
    return 0


# ----------------------------------------------------------------------------------------
# inspect
# ----------------------------------------------------------------------------------------
_BASES = {
    "fixed": "fixed (the root link is the world; load_robot(..., base='free' | 'planar') to float it)",
    "free": "free (free-flyer root joint: 6 base velocities, Ω mixes the base twist and the joints)",
    "planar": "planar (planar root joint: x, y, yaw velocities, Ω mixes them with the joints)",
}


def _listed(items: Sequence[str], shown: int | None, sep: str = ", ") -> str:
    """The first ``shown`` items (all when None), and "..." if some were left out."""
    head = list(items[:shown])
    return sep.join(head) + (f"{sep}... {len(items) - len(head)} more" if len(head) < len(items) else "")


def _print_model_checks(robot, *, shown: int | None) -> None:
    """Base, mimic joints, fixed pairs left out of D, q0 on a limit."""
    from .terms.collision import CollisionPairs

    print(f"\nbase: {_BASES.get(robot.base, robot.base)}")
    mimic = [f"{a} = {k:g}·{b} + {o:g}" for a, (b, k, o) in robot.mimic_joints.items()]
    print(f"mimic joints: {len(mimic)}" + (f" ({_listed(mimic, shown)})" if mimic else ""))
    world = [go.name for go in robot.collision_model.geometryObjects if go.parentJoint == 0]
    if world:
        print(
            f"geometries fixed to the world: {len(world)} ({_listed(world, shown)}); "
            "their pairs with static obstacles are left out of D (constant distance)"
        )
    else:
        print("geometries fixed to the world: 0")
    pairs = CollisionPairs(robot, None, self_collision=True)
    fixed = [f"{e.label}: {e.distance:+.4f} m" for e in pairs.excluded]
    print(f"fixed self pairs excluded: {len(fixed)}" + ("\n  " + _listed(fixed, shown, "\n  ") if fixed else ""))
    # self pairs in collision at q0 and always-colliding pairs: listed with the self-collision pairs below
    print(f"joints at a limit in q0: {', '.join(_joints_at_limit(robot)) or 'none'}")


def _joints_at_limit(robot) -> list[str]:
    """1-DoF joints whose q0 value is on (within 1e-9 of) a finite position limit."""
    model, out = robot.model, []
    for j in range(1, model.njoints):
        if model.nqs[j] != 1:
            continue
        i = model.idx_qs[j]
        lo, hi, v = model.lowerPositionLimit[i], model.upperPositionLimit[i], robot.q0[i]
        if hi - lo < 1e9 and (abs(v - lo) < 1e-9 or abs(v - hi) < 1e-9):
            out.append(f"{model.names[j]} ({'lower' if abs(v - lo) < 1e-9 else 'upper'})")
    return out


def cmd_inspect(args: argparse.Namespace) -> int:
    import warnings

    import pinocchio as pin

    from .collision_matrix import SelfCollisionWarning, compute_collision_matrix, pairs_in_collision
    from .omega import check_omega, default_omega, omega_kernel
    from .robot import load_robot

    kw: dict[str, Any] = {}
    if args.srdf:
        kw["srdf"] = args.srdf
    if args.package_dir:
        kw["package_dirs"] = args.package_dir
    if args.lock is not None:
        kw["locked_joints"] = args.lock
    with warnings.catch_warnings():  # printed below, with the always-colliding pairs
        warnings.simplefilter("ignore", SelfCollisionWarning)
        robot = load_robot(args.robot, base=args.base, **kw)
    model = robot.model
    print(f"robot {robot.name}: nq = {robot.nq}, nv = n = {robot.nv}")
    print(f"  URDF: {robot.urdf_path}")
    print(f"  SRDF: {robot.srdf_path or '—'}" + (f" (unknown links ignored: {robot.srdf_unknown_links})" if robot.srdf_unknown_links else ""))
    if robot.locked_joints:
        print(f"  locked joints: {', '.join(robot.locked_joints)}")
    print(f"  reference posture q0 = {np.array2string(robot.q0, precision=3, max_line_width=200)}"
          + (f"  (SRDF postures: {', '.join(robot.postures)})" if robot.postures else ""))

    print("\njoints")
    rows = []
    vel = np.asarray(model.velocityLimit)
    for j in range(1, model.njoints):
        iq, iv, nq_j = model.idx_qs[j], model.idx_vs[j], model.nqs[j]
        kind = model.joints[j].shortname().replace("JointModel", "")
        if nq_j == 1:
            lo, hi = model.lowerPositionLimit[iq], model.upperPositionLimit[iq]
            lim = f"[{lo:+.3f}, {hi:+.3f}]"
        else:
            lim = "continuous" if nq_j == 2 else f"nq = {nq_j}"
        v = vel[iv : iv + model.nvs[j]]
        rows.append((j, model.names[j], kind, lim, ", ".join(f"{x:.3g}" for x in v) if np.all(v > 0) else "none"))
    print(_table(rows, ("#", "name", "type", "position limits (rad or m)", "velocity limit")))
    _print_model_checks(robot, shown=None if args.all_pairs else 5)

    print("\ncollision geometry")
    geoms: list[tuple[Any, ...]] = []
    for i, go in enumerate(robot.collision_model.geometryObjects):
        g = go.geometry
        desc = type(g).__name__
        if hasattr(g, "num_points"):
            desc += f" ({g.num_points} vertices)"
        geoms.append((i, go.name, robot.geometry_link(i), desc))
    print(_table(geoms, ("#", "geometry", "link", "shape")))

    pairs = robot.self_collision_pairs()
    ng = len(robot.collision_model.geometryObjects)
    total = ng * (ng - 1) // 2
    print(f"\nself-collision pairs: {len(pairs)} of {total} geometry pairs "
          f"(adjacent links and {len(robot.disabled_pairs)} SRDF-disabled link pairs removed)")
    names = [go.name for go in robot.collision_model.geometryObjects]
    shown = pairs if args.all_pairs else pairs[:12]
    for i, j in shown:
        print(f"  {names[i]} | {names[j]}")
    if len(pairs) > len(shown):
        print(f"  ... {len(pairs) - len(shown)} more (--all-pairs)")
    hits = pairs_in_collision(robot)
    live = {frozenset((robot.geometry_link(i), robot.geometry_link(j))) for i, j in pairs}
    cmx = compute_collision_matrix(robot, samples=500, seed=0)  # panda: ~50 ms
    always = [p for p in cmx.pairs if p.key in live and p.fraction >= cmx.always_fraction]
    print("  in collision at q0: " + (", ".join(f"{a}–{b} ({d * 1e3:.1f} mm)" for a, b, d in hits) or "none"))
    print(f"  always in collision (≥ {cmx.always_fraction:g} of {cmx.samples} random samples): "
          + (", ".join(f"{p.link1}–{p.link2} ({p.fraction:.0%})" for p in always) or "none"))
    if hits or always:
        opts = "".join(f" --package-dir {d}" for d in args.package_dir) + "".join(f" --lock {j}" for j in args.lock or ())
        print(f"  → self_collision=True cannot work as is; run: ccbf-manip srdf {args.robot} -o {robot.name}.srdf{opts}")

    n = robot.nv
    omega = check_omega(default_omega(n), n)
    k = omega_kernel(omega)
    print(f"\nΩ (default_omega({n}), n {'even' if n % 2 == 0 else 'odd'}):")
    if k is None:
        print("  skew-symmetric and orthonormal: T = ΩN is a unit tangent for every N (paper §IV-B)")
    else:
        kk = int(np.argmax(np.abs(k)))
        print(f"  skew-symmetric, orthonormal on a {n - 1}-dimensional subspace, kernel k = e_{kk} "
              f"(joint '{robot.joint_names[kk] if kk < len(robot.joint_names) else kk}'): T = 0 when N = ±k (paper §IV-C)")
    pairs_txt = [(i, int(np.flatnonzero(omega[i] > 0.5)[0])) for i in range(n) if np.any(omega[i] > 0.5)]
    print("  pairs (Ω[i, j] = +1): " + ", ".join(f"({i}, {j})" for i, j in pairs_txt))
    if n <= 8:
        for row in omega:
            print("   " + " ".join(" 0" if abs(v) < 0.5 else f"{round(v):+d}" for v in row))

    rep = robot.report
    print("\nURDF check (yourdfpy + mesh resolution)")
    if rep is not None:
        print(f"  {rep.links} links, {rep.joints} joints, {len(rep.meshes)} meshes resolved")
        if rep.warnings:
            print(f"  {len(rep.warnings)} warning(s):")
            for w in rep.warnings[: (None if args.all_pairs else 10)]:
                print(f"    - {w}")
            if not args.all_pairs and len(rep.warnings) > 10:
                print(f"    ... {len(rep.warnings) - 10} more")
        else:
            print("  no warnings")
    return 0


# ----------------------------------------------------------------------------------------
# srdf
# ----------------------------------------------------------------------------------------
def cmd_srdf(args: argparse.Namespace) -> int:
    import warnings

    from .collision_matrix import REASONS, SelfCollisionWarning, compute_collision_matrix
    from .robot import load_robot

    kw: dict[str, Any] = {"package_dirs": args.package_dir}
    if args.srdf:
        kw["srdf"] = args.srdf
    if args.lock is not None:
        kw["locked_joints"] = args.lock
    with warnings.catch_warnings():  # the pairs it names are what this command fixes
        warnings.simplefilter("ignore", SelfCollisionWarning)
        robot = load_robot(args.robot, **kw)
    ng = len(robot.collision_model.geometryObjects)
    print(f"robot {robot.name}: nq = {robot.nq}, {ng} collision geometries; SRDF kept: {robot.srdf_path or '—'}")
    print(f"sampling {args.samples} configurations (seed {args.seed}), 'Always' = in collision in ≥ {args.always:g} of them")
    cm = compute_collision_matrix(robot, samples=args.samples, seed=args.seed, always_fraction=args.always,
                                  progress=not args.quiet)
    out = cm.write_srdf(args.output, base=robot.srdf_path)
    counts = cm.counts()
    meaning = {"Adjacent": "joined by a joint (possibly through links without geometry)",
               "Default": "in collision at q0", "Always": f"in collision in ≥ {args.always:g} of the samples",
               "Never": "in collision in none of the samples"}
    rows = [(r, counts[r], meaning[r]) for r in REASONS] + [("enabled", counts["enabled"], "checked by the distance field")]
    print()
    print(_table(rows, ("reason", "link pairs", "meaning")))
    notes = [p for p in cm.pairs if p.reason == "Default" and p.fraction < args.always]
    for p in notes[:12]:
        print(f"  note: {p.link1}–{p.link2} is in collision at q0 but only in {p.fraction:.1%} of the samples: "
              "a collision-free q0 (SRDF group_state) would keep it checked")
    if len(notes) > 12:
        print(f"  note: {len(notes) - 12} more pairs like these")
    rare = [p for p in cm.enabled() if p.fraction * args.samples <= 10]
    if rare:
        more = f", ... {len(rare) - 12} more" if len(rare) > 12 else ""
        print(f"  kept, seen in collision in ≤ 10 samples (fewer samples could have called them 'Never'): {len(rare)}: "
              + ", ".join(f"{p.link1}–{p.link2} ({round(p.fraction * args.samples)})" for p in rare[:12]) + more)
    print(f"\nwrote {out}: {sum(counts[r] for r in REASONS)} of {counts['total']} link pairs disabled ({cm.seconds:.1f} s)")
    print(f"use it: load_robot({str(args.robot)!r}, srdf={str(out)!r})  or  ccbf-manip inspect {args.robot} --srdf {out}")
    return 0


# ----------------------------------------------------------------------------------------
# demo / run
# ----------------------------------------------------------------------------------------
def _print_params(sc) -> None:
    n = sc.notes
    a, b = n["beta"]
    print(f"{sc.title} — robot {sc.robot.name} (n = {sc.robot.nv}), obstacles: {', '.join(sc.scene.names) or 'none'}")
    print(f"  D: h = {n['h']:g}, δ = {n['margin']:.4f} (m = {n['m']} terms, self-collision {'on' if n['self_collision'] else 'off'}); "
          f"D(q_start) = {n['D_start']:.4f}, D(q_goal) = {n['D_goal']:.4f}")
    print(f"  α(D) = −{n['eta']:g}·D, β(D) = {a:g} − {b:g}·D (β(0) = {a:g} < r = {sc.ccbf.radius:.3g}, "
          f"β(D(q_goal)) = {a - b * n['D_goal']:.3f} < 0); Ω pairs: {n['omega_pairs']}; dt = {sc.dt:g} s, horizon {sc.duration:g} s")


def _pace(speed: float):
    """A simulate callback that sleeps so that simulated time runs at ``speed`` × real time."""
    start = [None]

    def wait(t: float) -> None:
        if start[0] is None:
            start[0] = time.perf_counter() - t / speed
        delay = start[0] + t / speed - time.perf_counter()
        if delay > 0:
            time.sleep(delay)

    return wait


def _run_scenario(sc, args: argparse.Namespace) -> int:
    from .scenarios.demos import outcome_row, outcome_table

    modes = ["CBF-QP", "CCBF-QP"]
    if args.no_circulation:
        modes = ["CBF-QP"]
    elif args.circulation_only:
        modes = ["CCBF-QP"]
    _print_params(sc)
    viewer = None
    drawings: dict[str, Any] = {}
    want_html = bool(args.html)
    if args.viewer or want_html:
        from .viewer import Viewer

        vopt = dict(sc.viewer_options)
        viewer = Viewer(sc.robot, sc.scene, server=bool(args.viewer), open=args.open, quiet=True,
                        camera=vopt.get("camera", (1.9, -1.5, 1.3)), frame=vopt.get("frame"))
        viewer.show_goal(sc.goal)
        if args.viewer:
            print(f"meshcat viewer: {viewer.url}  (open it in a browser)", flush=True)
        drawings["CCBF-QP"] = viewer.main
        if "CBF-QP" in modes:
            if len(modes) == 2:
                drawings["CBF-QP"] = viewer.add_robot(
                    "cbf", visuals=False, collision=True, collision_color=(0.9, 0.25, 0.2, 0.55),
                    trail_color=(0.9, 0.25, 0.2), label_position=(0.0, 0.0, 1.2), frame=vopt.get("frame"))
            else:
                drawings["CBF-QP"] = viewer.main
        for d in drawings.values():
            d.display(sc.q0)
        if args.viewer and args.wait_browser > 0:
            print(f"waiting up to {args.wait_browser:g} s for a browser to connect ...", flush=True)
            _wait_browser(viewer, args.wait_browser)
    runs = {}
    for label in modes:
        cb = None
        if viewer is not None and args.viewer:
            pace = _pace(args.speed)
            d = drawings[label]
            last = [-1.0]

            def cb(k, t, q, u, info, d=d, pace=pace, label=label, last=last):  # noqa: ANN001
                # stream at most ~40 frames per second of wall time (the loop runs at 1/dt)
                now = time.perf_counter()
                if now - last[0] >= 0.025:
                    viewer._sync_scene()
                    d.display(q, info, text=label)
                    last[0] = now
                pace(t)

        runs[label] = sc.run(label == "CCBF-QP", progress=not args.quiet, duration=args.duration, callback=cb)
    print()
    print(outcome_table([outcome_row(k, v) for k, v in runs.items()]))
    if len(runs) == 2:
        a, b = runs["CBF-QP"], runs["CCBF-QP"]
        if a.status != "reached" and b.status == "reached":
            print(f"\nThe CBF-QP stopped at a spurious equilibrium ({a.status}, ‖q − q_g‖ = {a.final_error:.2f} rad); "
                  f"the CCBF-QP reached the goal in {b.time_to_goal:.2f} s.")
    if args.plot:
        from .plots import save_time_series

        p = save_time_series(runs, args.plot, title=sc.title)
        print(f"plot: {p}")
    if viewer is not None:
        main_label = "CCBF-QP" if "CCBF-QP" in runs else "CBF-QP"
        others = {drawings[k].name: v for k, v in runs.items() if k != main_label}
        if want_html:
            p = viewer.save_html(args.html, runs[main_label], others=others, speed=args.speed,
                                 title=f"ccbf_manip — {sc.title}")
            print(f"static HTML animation: {p} ({p.stat().st_size / 1e6:.1f} MB; open it in any browser, offline)")
        if args.viewer:
            _replay_until_interrupt(viewer, runs[main_label], others, args)
        viewer.close()
    if not args.viewer and not args.html and not args.quiet:
        print("\n(watch it: add --viewer for a live meshcat view, or --html run.html for an offline animation)")
    return 0


def _wait_browser(viewer, timeout: float) -> None:
    if viewer.wait(timeout):
        print("browser connected", flush=True)
    else:
        print("no browser yet; running anyway (the viewer replays the run afterwards)", flush=True)


def _replay_until_interrupt(viewer, main, others, args) -> None:
    if args.no_wait:
        return
    print(f"\nreplaying at {args.speed:g}x in the viewer ({viewer.url}); press Ctrl-C to quit", flush=True)
    try:
        while True:
            viewer.play(main, speed=args.speed, others=others)
            time.sleep(1.0)
    except KeyboardInterrupt:
        print()


def cmd_demo(args: argparse.Namespace) -> int:
    from .scenarios import demos

    name = args.name or demos.DEFAULT_DEMO
    if name == "teleop":
        return _run_teleop(args)
    if name == "dodge":
        return _run_dodge(args)
    if name not in demos.DEMOS:
        print(f"ccbf-manip demo: unknown demo '{name}'. Demos:", file=sys.stderr)
        _list_demos(sys.stderr)
        return 2
    sc = demos.load_demo(name)
    return _run_scenario(sc, args)


def _list_demos(stream=None) -> None:
    from .io.scenario_file import tomllib as _toml
    from .scenarios import demos

    stream = sys.stdout if stream is None else stream
    for name in demos.DEMOS:
        with open(demos.demo_path(name), "rb") as f:
            title = _toml.load(f).get("demo", {}).get("title", "")
        print(f"  {name:12s} {title}", file=stream)
    for name, desc in demos.SPECIAL_DEMOS.items():
        print(f"  {name:12s} {desc}", file=stream)


def cmd_run(args: argparse.Namespace) -> int:
    from .scenarios.demos import load_scenario

    sc = load_scenario(args.scene)
    return _run_scenario(sc, args)


def _run_teleop(args: argparse.Namespace) -> int:
    from .robot import load_robot
    from .scenarios.demos import teleop, teleop_scene

    circulation = args.circulation_only  # teleop: the plain CBF-QP filter unless --ccbf
    duration = args.duration or 12.0
    robot = load_robot("panda")
    scene = teleop_scene()
    viewer = None
    if args.viewer or args.html:
        from .viewer import Viewer

        # The loop moves the ball with scene.set_pose; the viewer follows through scene.version.
        viewer = Viewer(robot, scene, server=bool(args.viewer), open=args.open, quiet=True, camera=(1.3, -1.3, 1.0))
        if args.viewer:
            print(f"meshcat viewer: {viewer.url}  (open it in a browser)", flush=True)
            if args.wait_browser > 0:
                _wait_browser(viewer, args.wait_browser)
    paced = not args.no_pace
    loop = "a loop paced at 100 Hz" if paced else "an unpaced loop (--no-pace: as fast as it can, 10 ms time step)"
    print("filter any velocity — panda; a scripted operator commands tool velocities and knows nothing about "
          f"obstacles; {'CCBF-QP' if circulation else 'CBF-QP'} filter in {loop}; a ball swings across")
    res = teleop(duration=duration, circulation=circulation, viewer=viewer if args.viewer else None,
                 progress=not args.quiet, robot=robot, scene=scene, realtime=paced)
    tr = res.trajectory
    du = np.linalg.norm(tr.u - tr.u_nominal, axis=1)
    rows = [(tr.meta["label"], f"{tr.t[-1]:.1f}", f"{res.rate:.0f}", f"{res.achieved_rate:.0f}",
             f"{res.mean_step_time * 1e3:.2f} / {res.max_step_time * 1e3:.2f}", res.overruns,
             f"{100 * res.modified:.0f}%", f"{du.max():.3f}", _fmt(float(np.min(tr.D)), ".4f"),
             _fmt(float(np.min(tr.min_distance)), ".4f"))]
    print()
    print(_table(rows, ("run", "duration (s)", "rate (Hz)", "achieved (Hz)", "filter mean/max (ms)", "overruns",
                        "steps modified", "max ‖u−u_d‖", "min D", "min distance (m)")))
    budget = 1e3 / res.rate
    how = f"paced at {res.rate:g} Hz" if res.paced else f"unpaced (--no-pace: as fast as it can, {budget:g} ms time step)"
    print(f"\nloop {how}: achieved {res.achieved_rate:.1f} Hz; worst step {res.max_loop_time * 1e3:.2f} ms of the "
          f"{budget:g} ms budget, {res.overruns} filter calls over it")
    if args.plot:
        from .plots import save_time_series

        print(f"plot: {save_time_series({tr.meta['label']: tr}, args.plot, title='filter any velocity (teleop)')}")
    if viewer is not None:
        if args.html:
            p = viewer.save_html(args.html, tr, speed=args.speed, title="ccbf_manip — filter any velocity")
            print(f"static HTML animation: {p} ({p.stat().st_size / 1e6:.1f} MB; open it in any browser, offline)")
        if args.viewer:
            _replay_until_interrupt(viewer, tr, {}, args)
        viewer.close()
    return 0


def _run_dodge(args: argparse.Namespace) -> int:
    from .scenarios import dodge as dg

    setup = dg.DodgeSetup.panda()
    if args.sweep:
        print(
            "dodge sweep — panda, ball r = 6 cm thrown at the hand from 6 directions, u_d = "
            f"{args.nominal}, dt = 5 ms; 4 filters per run",
            flush=True,
        )
        say = None if args.quiet else (lambda msg: print(f"  {msg}", file=sys.stderr, flush=True))
        rows = dg.sweep(setup=setup, nominal=args.nominal, progress=say)
        print(dg.format_sweep(rows, setup))
        return 0
    print(
        f"dodge — panda; a ball (r = 6 cm) thrown at the hand from '{args.direction}' at {args.ball_speed:g} m/s; "
        f"u_d = {args.nominal}; dt = 5 ms; CBF-QP and CCBF-QP, each with the velocity term ∂D/∂t and without it"
    )
    runs = dg.compare(speed=args.ball_speed, direction=args.direction, nominal=args.nominal, setup=setup)
    print()
    print(dg.format_table(runs))
    print(
        f"\nthe box absorbs {dg.absorbable_speed(setup, args.direction):.2f} m/s along this direction at the start "
        "(Σ r_i|∂d/∂q_i|); 'overwhelmed' = no command in the box meets the time-varying barrier row"
    )
    if args.plot:
        from .plots import save_time_series

        print(f"plot: {save_time_series(runs, args.plot, title='dodge: a ball thrown at the hand')}")
    if args.html or args.viewer:
        from .scene import Scene, Sphere
        from .viewer import Viewer

        label = "CBF-QP + dD/dt" if args.no_circulation else "CCBF-QP + dD/dt"
        tr = runs[label]
        start = tr.meta["obstacle_poses"][0]["ball"]
        scene = Scene([Sphere("ball", dg.RADIUS, pose=start, color=(0.95, 0.75, 0.1, 1.0))])
        viewer = Viewer(setup.robot, scene, server=bool(args.viewer), open=args.open, quiet=True)
        if args.html:
            p = viewer.save_html(args.html, tr, speed=args.speed, title=f"ccbf_manip — dodge ({label})")
            print(f"static HTML animation ({label}): {p} ({p.stat().st_size / 1e6:.1f} MB)")
        if args.viewer:
            print(f"meshcat viewer: {viewer.url}", flush=True)
            _replay_until_interrupt(viewer, tr, {}, args)
        viewer.close()
    return 0


# ----------------------------------------------------------------------------------------
# bench
# ----------------------------------------------------------------------------------------
def cmd_bench(args: argparse.Namespace, rest: list[str]) -> int:
    try:
        from . import bench
    except ImportError as exc:
        print(f"ccbf-manip bench: the benchmark module is not available ({exc})", file=sys.stderr)
        return 1
    bench.main(rest)
    return 0


# ----------------------------------------------------------------------------------------
# parser
# ----------------------------------------------------------------------------------------
def _add_run_options(p: argparse.ArgumentParser) -> None:
    g = p.add_mutually_exclusive_group()
    g.add_argument("--compare", action="store_true",
                   help="run the CBF-QP and the CCBF-QP from the same start and compare them (the default)")
    g.add_argument("--no-circulation", action="store_true", help="run only the plain CBF-QP (paper eq. 1)")
    g.add_argument("--circulation-only", "--ccbf", action="store_true", dest="circulation_only",
                   help="run only the CCBF-QP (paper eq. 2); for teleop: use the CCBF-QP filter")
    p.add_argument("--viewer", action=argparse.BooleanOptionalAction, default=False,
                   help="stream to a meshcat viewer on 127.0.0.1 and print its URL (default: --no-viewer)")
    p.add_argument("--open", action="store_true", help="with --viewer: open the page in the default browser")
    p.add_argument("--html", metavar="FILE", help="save a self-contained static HTML animation")
    p.add_argument("--plot", metavar="FILE", help="save D(t), min distance, ‖u − u_d‖ and the closest term (PNG/PDF/SVG)")
    p.add_argument("--duration", type=float, default=None, help="simulated horizon in seconds (default: the scenario's)")
    p.add_argument("--speed", type=float, default=1.0, help="playback speed in the viewer and the HTML file (default 1)")
    p.add_argument("--wait-browser", type=float, default=0.0, metavar="S",
                   help="with --viewer: wait up to S seconds for a browser before running")
    p.add_argument("--no-wait", action="store_true", help="with --viewer: exit after the run instead of replaying")
    p.add_argument("--quiet", action="store_true", help="no progress bars")


def build_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="ccbf-manip", description="CCBF-QP safety filters for URDF robots (Pinocchio, Coal, proxsuite, meshcat).")
    from . import __version__

    ap.add_argument("--version", action="version", version=f"ccbf-manip {__version__}")
    sub = ap.add_subparsers(dest="command", metavar="COMMAND")
    sub.add_parser("robots", help="list the robot registry (name, DoF, source, SRDF)")
    p = sub.add_parser("inspect", help="joints, limits, collision geometry and pairs, Ω, URDF check of a robot")
    p.add_argument("robot", metavar="ROBOT_OR_URDF")
    p.add_argument("--srdf", help="SRDF file (disabled collision pairs, postures)")
    p.add_argument("--package-dir", action="append", default=[], metavar="DIR", help="where package:// URIs resolve (repeatable)")
    p.add_argument("--lock", action="append", default=None, metavar="JOINT", help="lock a joint (repeatable)")
    p.add_argument("--all-pairs", action="store_true", help="list every self-collision pair and warning")
    p.add_argument("--base", choices=("fixed", "free", "planar"), default="fixed",
                   help="root joint: fixed to the world (default), free-flyer or planar")
    p = sub.add_parser("srdf", help="generate a self-collision matrix (SRDF disable_collisions), MoveIt-style",
                       description="Sample random configurations and write an SRDF disabling the link pairs that are "
                                   "adjacent, in collision at q0, always (≥ --always) or never in collision.")
    p.add_argument("robot", metavar="ROBOT_OR_URDF")
    p.add_argument("-o", "--output", required=True, metavar="OUT.srdf", help="SRDF file to write")
    p.add_argument("--samples", type=int, default=10000, help="random configurations (default 10000, MoveIt's)")
    p.add_argument("--seed", type=int, default=0, help="random seed (default 0)")
    p.add_argument("--always", type=float, default=0.95, metavar="F",
                   help="'Always' threshold: fraction of samples in collision (default 0.95, MoveIt's)")
    p.add_argument("--srdf", help="existing SRDF: its postures (q0) and disabled pairs are kept in the output")
    p.add_argument("--package-dir", action="append", default=[], metavar="DIR", help="where package:// URIs resolve (repeatable)")
    p.add_argument("--lock", action="append", default=None, metavar="JOINT", help="lock a joint (repeatable)")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p = sub.add_parser("demo", help="run a demo scenario (default: panda_wall, CBF-QP vs CCBF-QP)",
                       description="Run a demo. Without NAME: the default demo, CBF-QP vs CCBF-QP, headless. "
                                   "'ccbf-manip demo --list' lists the demos.")
    p.add_argument("name", nargs="?", metavar="NAME")
    p.add_argument("--list", action="store_true", help="list the demos")
    p.add_argument("--no-pace", action="store_true",
                   help="teleop: run the loop as fast as it can instead of pacing it at 100 Hz (same 10 ms time step)")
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
    _add_run_options(p)
    p = sub.add_parser("run", help="run a scenario from a scene file (robot, obstacles, start, goal, controller)")
    p.add_argument("scene", metavar="SCENE.toml")
    _add_run_options(p)
    sub.add_parser("bench", help="filter-step benchmark (options after 'bench' go to the benchmark; see 'bench --help')",
                   add_help=False)
    sub.add_parser("escape", help="escape benchmark suites on Dask (see 'escape --help')", add_help=False)
    return ap


@contextlib.contextmanager
def _exit_on_termination() -> Iterator[None]:
    """SIGTERM and SIGHUP raise ``SystemExit(128 + signal)`` while the command runs.

    Without this, ``timeout``, systemd or a closed terminal kill the process without unwinding:
    no ``finally``, no ``atexit``, and a viewer's meshcat server is left running (issue 13; the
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
    if argv and argv[0] == "escape":  # issue 12; imported lazily (OMPL, Dask)
        from .escape.cli import main as escape_main

        return escape_main(argv[1:])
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
