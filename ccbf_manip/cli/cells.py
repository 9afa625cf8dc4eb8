"""``ccbf-manip demo carry`` and ``ccbf-manip demo handover``: a held box, two arms in one filter."""

from __future__ import annotations

import argparse
import math
import sys

DEMOS = {
    "carry": "panda picks a box, carries it over a wall into a shelf; the attached box never touches anything",
    "handover": "two pandas swap their hands' places through the shared space: CBF-QP vs CCBF-QP vs omega='auto'",
}


def run(name: str, args: argparse.Namespace) -> int:
    """Run one of :data:`DEMOS`; returns the exit status."""
    return _carry(args) if name == "carry" else _handover(args)


def _carry(args: argparse.Namespace) -> int:
    from ..robot import load_robot
    from ..scenarios import carry as ca

    robot = load_robot("panda")
    duration = args.duration or 20.0
    print(
        f"carry — panda, box {ca.BOX_SIZE} m attached to {ca.TOOL} after the grasp; table, wall, shelf; "
        f"self-collision on; phases approach → descend → carry (horizon {duration:g} s each)",
        flush=True,
    )
    res = ca.carry(robot, duration=duration, circulation=not args.no_circulation)
    for phase, tr in res.phases.items():
        t = f"{tr.time_to_goal:.2f} s" if tr.time_to_goal is not None else "—"
        print(
            f"  {phase:9s} {tr.status:8s} time to goal {t:>8s}  min distance {float(min(tr.min_distance)) * 1e3:6.1f} mm"
        )
    print(f"  held box: smallest true distance over the carry {res.box_min_distance * 1e3:.1f} mm")
    print(
        f"  the same carry with the box not attached (invisible to the filter): box distance "
        f"{res.unattached_box_min_distance * 1e3:.1f} mm ({'collides' if res.unattached_box_min_distance < 0 else 'clear'})"
    )
    if args.html or args.viewer:
        _show(robot, res, args)
    return 0 if res.ok else 1


def _show(robot, res, args) -> None:
    from ..scenarios import carry as ca
    from ..viewer import Viewer

    scene, box = ca.carry_scene()
    scene.remove("box")
    robot.attach(box, ca.TOOL, q=res.phases["carry"].q[0])
    viewer = Viewer(robot, scene, server=bool(args.viewer), open=args.open, quiet=True)
    tr = res.phases["carry"]
    if args.html:
        p = viewer.save_html(args.html, tr, speed=args.speed, title="ccbf_manip — carry")
        print(f"static HTML animation (carry phase): {p}")
    if args.viewer:
        print(f"meshcat viewer: {viewer.url}", flush=True)
        viewer.play(tr, speed=args.speed)
    viewer.close()
    robot.detach("box")


def _handover(args: argparse.Namespace) -> int:
    from ..combine import load_cell
    from ..scenarios import handover as ho

    robot = load_cell("dual_panda")
    count = getattr(args, "problems", None) or 5
    duration = args.duration or 15.0
    print(
        f"handover — {robot.name} (n = {robot.nv}, one filter over both arms), {count} swap problems: each hand "
        f"starts where the other must go; joint-space goal potential; horizon {duration:g} s",
        flush=True,
    )
    problems = ho.handover_problems(robot, count)
    filters = list(ho.FILTERS)
    if args.no_circulation:
        filters = ["CBF-QP"]
    elif args.circulation_only:
        filters = ["CCBF-QP"]
    say = None if args.quiet else (lambda msg: print(f"  {msg}", file=sys.stderr, flush=True))
    rates = ho.reach_rates(robot, problems, duration=duration, filters=filters, progress=say)
    print(ho.format_reach_table(rates, n=len(problems), robot=robot.name))
    if args.html and problems:
        from ..nominal import GoalPotential
        from ..simulate import simulate
        from ..viewer import Viewer

        p = problems[0]
        field = ho.cell_field(robot)
        tr = simulate(
            ho.cell_controller(field, goal=p.q_goal),
            GoalPotential(p.q_goal, gain=1.0, saturation=1.0),
            p.q_start,
            dt=0.02,
            duration=duration,
        )
        viewer = Viewer(robot, None, server=False, quiet=True)
        out = viewer.save_html(args.html, tr, speed=args.speed, title="ccbf_manip — handover (CCBF-QP)")
        print(f"static HTML animation (problem 1, CCBF-QP): {out}")
        viewer.close()
    ok = all(math.isfinite(r["min_distance"]) and r["min_distance"] > 0 for r in rates.values())
    return 0 if ok else 1
