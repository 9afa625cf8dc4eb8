"""``sensor_msgs/PointCloud2`` → (N, 3) world points for :meth:`SafetyLoop.set_points` (no rclpy needed).

The x, y, z fields (FLOAT32 or FLOAT64, any offsets, either byte order, any extra fields) are read
with one NumPy view of the data; NaN points (a depth camera's no-returns) are dropped later by
:class:`~ccbf_manip.scene.PointCloud`. The message's ``header.frame_id`` must be a frame fixed to
the robot's world (``ccbf_manip.ros.markers.world_frames``): the points are placed with it.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import pinocchio as pin

__all__ = ["cloud_points"]

#: sensor_msgs/PointField datatypes this reader takes: FLOAT32, FLOAT64
_TYPES = {7: "f4", 8: "f8"}


def cloud_points(msg: Any, frames: dict[str, pin.SE3]) -> np.ndarray:
    """World points (N, 3) of a PointCloud2; ``ValueError`` naming the problem when it cannot be read."""
    frame = str(msg.header.frame_id)
    if frame not in frames:
        raise ValueError(f"points in frame '{frame}', not a frame fixed to the world (known: {sorted(frames)[:8]})")
    fields = {f.name: f for f in msg.fields}
    missing = [a for a in "xyz" if a not in fields]
    if missing:
        raise ValueError(f"PointCloud2 without field(s) {missing}")
    n = int(msg.width) * int(msg.height)
    step = int(msg.point_step)
    data = np.frombuffer(bytes(msg.data), dtype=np.uint8)
    if n == 0:
        return np.zeros((0, 3))
    if step <= 0 or data.size < n * step:
        raise ValueError(f"PointCloud2 data holds {data.size} bytes, {n} points of {step} bytes need {n * step}")
    order = ">" if msg.is_bigendian else "<"
    rows = data[: n * step].reshape(n, step)
    out = np.empty((n, 3))
    for k, axis in enumerate("xyz"):
        f = fields[axis]
        kind = _TYPES.get(int(f.datatype))
        if kind is None:
            raise ValueError(
                f"PointCloud2 field '{axis}' has datatype {int(f.datatype)}; FLOAT32 (7) or FLOAT64 (8) only"
            )
        size = int(kind[1])
        off = int(f.offset)
        out[:, k] = np.ascontiguousarray(rows[:, off : off + size]).view(order + kind).ravel()
    M = frames[frame]
    return out @ np.asarray(M.rotation).T + np.asarray(M.translation)
