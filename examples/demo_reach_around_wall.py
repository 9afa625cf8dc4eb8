"""Panda reaching around a wall, written out with the public API (the same scene as
``ccbf-manip demo panda_wall``, whose scene file is ccbf_manip/scenarios/panda_wall.toml).

    python examples/demo_reach_around_wall.py                 # headless: prints the outcomes
    python examples/demo_reach_around_wall.py --viewer        # live in the browser (meshcat)
    python examples/demo_reach_around_wall.py --html out/wall.html

The plain CBF-QP stops with the hand pressed against the wall (a spurious equilibrium); the
CCBF-QP circulates around the wall's near end and reaches the goal.
"""

from __future__ import annotations

import argparse
import math

import numpy as np

import ccbf_manip as cm
from ccbf_manip.scenarios.paper import outcome_row, outcome_table
from ccbf_manip.viewer import Viewer


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--viewer", action="store_true", help="stream to a meshcat viewer (prints the URL)")
    ap.add_argument("--html", help="save a static HTML animation of both runs")
    args = ap.parse_args(argv)

    robot = cm.load_robot("panda")  # 7 DoF, fingers locked (n odd: Ω's kernel is the last joint)
    scene = cm.Scene([cm.Box("wall", (0.5, 0.04, 0.7), pose=[0.65, 0.0, 0.35], color=(0.85, 0.33, 0.25, 0.9))])
    q_start = np.array([0.9, 0.3, 0.0, -1.9, 0.0, 2.2, 0.785])
    q_goal = np.array([-0.9, 0.3, 0.0, -1.9, 0.0, 2.2, 0.785])

    # D(q): softmin (h = 1 cm) of every link-wall and link-link distance and the joint limits,
    # minus δ = h ln m + 2 cm, so that D > 0 keeps every distance above 2 cm.
    h = 0.01
    m = cm.DistanceField(robot, scene, smoothing=h, self_collision=True).m
    field = cm.DistanceField(robot, scene, smoothing=h, self_collision=True, margin=h * math.log(m) + 0.02)
    nominal = cm.GoalPotential(q_goal, gain=0.5, power=2.0, saturation=1.0, robot=robot)  # u_d = -(q - q_g)

    viewer = None
    if args.viewer or args.html:
        viewer = Viewer(robot, scene, server=args.viewer, camera=(1.5, -0.9, 1.2))
        viewer.show_goal(q_goal)
        ghost = viewer.add_robot(
            "cbf",
            visuals=False,
            collision=True,
            collision_color=(0.9, 0.25, 0.2, 0.55),
            trail_color=(0.9, 0.25, 0.2),
            label_position=(0, 0, 1.2),
        )
    runs = {}
    for label, circulation in (("CBF-QP", False), ("CCBF-QP", True)):
        ctrl = cm.CCBFController(
            field, alpha=cm.LinearAlpha(1.0), beta=cm.LinearBeta(0.5, 10.0), circulation=circulation, goal=q_goal
        )  # checks β(0) < r, β(D(q_g)) < 0
        callback = None
        if args.viewer:
            drawing = viewer.main if circulation else ghost
            callback = lambda k, t, q, u, info, d=drawing, s=label: d.display(q, info, text=s)  # noqa: E731
        runs[label] = cm.simulate(
            ctrl, nominal, q_start, dt=0.01, duration=20.0, goal_tolerance=0.02, callback=callback
        )
        runs[label].meta["label"] = label
    print(outcome_table([outcome_row(k, v) for k, v in runs.items()]))
    if args.html:
        print("wrote", viewer.save_html(args.html, runs["CCBF-QP"], others={"cbf": runs["CBF-QP"]}))
    if args.viewer:
        print("replaying; Ctrl-C to quit")
        try:
            while True:
                viewer.play(runs["CCBF-QP"], others={"cbf": runs["CBF-QP"]})
        except KeyboardInterrupt:
            pass
    if viewer is not None:
        viewer.close()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
