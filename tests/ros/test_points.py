"""PointCloud2 → world points (real sensor_msgs messages, no spinning) and SafetyLoop.set_points."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

import ccbf_manip as cm
from ccbf_manip.loop import Level, SafetyLoop
from ccbf_manip.ros.markers import world_frames

pytest.importorskip("sensor_msgs.msg")
from sensor_msgs.msg import PointCloud2, PointField

from ccbf_manip.ros.points import cloud_points


def _cloud2(points, *, frame="world", dtype="<f4", extra=True):
    """A real PointCloud2 of (N, 3) points: x, y, z (and an rgb field in the middle)."""
    pts = np.asarray(points, dtype=float)
    kind = 7 if dtype[1:] == "f4" else 8
    size = 4 if kind == 7 else 8
    names = ["x", "y", "rgb", "z"] if extra else ["x", "y", "z"]
    fields, cols, off = [], [], 0
    for name in names:
        fields.append(PointField(name=name, offset=off, datatype=7 if name == "rgb" else kind, count=1))
        cols.append((name, dtype[0] + ("f4" if name == "rgb" else dtype[1:])))
        off += 4 if name == "rgb" else size
    arr = np.zeros(pts.shape[0], dtype=cols)
    for k, a in enumerate("xyz"):
        arr[a] = pts[:, k]
    msg = PointCloud2(height=1, width=pts.shape[0], fields=fields, is_bigendian=dtype[0] == ">",
                      point_step=arr.dtype.itemsize, row_step=arr.nbytes, is_dense=False)  # fmt: skip
    msg.data = arr.tobytes()
    msg.header.frame_id = frame
    return msg


@pytest.mark.parametrize("dtype", ["<f4", "<f8", ">f4"])
def test_xyz_are_read_in_any_layout(dtype):
    pts = np.random.default_rng(0).uniform(-1, 1, (50, 3))
    frames = world_frames(cm.load_robot("panda").model)
    out = cloud_points(_cloud2(pts, dtype=dtype), frames)
    np.testing.assert_allclose(out, pts, atol=1e-6 if dtype.endswith("f4") else 0)


def test_frames_and_bad_messages_are_named():
    frames = {"world": pin.SE3.Identity(), "table": pin.SE3(np.eye(3), np.array([1.0, 0.0, 0.0]))}
    pts = np.array([[0.0, 0.0, 0.0], [0.1, 0.2, 0.3]])
    np.testing.assert_allclose(cloud_points(_cloud2(pts, frame="table"), frames), pts + [1.0, 0.0, 0.0], atol=1e-6)
    with pytest.raises(ValueError, match="frame 'camera_link'"):
        cloud_points(_cloud2(pts, frame="camera_link"), frames)
    msg = _cloud2(pts, extra=False)
    msg.fields = msg.fields[:2]
    with pytest.raises(ValueError, match=r"field\(s\) \['z'\]"):
        cloud_points(msg, frames)
    msg = _cloud2(pts)
    msg.width = 10
    with pytest.raises(ValueError, match="need"):
        cloud_points(msg, frames)


def test_loop_set_points_adds_then_replaces_and_self_filters(get_robot):
    panda = get_robot("panda")
    loop = SafetyLoop(panda, cm.Scene())
    q = panda.q0
    loop.set_nominal(np.zeros(panda.nv), now=0.0)
    loop.step(q, now=0.0)
    data = panda.model.createData()
    pin.framesForwardKinematics(panda.model, data, q)
    hand = np.asarray(data.oMf[panda.model.getFrameId("panda_hand")].translation)
    wall = np.stack(np.meshgrid(np.linspace(-0.3, 0.3, 30), np.linspace(-0.3, 0.3, 30)), -1).reshape(-1, 2)
    wall = np.column_stack((np.full(len(wall), hand[0] + 0.12), wall + hand[1:]))  # a wall just ahead of the hand
    on_robot = hand + np.random.default_rng(1).normal(0.0, 0.01, (50, 3))
    assert loop.set_points(np.vstack([wall, on_robot]), stamp=0.0)
    cloud = loop.scene["points"]
    assert cloud.points.shape[0] == wall.shape[0]  # the hand's own points are gone
    controller = loop.controller
    assert loop.set_points(wall[::2], stamp=0.1)
    assert loop.controller is controller and cloud.revision == 2  # replaced, not rebuilt
    step = loop.step(q, now=0.1)
    assert step.status.level == Level.OK and step.status.closest.endswith("| points")
    assert not loop.set_points([[0.0, 1.0]]) and loop.dropped == 1  # a bad frame is dropped, never raised
