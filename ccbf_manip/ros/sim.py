"""``ccbf-manip ros-sim ROBOT``: a stand-in robot (what ros2_control and a velocity controller do).

It integrates the last command received on ``--command-topic`` (default
``/ccbf_filter/command``: the filter node's output) and publishes ``/joint_states`` at a fixed
``--rate`` from a thread paced on absolute deadlines. Like a ``JointGroupVelocityController``
it holds the last velocity until a new one arrives; a ``JointTrajectory`` command
(``--command-type trajectory``) is followed through its first point (its velocities, or the
step to its positions over ``time_from_start``). Positions are clipped into the joint limits.
``--viewer`` shows the robot in meshcat, with the scene file's obstacles and those published
on ``--obstacles-topic`` (the filter's ``~/obstacles`` by default).

On SIGINT/SIGTERM it stops, writes ``--report FILE`` (JSON: joint states published, commands
received, late ticks) if asked, and exits 0.
"""

from __future__ import annotations

import argparse
import json
import math
import signal
import sys
import threading
import time
from collections.abc import Sequence
from typing import Any

import numpy as np

from ..loop import JointMap
from . import require_rclpy
from .markers import marker_batch, world_frames
from .node import add_executor_option, add_realtime_option, add_robot_options, apply_realtime, make_executor, wants_help

__all__ = ["StandInRobot", "build_parser", "main"]


def build_parser() -> argparse.ArgumentParser:
    """Command-line parser of ``ccbf-manip ros-sim``."""
    ap = argparse.ArgumentParser(
        prog="ccbf-manip ros-sim", description="Stand-in robot: integrates a command, publishes /joint_states."
    )
    add_robot_options(ap)
    ap.add_argument("--rate", type=float, default=100.0, metavar="HZ", help="joint state rate (default 100)")
    ap.add_argument("--command-topic", default="/ccbf_filter/command")
    ap.add_argument("--command-type", choices=("velocity", "trajectory"), default="velocity")
    ap.add_argument("--joint-states-topic", default="/joint_states")
    ap.add_argument(
        "--joint-order", default="", metavar="A,B,...",
        help="joint names and order of /joint_states (names the robot lacks are published at 0); default: model order",
    )  # fmt: skip
    ap.add_argument("--start", default="", metavar="Q1,Q2,...", help="start joint positions (model order); default q0")
    ap.add_argument("--node-name", default="ccbf_sim")
    ap.add_argument("--viewer", action="store_true", help="show the robot in meshcat (prints the URL)")
    ap.add_argument("--scene", default="", metavar="FILE", help="TOML scene file drawn by the viewer")
    ap.add_argument("--obstacles-topic", default="/ccbf_filter/obstacles", help="markers drawn by the viewer")
    ap.add_argument("--duration", type=float, default=math.inf, metavar="S", help="stop after S seconds")
    ap.add_argument("--report", default="", metavar="FILE", help="write the counts as JSON at exit")
    ap.add_argument(
        "--wait-for-subscribers", action="store_true",
        help="start publishing once /joint_states has a subscriber and the command a publisher",
    )  # fmt: skip
    add_executor_option(ap)
    add_realtime_option(ap)
    return ap


class StandInRobot:
    """Integrates the command and publishes joint states (module docstring)."""

    def __init__(self, node: Any, robot: Any, options: argparse.Namespace) -> None:
        from sensor_msgs.msg import JointState
        from std_msgs.msg import Float64MultiArray
        from trajectory_msgs.msg import JointTrajectory

        self.node, self.robot, self.options = node, robot, options
        self.joints = JointMap(robot)
        n = len(self.joints)
        if options.start:
            start = np.array([float(v) for v in options.start.split(",")])
            if start.shape != (n,):
                raise ValueError(f"--start has {start.size} values, expected {n} ({list(self.joints.names)})")
        else:
            start = self.joints.positions(robot.q0)
        self.positions = start
        self.velocity = np.zeros(n)
        self.lock = threading.Lock()
        names = [v for v in options.joint_order.split(",") if v] or list(self.joints.names)
        missing = [j for j in self.joints.names if j not in names]
        if missing:
            print(f"ccbf-manip ros-sim: note: --joint-order leaves out {missing}", file=sys.stderr)
        self.order = names
        self._src = np.array([self.joints.index.get(j, -1) for j in names], dtype=int)
        self.msg = JointState(name=list(names))
        self.counts = {"joint_states": 0, "commands": 0, "bad_commands": 0, "late_ticks": 0}
        self.max_lateness = 0.0
        kind = JointTrajectory if options.command_type == "trajectory" else Float64MultiArray
        node.create_subscription(kind, options.command_topic, self.on_command, 10)
        self.pub = node.create_publisher(JointState, options.joint_states_topic, 10)
        self._clock = node.get_clock()
        self.stopped = threading.Event()
        self.running = False

    def matched(self) -> bool:
        """/joint_states has a subscriber and the command topic a publisher."""
        return self.pub.get_subscription_count() > 0 and self.node.count_publishers(self.options.command_topic) > 0

    def on_command(self, msg: Any) -> None:
        """Take a command message as the velocity to hold; a malformed one is counted and ignored."""
        if self.options.command_type == "velocity":
            v = np.asarray(msg.data, dtype=float)
            ok = v.shape == self.velocity.shape and bool(np.isfinite(v).all())
        else:
            v, ok = self._trajectory_velocity(msg)
        with self.lock:
            if self.running:  # counted while joint states are published (a node's watchdog speaks before)
                self.counts["commands"] += 1
            if ok:
                self.velocity = v
            else:
                self.counts["bad_commands"] += 1

    def _trajectory_velocity(self, msg: Any) -> tuple[np.ndarray, bool]:
        v = np.zeros(len(self.joints))
        if not msg.points:  # an empty trajectory: stop and hold
            return v, True
        point = msg.points[0]
        idx = [self.joints.index.get(n, -1) for n in msg.joint_names]
        if len(point.velocities) == len(idx):
            values = np.asarray(point.velocities, dtype=float)
        elif len(point.positions) == len(idx):
            dt = point.time_from_start.sec + 1e-9 * point.time_from_start.nanosec
            with self.lock:
                current = self.positions.copy()
            target = np.asarray(point.positions, dtype=float)
            values = (target - current[np.maximum(idx, 0)]) / max(dt, 1e-3)
        else:
            return v, False
        for k, j in enumerate(idx):
            if j >= 0:
                v[j] = values[k]
        return v, bool(np.isfinite(v).all())

    def run(self) -> None:
        """Publish at the rate until stopped (the thread's target)."""
        period = 1.0 / self.options.rate
        t0 = time.monotonic()
        end = t0 + self.options.duration
        k, last = 0, t0
        self.running = True
        while not self.stopped.is_set():
            deadline = t0 + k * period
            now = time.monotonic()
            if now >= end:
                break
            if deadline > now:
                time.sleep(deadline - now)
            else:
                lateness = now - deadline
                self.max_lateness = max(self.max_lateness, lateness)
                if lateness > period:
                    self.counts["late_ticks"] += 1
            now = time.monotonic()
            self.tick(min(now - last, 5.0 * period))  # real elapsed time: the robot moves in real time
            last, k = now, k + 1
        with self.lock:
            self.running = False
        self.stopped.set()

    def tick(self, dt: float) -> None:
        """Integrate the velocity over ``dt`` (clipped into the joint limits) and publish a joint state."""
        with self.lock:
            p = np.clip(self.positions + self.velocity * dt, self.joints.lower, self.joints.upper)
            self.positions = p
            v = self.velocity.copy()
        msg = self.msg
        msg.header.stamp = self._clock.now().to_msg()
        src = self._src
        msg.position = np.where(src >= 0, p[np.maximum(src, 0)], 0.0).tolist()
        msg.velocity = np.where(src >= 0, v[np.maximum(src, 0)], 0.0).tolist()
        self.pub.publish(msg)
        self.counts["joint_states"] += 1

    def configuration(self) -> np.ndarray:
        """Configuration q of the current joint positions."""
        with self.lock:
            return self.joints.configuration(self.positions)


def _viewer(node: Any, sim: StandInRobot, options: argparse.Namespace) -> Any:
    from visualization_msgs.msg import MarkerArray

    from ..scene import Scene
    from ..viewer import Viewer

    scene = Scene.from_file(options.scene) if options.scene else Scene()
    fixed = set(scene.names)
    viewer = Viewer(sim.robot, scene)
    frames = world_frames(sim.robot.model)

    def on_markers(msg: Any) -> None:
        batch = marker_batch(msg.markers, known=[n for n in scene.names if n not in fixed], frames=frames)
        for name in batch.remove:
            scene.remove(name)
        for obs in batch.obstacles:
            if obs.name in scene and type(scene[obs.name]) is type(obs):
                scene.set_pose(obs.name, obs.pose)
            elif obs.name not in fixed:
                if obs.name in scene:
                    scene.remove(obs.name)
                scene.add(obs)

    node.create_subscription(MarkerArray, options.obstacles_topic, on_markers, 10)
    node.create_timer(1.0 / 30.0, lambda: viewer.display(sim.configuration()))
    print(f"ccbf-manip ros-sim: viewer at {viewer.url}", file=sys.stderr, flush=True)
    return viewer


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of ``ccbf-manip ros-sim``."""
    argv = list(sys.argv[1:] if argv is None else argv)
    if wants_help(argv):
        build_parser().print_help()
        return 0
    try:
        rclpy = require_rclpy()
    except ImportError as exc:
        print(f"ccbf-manip ros-sim: {exc}", file=sys.stderr)
        return 1
    from rclpy.signals import SignalHandlerOptions
    from rclpy.utilities import remove_ros_args

    from ..robot import load_robot

    options = build_parser().parse_args(remove_ros_args(argv))
    try:
        robot = load_robot(
            options.robot,
            srdf=options.srdf or None,
            package_dirs=options.package_dirs,
            locked_joints=options.lock or None,
        )
    except (ValueError, FileNotFoundError, KeyError) as exc:
        print(f"ccbf-manip ros-sim: error: {exc}", file=sys.stderr)
        return 2
    try:  # before rclpy.init and the publishing thread: both inherit it
        sched, problem = apply_realtime(options.realtime_priority)
    except ValueError as exc:
        print(f"ccbf-manip ros-sim: error: {exc}", file=sys.stderr)
        return 2
    if problem:
        print(f"ccbf-manip ros-sim: warning: {problem}; running {sched}", file=sys.stderr)
    context = rclpy.Context()
    rclpy.init(args=["ccbf-manip", *argv], context=context, signal_handler_options=SignalHandlerOptions.NO)
    node = rclpy.create_node(options.node_name, context=context)
    viewer = None
    try:
        sim = StandInRobot(node, robot, options)
        if options.viewer:
            viewer = _viewer(node, sim, options)
    except (ValueError, FileNotFoundError) as exc:
        print(f"ccbf-manip ros-sim: error: {exc}", file=sys.stderr)
        node.destroy_node()
        context.try_shutdown()
        return 2
    executor = make_executor(rclpy, options.executor, context)
    executor.add_node(node)
    for s in (signal.SIGINT, signal.SIGTERM):
        signal.signal(s, lambda signum, frame: sim.stopped.set())
    if options.wait_for_subscribers:
        while context.ok() and not sim.stopped.is_set() and not sim.matched():
            executor.spin_once(timeout_sec=0.05)
    thread = threading.Thread(target=sim.run, name="ros-sim", daemon=True)
    thread.start()
    try:
        while context.ok() and not sim.stopped.is_set():
            executor.spin_once(timeout_sec=0.05)
    finally:
        sim.stopped.set()
        thread.join(timeout=2.0)
        executor.shutdown()
        node.destroy_node()
        context.try_shutdown()
        if viewer is not None:
            viewer.close()
    report = {**sim.counts, "max_lateness_s": sim.max_lateness, "rate": options.rate, "scheduling": sched}
    if options.report:
        with open(options.report, "w") as f:
            json.dump(report, f)
    print(f"ccbf-manip ros-sim: stopped; {json.dumps(report)}", file=sys.stderr)
    return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
