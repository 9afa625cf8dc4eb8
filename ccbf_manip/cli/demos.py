"""``ccbf-manip demo`` and ``run``: goal-reaching demos, teleop and dodge, scene files."""

from __future__ import annotations

import argparse
import sys
import time
from typing import Any

import numpy as np

from ._common import _fmt, _table


def _print_params(sc) -> None:
    n = sc.notes
    a, b = n["beta"]
    print(f"{sc.title} — robot {sc.robot.name} (n = {sc.robot.nv}), obstacles: {', '.join(sc.scene.names) or 'none'}")
    print(
        f"  D: h = {n['h']:g}, δ = {n['margin']:.4f} (m = {n['m']} terms, self-collision {'on' if n['self_collision'] else 'off'}); "
        f"D(q_start) = {n['D_start']:.4f}, D(q_goal) = {n['D_goal']:.4f}"
    )
    print(
        f"  α(D) = −{n['eta']:g}·D, β(D) = {a:g} − {b:g}·D (β(0) = {a:g} < r = {sc.ccbf.radius:.3g}, "
        f"β(D(q_goal)) = {a - b * n['D_goal']:.3f} < 0); Ω pairs: {n['omega_pairs']}; dt = {sc.dt:g} s, horizon {sc.duration:g} s"
    )


def _pace(speed: float):
    """A simulate callback that sleeps so that simulated time runs at ``speed`` × real time."""
    start: list[float] = []

    def wait(t: float) -> None:
        if not start:
            start.append(time.perf_counter() - t / speed)
        delay = start[0] + t / speed - time.perf_counter()
        if delay > 0:
            time.sleep(delay)

    return wait


def _run_scenario(sc, args: argparse.Namespace) -> int:
    from ..scenarios.demos import outcome_row, outcome_table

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
        from ..viewer import Viewer

        vopt = dict(sc.viewer_options)
        viewer = Viewer(
            sc.robot,
            sc.scene,
            server=bool(args.viewer),
            open=args.open,
            quiet=True,
            camera=vopt.get("camera", (1.9, -1.5, 1.3)),
            frame=vopt.get("frame"),
        )
        viewer.show_goal(sc.goal)
        if args.viewer:
            print(f"meshcat viewer: {viewer.url}  (open it in a browser)", flush=True)
        drawings["CCBF-QP"] = viewer.main
        if "CBF-QP" in modes:
            if len(modes) == 2:
                drawings["CBF-QP"] = viewer.add_robot(
                    "cbf",
                    visuals=False,
                    collision=True,
                    collision_color=(0.9, 0.25, 0.2, 0.55),
                    trail_color=(0.9, 0.25, 0.2),
                    label_position=(0.0, 0.0, 1.2),
                    frame=vopt.get("frame"),
                )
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

            def cb(k, t, q, u, info, d=d, pace=pace, label=label, last=last):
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
            print(
                f"\nThe CBF-QP stopped at a spurious equilibrium ({a.status}, ‖q − q_g‖ = {a.final_error:.2f} rad); "
                f"the CCBF-QP reached the goal in {b.time_to_goal:.2f} s."
            )
    if args.plot:
        from ..plots import save_time_series

        p = save_time_series(runs, args.plot, title=sc.title)
        print(f"plot: {p}")
    if viewer is not None:
        main_label = "CCBF-QP" if "CCBF-QP" in runs else "CBF-QP"
        others = {drawings[k].name: v for k, v in runs.items() if k != main_label}
        if want_html:
            p = viewer.save_html(
                args.html, runs[main_label], others=others, speed=args.speed, title=f"ccbf_manip — {sc.title}"
            )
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
    """``ccbf-manip demo``: run a named demo; returns the exit status."""
    from ..scenarios import demos

    name = args.name or demos.DEFAULT_DEMO
    if name == "teleop":
        return _run_teleop(args)
    if name == "dodge":
        return _run_dodge(args)
    if name in ("carry", "handover"):  # a held box; two arms in one filter
        from . import cells

        return cells.run(name, args)
    if name == "cloud":
        return _run_cloud(args)
    if name not in demos.DEMOS:
        print(f"ccbf-manip demo: unknown demo '{name}'. Demos:", file=sys.stderr)
        _list_demos(sys.stderr)
        return 2
    sc = demos.load_demo(name)
    return _run_scenario(sc, args)


def _list_demos(stream=None) -> None:
    from ..io.scenario_file import tomllib as _toml
    from ..scenarios import demos

    stream = sys.stdout if stream is None else stream
    for name in demos.DEMOS:
        with open(demos.demo_path(name), "rb") as f:
            title = _toml.load(f).get("demo", {}).get("title", "")
        print(f"  {name:12s} {title}", file=stream)
    from .cells import DEMOS as CELL_DEMOS

    for name, desc in {**demos.SPECIAL_DEMOS, **CELL_DEMOS}.items():
        print(f"  {name:12s} {desc}", file=stream)


def cmd_run(args: argparse.Namespace) -> int:
    """``ccbf-manip run``: run a scenario file; returns the exit status."""
    from ..scenarios.demos import load_scenario

    sc = load_scenario(args.scene)
    return _run_scenario(sc, args)


def _run_teleop(args: argparse.Namespace) -> int:
    from ..robot import load_robot
    from ..scenarios.demos import teleop, teleop_scene

    circulation = args.circulation_only  # teleop: the plain CBF-QP filter unless --ccbf
    duration = args.duration or 12.0
    robot = load_robot("panda")
    scene = teleop_scene()
    viewer = None
    if args.viewer or args.html:
        from ..viewer import Viewer

        # The loop moves the ball with scene.set_pose; the viewer follows through scene.version.
        viewer = Viewer(robot, scene, server=bool(args.viewer), open=args.open, quiet=True, camera=(1.3, -1.3, 1.0))
        if args.viewer:
            print(f"meshcat viewer: {viewer.url}  (open it in a browser)", flush=True)
            if args.wait_browser > 0:
                _wait_browser(viewer, args.wait_browser)
    paced = not args.no_pace
    loop = "a loop paced at 100 Hz" if paced else "an unpaced loop (--no-pace: as fast as it can, 10 ms time step)"
    print(
        "filter any velocity — panda; a scripted operator commands tool velocities and knows nothing about "
        f"obstacles; {'CCBF-QP' if circulation else 'CBF-QP'} filter in {loop}; a ball swings across"
    )
    res = teleop(
        duration=duration,
        circulation=circulation,
        viewer=viewer if args.viewer else None,
        progress=not args.quiet,
        robot=robot,
        scene=scene,
        realtime=paced,
    )
    tr = res.trajectory
    du = np.linalg.norm(tr.u - tr.u_nominal, axis=1)
    rows = [
        (
            tr.meta["label"],
            f"{tr.t[-1]:.1f}",
            f"{res.rate:.0f}",
            f"{res.achieved_rate:.0f}",
            f"{res.mean_step_time * 1e3:.2f} / {res.max_step_time * 1e3:.2f}",
            res.overruns,
            f"{100 * res.modified:.0f}%",
            f"{du.max():.3f}",
            _fmt(float(np.min(tr.D)), ".4f"),
            _fmt(float(np.min(tr.min_distance)), ".4f"),
        )
    ]
    print()
    print(
        _table(
            rows,
            (
                "run",
                "duration (s)",
                "rate (Hz)",
                "achieved (Hz)",
                "filter mean/max (ms)",
                "overruns",
                "steps modified",
                "max ‖u−u_d‖",
                "min D",
                "min distance (m)",
            ),
        )
    )
    budget = 1e3 / res.rate
    how = (
        f"paced at {res.rate:g} Hz" if res.paced else f"unpaced (--no-pace: as fast as it can, {budget:g} ms time step)"
    )
    print(
        f"\nloop {how}: achieved {res.achieved_rate:.1f} Hz; worst step {res.max_loop_time * 1e3:.2f} ms of the "
        f"{budget:g} ms budget, {res.overruns} filter calls over it"
    )
    if args.plot:
        from ..plots import save_time_series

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
    from ..scenarios import dodge as dg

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
        from ..plots import save_time_series

        print(f"plot: {save_time_series(runs, args.plot, title='dodge: a ball thrown at the hand')}")
    if args.html or args.viewer:
        from ..scene import Scene, Sphere
        from ..viewer import Viewer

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


def _run_cloud(args: argparse.Namespace) -> int:
    from ..scenarios.cloud_demo import run_cloud_demo

    viewer: Any = None
    on_step = None
    if args.viewer:
        from ..robot import load_robot
        from ..scene import Scene
        from ..viewer import Viewer

        robot = load_robot("panda")
        shown = Scene()  # the sensed cloud and, translucent, the true primitives

        def on_step(k, t, q, scene, world):
            nonlocal viewer
            if viewer is None:
                for obs in (*scene, *world):
                    shown.add(obs)
                viewer = Viewer(robot, shown, server=True, open=args.open, quiet=True)
                print(f"meshcat viewer: {viewer.url}", flush=True)
                if args.wait_browser:
                    _wait_browser(viewer, args.wait_browser)
            for obs in world:
                shown.set_pose(obs.name, obs.pose)  # also tells the viewer to look at the cloud
            viewer.display(q)

    duration = args.duration or 8.0
    print(f"cloud — panda; the filter sees only a 2-camera point cloud (10 Hz, self-filtered); {duration:g} s at 50 Hz")
    res, _, _ = run_cloud_demo(duration=duration, on_step=on_step)
    ms = np.asarray(res.step_ms)
    print(
        f"steps {res.steps}; points per frame {res.points_per_frame:.0f}; filter step median {np.median(ms):.2f} ms, "
        f"p95 {np.percentile(ms, 95):.2f} ms; status {', '.join(sorted(res.statuses))}"
    )
    print(
        f"true distance to the primitives: min {res.min_true_distance * 100:.1f} cm; penetrations {res.penetrations}; "
        f"final ‖q ⊖ q_goal‖ {res.goal_error:.3f} rad"
    )
    if viewer is not None:
        if args.viewer and not args.no_wait:
            print("ctrl-c to exit", flush=True)
            try:
                while True:
                    time.sleep(1.0)
            except KeyboardInterrupt:
                pass
        viewer.close()
    return 0 if res.penetrations == 0 else 1


def _add_run_options(p: argparse.ArgumentParser) -> None:
    g = p.add_mutually_exclusive_group()
    g.add_argument(
        "--compare",
        action="store_true",
        help="run the CBF-QP and the CCBF-QP from the same start and compare them (the default)",
    )
    g.add_argument("--no-circulation", action="store_true", help="run only the plain CBF-QP (paper eq. 1)")
    g.add_argument(
        "--circulation-only",
        "--ccbf",
        action="store_true",
        dest="circulation_only",
        help="run only the CCBF-QP (paper eq. 2); for teleop: use the CCBF-QP filter",
    )
    p.add_argument(
        "--viewer",
        action=argparse.BooleanOptionalAction,
        default=False,
        help="stream to a meshcat viewer on 127.0.0.1 and print its URL (default: --no-viewer)",
    )
    p.add_argument("--open", action="store_true", help="with --viewer: open the page in the default browser")
    p.add_argument("--html", metavar="FILE", help="save a self-contained static HTML animation")
    p.add_argument(
        "--plot", metavar="FILE", help="save D(t), min distance, ‖u − u_d‖ and the closest term (PNG/PDF/SVG)"
    )
    p.add_argument(
        "--duration", type=float, default=None, help="simulated horizon in seconds (default: the scenario's)"
    )
    p.add_argument(
        "--speed", type=float, default=1.0, help="playback speed in the viewer and the HTML file (default 1)"
    )
    p.add_argument(
        "--wait-browser",
        type=float,
        default=0.0,
        metavar="S",
        help="with --viewer: wait up to S seconds for a browser before running",
    )
    p.add_argument("--no-wait", action="store_true", help="with --viewer: exit after the run instead of replaying")
    p.add_argument("--quiet", action="store_true", help="no progress bars")
