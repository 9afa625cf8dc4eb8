"""``ccbf-manip ros ROBOT``: the safety-filter node, a thin rclpy adapter over :class:`~ccbf_manip.loop.SafetyLoop`.

Topics (relative names resolve under the node: ``~/command`` is ``/ccbf_filter/command``)::

    in   /joint_states          sensor_msgs/JointState          any order, extra joints ignored
    in   ~/nominal              std_msgs/Float64MultiArray      nv values, model joint order
    in   ~/nominal_trajectory   trajectory_msgs/JointTrajectory first point's velocities by joint_names (Servo)
    in   ~/obstacles            visualization_msgs/MarkerArray  SPHERE, CUBE, CYLINDER (ccbf_manip.ros.markers)
    in   ~/points               sensor_msgs/PointCloud2         xyz FLOAT32/64 in a world-fixed frame: one sensed
                                obstacle, self-filtered (ccbf_manip.ros.points, SafetyLoop.set_points)
    out  ~/command              std_msgs/Float64MultiArray (velocity) or trajectory_msgs/JointTrajectory
                                (trajectory: one point q + q̇·dt at dt = 1/rate), once per joint state
    out  ~/status               diagnostic_msgs/DiagnosticArray

A joint state is answered by one command, computed and published in its callback; ``~/status``
follows at most ``status_rate`` times a second, and at once when the level or the filter status
changes or an input was dropped (so that every WARN for a dropped message is seen). A timer at
``rate`` Hz (at most 100 Hz) is the watchdog: when joint states stop for longer than ``state_timeout`` it
publishes one zero command (a velocity controller would hold the last one) and ERROR statuses
until they resume; before the first joint state it publishes statuses only. Every callback is
guarded: an unexpected error drops that input with a WARN, never stops the node.
SIGINT and SIGTERM stop the node cleanly: a last zero command, a last status, then exit 0.

Every option is a ROS parameter too (``--ros-args -p rate:=200``), the command-line value
being its default.
"""

from __future__ import annotations

import argparse
import array
import math
import os
import signal
import sys
import time
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

from ..loop import Level, LoopStep, SafetyLoop, default_controller
from . import require_rclpy
from .markers import marker_batch, stamp_seconds, world_frames
from .points import cloud_points
from .realtime import RealtimeUnavailableError, scheduling, set_realtime_priority

__all__ = ["FilterNode", "build_parser", "main"]

#: (name, type) of every option that is also a ROS parameter (the name is the argparse dest)
PARAMETERS: tuple[tuple[str, type], ...] = (
    ("robot", str),
    ("srdf", str),
    ("package_dirs", str),
    ("lock", str),
    ("scene", str),
    ("rate", float),
    ("command_type", str),
    ("nominal_timeout", float),
    ("state_timeout", float),
    ("status_rate", float),
    ("self_collision", bool),
    ("clearance", float),
    ("joint_states_topic", str),
    ("executor", str),
    ("realtime_priority", int),
)


def add_robot_options(ap: argparse.ArgumentParser) -> None:
    """ROBOT, --srdf, --package-dir, --lock: as everywhere in ccbf-manip."""
    ap.add_argument("robot", metavar="ROBOT", help="registry name or URDF file")
    ap.add_argument("--srdf", default="", help="SRDF file (disabled collision pairs, postures)")
    ap.add_argument(
        "--package-dir", dest="package_dirs", action="append", default=[], metavar="DIR",
        help="where package:// URIs resolve (repeatable)",
    )  # fmt: skip
    ap.add_argument("--lock", action="append", default=[], metavar="JOINT", help="lock a joint (repeatable)")


def build_parser() -> argparse.ArgumentParser:
    """Command-line parser of ``ccbf-manip ros``."""
    ap = argparse.ArgumentParser(
        prog="ccbf-manip ros",
        description="CCBF safety-filter ROS 2 node: /joint_states + a nominal velocity in, a safe command out.",
        epilog="Every option is also a ROS parameter (--ros-args -p rate:=200); package_dirs and lock "
        f"take '{os.pathsep}'-separated lists there.",
    )
    add_robot_options(ap)
    ap.add_argument("--scene", default="", metavar="FILE", help="TOML scene file: fixed obstacles ([[obstacle]])")
    ap.add_argument("--rate", type=float, default=100.0, metavar="HZ",
                    help="trajectory points are 1/rate ahead; watchdog rate, at most 100 (default 100)")  # fmt: skip
    ap.add_argument("--command-type", choices=("velocity", "trajectory"), default="velocity")
    ap.add_argument("--node-name", default="ccbf_filter")
    ap.add_argument("--nominal-timeout", type=float, default=0.1, metavar="S",
                    help="an older nominal is replaced by zero (default 0.1, like MoveIt Servo)")  # fmt: skip
    ap.add_argument("--state-timeout", type=float, default=0.1, metavar="S",
                    help="older joint states give a zero command and ERROR (default 0.1)")  # fmt: skip
    ap.add_argument("--status-rate", type=float, default=20.0, metavar="HZ", help="~/status rate (default 20)")
    ap.add_argument("--no-self-collision", dest="self_collision", action="store_false")
    ap.add_argument("--clearance", type=float, default=0.0, metavar="M", help="δ = h ln m + clearance (default 0)")
    ap.add_argument("--joint-states-topic", default="/joint_states")
    add_executor_option(ap)
    add_realtime_option(ap)
    return ap


def add_executor_option(ap: argparse.ArgumentParser) -> None:
    """--executor events|single (:func:`make_executor`)."""
    ap.add_argument("--executor", choices=("events", "single"), default="events",
                    help="rclpy executor: the C++ EventsExecutor (default) or SingleThreadedExecutor")  # fmt: skip


def make_executor(rclpy: Any, kind: str, context: Any) -> Any:
    """The C++ ``EventsExecutor`` of rclpy (``"events"``) or its ``SingleThreadedExecutor`` (``"single"``).

    The events one costs less: the stand-in at 500 Hz took 20 % of a core with it, 44 % with the other.
    """
    if kind == "events":
        from rclpy.experimental import EventsExecutor

        return EventsExecutor(context=context)
    return rclpy.executors.SingleThreadedExecutor(context=context)


def add_realtime_option(ap: argparse.ArgumentParser) -> None:
    """--realtime-priority: SCHED_FIFO for the process (ccbf_manip.ros.realtime)."""
    ap.add_argument(
        "--realtime-priority", type=int, default=0, metavar="P",
        help="run under SCHED_FIFO at priority P (1-99; as ros2_control's control thread); "
        "if not permitted: a warning, and the default scheduling (default 0: off)",
    )  # fmt: skip


def apply_realtime(priority: int) -> tuple[str, str]:
    """``(scheduling, problem)``: SCHED_FIFO at ``priority`` if permitted, else why not (ValueError passes)."""
    try:
        return set_realtime_priority(priority), ""
    except RealtimeUnavailableError as exc:
        return scheduling(), str(exc)


def wants_help(argv: Sequence[str]) -> bool:
    """``-h``/``--help`` among the arguments before ``--ros-args``."""
    head = list(argv)[: list(argv).index("--ros-args")] if "--ros-args" in argv else list(argv)
    return "-h" in head or "--help" in head


def _to_parameter(value: Any) -> Any:
    return os.pathsep.join(value) if isinstance(value, list) else value


def _list(value: str) -> list[str]:
    return [v for v in value.split(os.pathsep) if v]


class FilterNode:
    """The node: subscriptions, publishers and the watchdog around a :class:`SafetyLoop`.

    ``on_cycle(t_received, t_published, step)`` (perf_counter seconds), if set, is called after
    each command is published (the benchmark's hook).
    """

    def __init__(self, node: Any, loop: SafetyLoop, options: argparse.Namespace) -> None:
        from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
        from rclpy.qos import QoSProfile
        from sensor_msgs.msg import JointState, PointCloud2
        from std_msgs.msg import Float64MultiArray, MultiArrayDimension
        from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint
        from visualization_msgs.msg import MarkerArray

        self.node, self.loop, self.options = node, loop, options
        self._msgs = (
            DiagnosticArray,
            DiagnosticStatus,
            KeyValue,
            Float64MultiArray,
            JointTrajectory,
            JointTrajectoryPoint,
        )
        self.on_cycle: Callable[[float, float, LoopStep], None] | None = None
        self.scheduling = scheduling()  # the executor thread's policy (create() sets it with the reason)
        self.trajectory = options.command_type == "trajectory"
        self.dt = 1.0 / options.rate
        n = len(loop.joint_names)
        self._velocity_msg = Float64MultiArray()
        self._velocity_msg.layout.dim = [MultiArrayDimension(label="joints", size=n, stride=n)]
        self._frames = world_frames(loop.robot.model)
        self._status_period = 1.0 / options.status_rate if options.status_rate > 0 else math.inf
        self._last_status: tuple[float, Level | None, str | None, int] = (-math.inf, None, None, 0)
        self.counts = {"joint_states": 0, "commands": 0, "watchdog": 0, "publish_errors": 0}
        self._moving = False  # a command went out since the last zero of the watchdog
        latest = QoSProfile(depth=1)  # act on the newest joint state, never on a queue of old ones
        node.create_subscription(JointState, options.joint_states_topic, self._guard_state, latest)
        node.create_subscription(Float64MultiArray, "~/nominal", self._guard("nominal", self.on_nominal), 10)
        node.create_subscription(
            JointTrajectory, "~/nominal_trajectory", self._guard("nominal_trajectory", self.on_nominal_trajectory), 10
        )
        node.create_subscription(MarkerArray, "~/obstacles", self._guard("obstacles", self.on_obstacles), 10)
        node.create_subscription(PointCloud2, "~/points", self._guard("points", self.on_points), latest)
        command_type = JointTrajectory if self.trajectory else Float64MultiArray
        self.command_pub = node.create_publisher(command_type, "~/command", latest)
        self.status_pub = node.create_publisher(DiagnosticArray, "~/status", 10)
        node.create_timer(max(self.dt, 0.01), self.on_timer)  # a 500 Hz rate needs no 500 Hz watchdog
        self._clock = node.get_clock()

    def now(self) -> float:
        """The node's clock time (ROS time), in seconds."""
        return float(self._clock.now().nanoseconds) * 1e-9

    # ------------------------------------------------------------------ callbacks
    def _guard(self, topic: str, handler: Callable[[Any], None]) -> Callable[[Any], None]:
        """``handler`` that turns an unexpected exception into a dropped input (WARN), never a crash."""

        def callback(msg: Any) -> None:
            try:
                handler(msg)
            except Exception as exc:
                self.loop.drop(f"{topic} message dropped: {type(exc).__name__}: {exc}")

        return callback

    def _guard_state(self, msg: Any) -> None:
        try:
            self.on_joint_state(msg)
        except Exception as exc:  # SafetyLoop.step never raises; a malformed message still must not crash us
            self.loop.drop(f"joint state dropped: {type(exc).__name__}: {exc}")
            step = self.loop.hold("joint state could not be read: zero command", level=Level.ERROR)
            self.publish_command(step)
            self.publish_status(step)

    def on_joint_state(self, msg: Any) -> None:
        """Step the loop on a joint state, publish its command, then the status (rate-limited)."""
        t_received = time.perf_counter()
        step = self.loop.step(msg.position, msg.name, stamp=stamp_seconds(msg.header.stamp), now=self.now())
        self.publish_command(step)
        self._moving = True
        t_published = time.perf_counter()
        self.counts["joint_states"] += 1
        if self.on_cycle is not None:
            self.on_cycle(t_received, t_published, step)
        self.publish_status(step)

    def on_nominal(self, msg: Any) -> None:
        """Set the nominal velocity from a ``Float64MultiArray`` (nv values, model joint order)."""
        self.loop.set_nominal(msg.data, now=self.now())

    def on_nominal_trajectory(self, msg: Any) -> None:
        """Set the nominal from a ``JointTrajectory``'s first point velocities, by joint name."""
        if not msg.points:
            self.loop.drop("nominal trajectory dropped: no points")
            return
        velocities = msg.points[0].velocities
        if len(velocities) != len(msg.joint_names):
            self.loop.drop(
                f"nominal trajectory dropped: {len(velocities)} velocities for {len(msg.joint_names)} joint names"
            )
            return
        self.loop.set_nominal(velocities, list(msg.joint_names), stamp=stamp_seconds(msg.header.stamp), now=self.now())

    def on_obstacles(self, msg: Any) -> None:
        """Apply a ``MarkerArray``'s obstacle additions, moves and removals; unusable markers are dropped."""
        batch = marker_batch(msg.markers, known=self.loop.dynamic_obstacles, frames=self._frames)
        for problem in batch.problems:
            self.loop.drop(problem)
        if batch.obstacles or batch.remove:
            self.loop.update_obstacles(batch.obstacles, remove=batch.remove, stamp=batch.stamp, now=self.now())

    def on_points(self, msg: Any) -> None:
        """Replace the sensed obstacle by a ``PointCloud2``'s points (world frame, self-filtered)."""
        try:
            pts = cloud_points(msg, self._frames)
        except ValueError as exc:
            self.loop.drop(f"points dropped: {exc}")
            return
        self.loop.set_points(pts, stamp=stamp_seconds(msg.header.stamp))

    def on_timer(self) -> None:
        """Watchdog: when joint states stop, one zero command, then ERROR statuses."""
        step = self.loop.check(now=self.now())
        if step is None:
            return
        if self._moving:  # one zero command when the joint states stop (a velocity controller holds the last)
            self.publish_command(step)
            self.counts["watchdog"] += 1
            self._moving = False
        self.publish_status(step)

    # ------------------------------------------------------------------ output
    def publish_command(self, step: LoopStep) -> None:
        """Publish a step's command: a velocity array, or a one-point trajectory ``dt`` ahead."""
        if self.trajectory:
            _, _, _, _, JointTrajectory, JointTrajectoryPoint = self._msgs
            msg = JointTrajectory(joint_names=list(self.loop.joint_names))
            if np.isfinite(step.positions).all():  # else an empty trajectory: the controller holds
                sec, frac = divmod(self.dt, 1.0)
                point = JointTrajectoryPoint(
                    positions=array.array("d", step.target(self.dt)), velocities=array.array("d", step.velocity)
                )
                point.time_from_start.sec, point.time_from_start.nanosec = int(sec), int(frac * 1e9)
                msg.points = [point]
        else:
            msg = self._velocity_msg
            msg.data = array.array("d", step.velocity)
        try:
            self.command_pub.publish(msg)
        except Exception as exc:  # an rmw error (seen: RMW_FASTRTPS_PUBLICATION_MODE=ASYNCHRONOUS): never crash
            self.counts["publish_errors"] += 1
            self.node.get_logger().error(f"command not published: {exc}", throttle_duration_sec=1.0)
            return
        self.counts["commands"] += 1

    def publish_status(self, step: LoopStep, *, force: bool = False) -> None:
        """Publish a step's ``DiagnosticArray`` status: on a change, at ``status_rate``, or if ``force``."""
        s = step.status
        t = time.monotonic()
        last_t, last_level, last_filter, last_dropped = self._last_status
        changed = s.level != last_level or s.filter_status != last_filter or s.dropped != last_dropped
        if not (force or changed or t - last_t >= self._status_period):
            return
        self._last_status = (t, s.level, s.filter_status, s.dropped)
        DiagnosticArray, DiagnosticStatus, KeyValue, *_ = self._msgs
        values = {
            "filter_status": s.filter_status or "not run",
            "D": f"{s.D:.6g}",
            "closest_pair": s.closest,
            "closest_distance": f"{s.distance:.6g}",
            "step_latency_ms": f"{1e3 * s.latency:.4g}",
            "filter_time_ms": f"{1e3 * s.filter_time:.4g}",
            "nominal_age": f"{s.nominal_age:.4g}",
            "nominal_stale": str(s.nominal_stale).lower(),
            "state_age": f"{s.state_age:.4g}",
            "dropped": str(s.dropped),
            "obstacles": str(len(self.loop.scene)),
            "scheduling": self.scheduling,
            "velocity": " ".join(f"{v:.6g}" for v in step.velocity),
        }
        status = DiagnosticStatus(
            level=bytes([int(s.level)]),
            name=f"{self.node.get_name()}: CCBF safety filter",
            message=s.message or ("ok" if s.level == Level.OK else ""),
            hardware_id=self.loop.robot.name,
            values=[KeyValue(key=k, value=v) for k, v in values.items()],
        )
        msg = DiagnosticArray(status=[status])
        msg.header.stamp = self._clock.now().to_msg()
        try:
            self.status_pub.publish(msg)
        except Exception as exc:  # as for the command: log, never crash the loop
            self.node.get_logger().error(f"status not published: {exc}", throttle_duration_sec=1.0)

    def stop(self) -> None:
        """A last zero command (holding the last positions) and a last status."""
        step = self.loop.hold("node stopping: zero command")
        self.publish_command(step)
        self.publish_status(step, force=True)


def _declared(node: Any, args: argparse.Namespace) -> argparse.Namespace:
    """Declare every option as a ROS parameter (default: the command-line value) and read it back."""
    from rcl_interfaces.msg import ParameterDescriptor
    from rclpy.exceptions import ParameterException

    out = argparse.Namespace(**vars(args))
    for name, kind in PARAMETERS:
        descriptor = ParameterDescriptor(dynamic_typing=kind is float)  # rate:=200 as well as rate:=200.0
        try:
            value = node.declare_parameter(name, _to_parameter(getattr(args, name)), descriptor).value
            setattr(out, name, _list(value) if name in ("package_dirs", "lock") else kind(value))
        except (ParameterException, TypeError, ValueError) as exc:  # e.g. realtime_priority:=20.5
            raise ValueError(f"ROS parameter '{name}' must be of type {kind.__name__}: {exc}") from exc
    if out.command_type not in ("velocity", "trajectory"):
        raise ValueError(f"command_type must be 'velocity' or 'trajectory', got {out.command_type!r}")
    if out.executor not in ("events", "single"):
        raise ValueError(f"executor must be 'events' or 'single', got {out.executor!r}")
    if not (math.isfinite(out.rate) and out.rate > 0):
        raise ValueError(f"rate must be > 0 Hz, got {out.rate}")
    return out


def make_loop(options: argparse.Namespace, *, clock: Callable[[], float]) -> SafetyLoop:
    """Load the robot and the scene file, and build the loop (errors name the option)."""
    from ..robot import load_robot
    from ..scene import Scene

    robot = load_robot(
        options.robot, srdf=options.srdf or None, package_dirs=options.package_dirs, locked_joints=options.lock or None
    )
    scene = Scene.from_file(options.scene) if options.scene else None

    def controller(robot: Any, scene: Any) -> Any:
        return default_controller(robot, scene, self_collision=options.self_collision, clearance=options.clearance)

    return SafetyLoop(
        robot,
        scene,
        controller=controller,
        nominal_timeout=options.nominal_timeout,
        state_timeout=options.state_timeout,
        clock=clock,
    )


def create(argv: Sequence[str]) -> tuple[Any, Any, FilterNode]:
    """``(context, executor, FilterNode)`` from command-line arguments (rclpy initialised here)."""
    rclpy = require_rclpy()
    from rclpy.signals import SignalHandlerOptions
    from rclpy.utilities import remove_ros_args

    args = build_parser().parse_args(remove_ros_args(list(argv))[0:])
    # before rclpy.init: the middleware's threads, started there, inherit the policy
    sched, problem = apply_realtime(args.realtime_priority)
    context = rclpy.Context()
    rclpy.init(args=["ccbf-manip", *argv], context=context, signal_handler_options=SignalHandlerOptions.NO)
    node = rclpy.create_node(args.node_name, context=context)
    try:
        options = _declared(node, args)
        if options.realtime_priority != args.realtime_priority:  # a ROS parameter: this thread only
            sched, problem = apply_realtime(options.realtime_priority)
        if problem:
            node.get_logger().warning(f"{problem}; running {sched}")
            sched = f"{sched} ({problem})"
        clock = node.get_clock()
        loop = make_loop(options, clock=lambda: float(clock.now().nanoseconds) * 1e-9)
        adapter = FilterNode(node, loop, options)
        adapter.scheduling = sched
    except Exception:
        node.destroy_node()
        context.try_shutdown()
        raise
    executor = make_executor(rclpy, options.executor, context)
    executor.add_node(node)
    return context, executor, adapter


def spin(context: Any, executor: Any, adapter: FilterNode, *, until: Callable[[], bool]) -> None:
    """Spin until ``until()`` or the context shuts down, then stop the node cleanly."""
    try:
        while context.ok() and not until():
            executor.spin_once(timeout_sec=0.1)
        if context.ok():
            adapter.stop()
            time.sleep(0.1)  # no more callbacks (a joint state now would command again); let DDS deliver
    finally:
        executor.shutdown()
        adapter.node.destroy_node()
        context.try_shutdown()


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of ``ccbf-manip ros``."""
    argv = list(sys.argv[1:] if argv is None else argv)
    if wants_help(argv):  # help needs no ROS
        build_parser().print_help()
        return 0
    try:
        context, executor, adapter = create(argv)
    except ImportError as exc:
        print(f"ccbf-manip ros: {exc}", file=sys.stderr)
        return 1
    except (ValueError, FileNotFoundError, KeyError) as exc:
        print(f"ccbf-manip ros: error: {exc}", file=sys.stderr)
        return 2
    stop: list[int] = []

    def handler(signum: int, frame: Any) -> None:
        stop.append(signum)

    previous = {s: signal.signal(s, handler) for s in (signal.SIGINT, signal.SIGTERM)}
    loop = adapter.loop
    adapter.node.get_logger().info(
        f"{loop.robot.name}: {len(loop.joint_names)} joints {list(loop.joint_names)}, "
        f"{len(loop.scene)} fixed obstacles, command {adapter.options.command_type} on "
        f"{adapter.command_pub.topic_name}"
    )
    try:
        spin(context, executor, adapter, until=lambda: bool(stop))
    finally:
        for s, h in previous.items():
            signal.signal(s, h)
    print(f"ccbf-manip ros: stopped ({signal.Signals(stop[0]).name if stop else 'shutdown'})", file=sys.stderr)
    return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
