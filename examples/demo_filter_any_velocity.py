"""Filter any velocity: wrap a controller that knows nothing about obstacles.

    python examples/demo_filter_any_velocity.py            # headless, as fast as possible
    python examples/demo_filter_any_velocity.py --viewer   # live, paced at 100 Hz

The pattern for your own robot loop is the ``while`` loop below: read q, get the joint
velocity your code wants (here: a scripted operator driving the panda's hand through a crate),
``u, info = controller.filter(q, u_wanted)``, send u. A ball drifts past (``scene.set_pose``
with its velocity); the distance field and the viewer follow it, and the filter's barrier row
accounts for its motion (∂D/∂t). ``ccbf-manip demo teleop`` runs the same loop.
"""

from __future__ import annotations

import argparse
import time

import numpy as np
import pinocchio as pin

import ccbf_manip as cm
from ccbf_manip.scenarios.demos import ball_pose, ball_velocity, teleop_scene, teleop_signal


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--viewer", action="store_true")
    ap.add_argument("--seconds", type=float, default=12.0)
    args = ap.parse_args(argv)

    robot = cm.load_robot("panda")
    scene = teleop_scene()  # table, crate, ball
    # δ = h ln m + 2 cm: D > 0 keeps every distance above 2 cm
    m = cm.DistanceField(robot, scene, smoothing=0.01, self_collision=True).m
    field = cm.DistanceField(robot, scene, smoothing=0.01, self_collision=True, margin=0.01 * np.log(m) + 0.02)
    safety = cm.CCBFController(field, alpha=cm.LinearAlpha(2.0), circulation=False, velocity_limit=1.0)
    viewer = None
    if args.viewer:
        from ccbf_manip.viewer import Viewer

        viewer = Viewer(robot, scene, camera=(1.3, -1.3, 1.0))

    tool = robot.model.getFrameId("panda_hand_tcp")
    data = robot.model.createData()
    q = np.array([-0.7, 0.0, 0.0, -2.0, 0.0, 2.0, 0.785])
    rate, t, worst = 100.0, 0.0, np.inf
    next_tick = time.perf_counter()
    while t < args.seconds:
        scene.set_pose("ball", ball_pose(t), velocity=ball_velocity(t))  # its velocity: dD/dt in the filter
        # --- your controller: a tool velocity -> joint velocity (damped least squares) ---
        pin.forwardKinematics(robot.model, data, q)
        pin.updateFramePlacement(robot.model, data, tool)
        J = pin.computeFrameJacobian(robot.model, data, q, tool, pin.LOCAL_WORLD_ALIGNED)[:3]
        v = teleop_signal(t, data.oMf[tool].translation)
        u_wanted = J.T @ np.linalg.solve(J @ J.T + 0.05**2 * np.eye(3), v)
        # --- the safety filter ---
        u, info = safety.filter(q, u_wanted)
        worst = min(worst, info.evaluation.min_distance)
        if viewer is not None:
            viewer.display(q, info)
        # --- "send" u: integrate one period ---
        q = pin.integrate(robot.model, q, u / rate)
        t += 1.0 / rate
        if viewer is not None:
            next_tick += 1.0 / rate
            time.sleep(max(0.0, next_tick - time.perf_counter()))
    print(
        f"{args.seconds:g} s at {rate:g} Hz; closest approach {worst * 100:.1f} cm (the operator aimed through the crate)"
    )
    if viewer is not None:
        viewer.close()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
