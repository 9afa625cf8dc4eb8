"""Execute a planned path through the safety filter while an obstacle moves onto it.

A path planned in an empty world (here: three waypoints; in practice an OMPL or MoveIt plan)
is followed by :class:`ccbf_manip.PathFollower`. At t = 0.3 s a ball starts moving onto the
path (the hand position three quarters along it, where the arm has not arrived yet) and stays
there. Without the filter the arm runs through the ball; through the
CBF-QP it stops short of it (``--ccbf``: the CCBF-QP, which slides along it).

    python examples/planned_path_moving_obstacle.py [--ccbf]
"""

from __future__ import annotations

import argparse

import numpy as np
import pinocchio as pin

import ccbf_manip as cm

#: When the ball moves (s), how long the move takes, and where along the path (arc fraction) it stops.
T_MOVE, MOVE_TIME, AT = 0.3, 0.5, 0.75


def setup(robot: cm.Robot) -> tuple[np.ndarray, np.ndarray, cm.Scene, dict]:
    """Waypoints of the plan, the scene (ball parked far away) and the ball's motion."""
    start = robot.q0.copy()
    goal = pin.integrate(robot.model, start, np.array([1.6, 0.3, 0.0, 0.4, 0.0, -0.3, 0.0]))
    waypoints = np.array([start, pin.interpolate(robot.model, start, goal, 0.5), goal])
    data = robot.model.createData()
    follower = cm.PathFollower(waypoints, robot)
    pin.framesForwardKinematics(robot.model, data, follower.at(AT * follower.length))
    hand = np.array(data.oMf[robot.model.nframes - 1].translation)
    parked = hand + np.array([0.0, 0.0, 0.8])
    scene = cm.Scene([cm.Sphere("ball", radius=0.07, pose=pin.SE3(np.eye(3), parked))])

    def ball(t: float):
        s = float(np.clip((t - T_MOVE) / MOVE_TIME, 0.0, 1.0))
        moving = 0.0 < (t - T_MOVE) < MOVE_TIME
        velocity = (hand - parked) / MOVE_TIME if moving else np.zeros(3)
        return pin.SE3(np.eye(3), parked + s * (hand - parked)), velocity

    return waypoints, goal, scene, {"ball": ball}


def unfiltered_min_distance(robot, field, follower, motion, q0, *, dt=0.01, duration=8.0) -> float:
    """Minimum robot–ball distance when the path follower's command is applied as is."""
    q, best = q0.copy(), np.inf
    for k in range(int(duration / dt)):
        for name, fn in motion.items():
            pose, twist = fn(k * dt)
            field.scene.set_pose(name, pose, velocity=twist)
        best = min(best, field.evaluate(q, full_jacobian=False).min_distance)
        q = pin.integrate(robot.model, q, follower(q) * dt)
    return float(best)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--ccbf", action="store_true", help="CCBF-QP (circulates around the ball) instead of the CBF-QP")
    args = ap.parse_args(argv)
    robot = cm.load_robot("panda")
    waypoints, goal, scene, motion = setup(robot)
    field = cm.DistanceField(robot, scene)
    blind = unfiltered_min_distance(robot, field, cm.PathFollower(waypoints, robot), motion, waypoints[0])
    print(f"path follower alone: min distance to the ball {blind:+.3f} m ({'COLLIDES' if blind < 0 else 'clear'})")
    waypoints, goal, scene, motion = setup(robot)
    field = cm.DistanceField(robot, scene)
    ctrl = cm.CCBFController(field, circulation=args.ccbf, goal=goal if args.ccbf else None)
    traj = cm.simulate(ctrl, cm.PathFollower(waypoints, robot), waypoints[0], duration=8.0, obstacle_motion=motion)
    label = "CCBF-QP" if args.ccbf else "CBF-QP"
    print(
        f"through the {label}: min distance {np.min(traj.min_distance):+.3f} m, {traj.status}"
        f" (final error {traj.final_error:.3f} rad)"
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
