"""ROS 2 adapters over :class:`ccbf_manip.loop.SafetyLoop`: the filter node, a stand-in robot, a benchmark.

* :mod:`.node` -- ``ccbf-manip ros ROBOT``: ``/joint_states`` and a nominal in, a safe command
  and a ``diagnostic_msgs/DiagnosticArray`` status out (topics in the README's "ROS 2" section).
* :mod:`.markers` -- ``visualization_msgs/Marker`` → obstacles (SPHERE, CUBE, CYLINDER).
* :mod:`.sim` -- ``ccbf-manip ros-sim ROBOT``: integrates the command, publishes ``/joint_states``.
* :mod:`.bench` -- ``ccbf-manip ros-bench``: joint state → command latency at 500 Hz.

rclpy and the message packages come from the ``[ros]`` extra (``pip install "ccbf-manip[ros]"``);
this package imports without them, and :func:`require_rclpy` names the extra when they are missing.
"""

from __future__ import annotations

from typing import Any

__all__ = ["RosUnavailableError", "require_rclpy"]

_EXTRA = 'pip install "ccbf-manip[ros]"'


class RosUnavailableError(ImportError):
    """rclpy or a ROS message package is not installed (the ``[ros]`` extra)."""


def require_rclpy() -> Any:
    """Import and return ``rclpy``, checking the message packages too.

    Raises:
        RosUnavailableError: Naming the missing module and the ``[ros]`` extra that provides it.
    """
    try:
        import diagnostic_msgs.msg  # noqa: F401
        import rclpy
        import sensor_msgs.msg  # noqa: F401
        import std_msgs.msg  # noqa: F401
        import trajectory_msgs.msg  # noqa: F401
        import visualization_msgs.msg  # noqa: F401
    except ImportError as exc:
        raise RosUnavailableError(
            f"ccbf_manip.ros needs ROS 2's rclpy and message packages ({exc}); install the [ros] extra: {_EXTRA}"
        ) from exc
    return rclpy
