"""Real-time scheduling of a control process: ``SCHED_FIFO`` at a priority (Linux).

What ros2_control's controller manager and MoveIt Servo do for their control threads
(``thread_priority``). On a loaded machine a ``SCHED_OTHER`` node waits for a core behind the
other processes' time slices: ``ccbf-manip ros-bench`` on this 2-core machine (README, "ROS 2")
dropped joint states at 500 Hz under ``SCHED_OTHER`` and none under ``SCHED_FIFO``.

A thread started after the call inherits the policy, so call it before ``rclpy.init`` to cover
the middleware's threads too.
"""

from __future__ import annotations

import os
import sys

__all__ = ["RealtimeUnavailableError", "scheduling", "set_realtime_priority"]

#: the fix named when the system refuses
_HOW = (
    "allow it with `ulimit -r {p}` (an `rtprio {p}` line in /etc/security/limits.conf, or "
    "`LimitRTPRIO={p}` in a systemd unit), or run with CAP_SYS_NICE"
)


class RealtimeUnavailableError(PermissionError):
    """The system refused ``SCHED_FIFO`` (no permission, or not Linux); the message names the fix."""


def _bounds() -> tuple[int, int]:
    return os.sched_get_priority_min(os.SCHED_FIFO), os.sched_get_priority_max(os.SCHED_FIFO)


def set_realtime_priority(priority: int) -> str:
    """Run the calling thread (and the threads it starts afterwards) under ``SCHED_FIFO``.

    Args:
        priority: 1–99 on Linux; 0 leaves the scheduling as it is.

    Returns:
        :func:`scheduling` after the call, e.g. ``"SCHED_FIFO 80"``.

    Raises:
        ValueError: ``priority`` outside 0 and the system's ``SCHED_FIFO`` range.
        RealtimeUnavailableError: Not permitted (the message says how to allow it), or no
            ``SCHED_FIFO`` on this platform.
    """
    try:
        integral = not isinstance(priority, bool) and int(priority) == priority
    except (TypeError, ValueError, OverflowError):  # None, NaN, inf
        integral = False
    if not integral:
        raise ValueError(f"realtime priority must be an integer, got {priority!r}")
    priority = int(priority)
    if priority == 0:
        return scheduling()
    if not hasattr(os, "sched_setscheduler"):
        raise RealtimeUnavailableError(f"SCHED_FIFO is not available on {sys.platform} (Linux only)")
    lo, hi = _bounds()
    if not lo <= priority <= hi:
        raise ValueError(f"realtime priority must be 0 (off) or {lo}–{hi} (SCHED_FIFO), got {priority}")
    try:
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(priority))
    except PermissionError as exc:
        raise RealtimeUnavailableError(
            f"SCHED_FIFO priority {priority} not permitted ({exc.strerror}): " + _HOW.format(p=priority)
        ) from exc
    return scheduling()


def scheduling() -> str:
    """The calling thread's policy and priority: ``"SCHED_FIFO 80"``, ``"SCHED_OTHER"``, ..."""
    if not hasattr(os, "sched_getscheduler"):
        return "default"
    policy = os.sched_getscheduler(0)
    kinds = ("SCHED_OTHER", "SCHED_FIFO", "SCHED_RR", "SCHED_BATCH", "SCHED_IDLE")
    names = {getattr(os, n): n for n in kinds if hasattr(os, n)}
    name = names.get(policy, f"policy {policy}")
    if policy in (os.SCHED_FIFO, os.SCHED_RR):
        return f"{name} {os.sched_getparam(0).sched_priority}"
    return name
