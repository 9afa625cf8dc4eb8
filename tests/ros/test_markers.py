"""ccbf_manip.ros without ROS: marker → obstacle conversion (plain objects with the Marker fields),
and the package importing without rclpy with an error that names the [ros] extra."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path
from types import SimpleNamespace as NS

import numpy as np
import pinocchio as pin
import pytest

import ccbf_manip as cm
from ccbf_manip.ros.markers import CUBE, CYLINDER, DELETE, DELETEALL, SPHERE, marker_batch, stamp_seconds, world_frames

ROOT = Path(__file__).resolve().parents[2]


def marker(ns="m", mid=0, kind=SPHERE, action=0, p=(0.5, 0.0, 0.5), q=(0.0, 0.0, 0.0, 1.0), scale=(0.1, 0.1, 0.1),
           frame="", stamp=(0, 0)):  # fmt: skip
    return NS(
        ns=ns, id=mid, type=kind, action=action,
        header=NS(frame_id=frame, stamp=NS(sec=stamp[0], nanosec=stamp[1])),
        pose=NS(position=NS(x=p[0], y=p[1], z=p[2]), orientation=NS(x=q[0], y=q[1], z=q[2], w=q[3])),
        scale=NS(x=scale[0], y=scale[1], z=scale[2]), color=NS(r=1.0, g=0.0, b=0.0, a=0.5),
    )  # fmt: skip


FRAMES = {"": pin.SE3.Identity()}


def test_shapes_follow_rviz_conventions():
    s = 2**-0.5
    batch = marker_batch(
        [
            marker("a", 1, SPHERE, scale=(0.1, 0.2, 0.1)),  # an ellipsoid: its enclosing sphere
            marker("a", 2, CUBE, scale=(0.1, 0.2, 0.3), q=(0.0, 0.0, s, s)),
            marker("b", 1, CYLINDER, scale=(0.1, 0.06, 0.4)),
        ],
        known=[],
        frames=FRAMES,
    )
    assert not batch.problems and not batch.remove
    ball, box, cyl = batch.obstacles
    assert isinstance(ball, cm.Sphere) and ball.name == "a/1" and ball.radius == pytest.approx(0.1)
    assert isinstance(box, cm.Box) and box.size == pytest.approx((0.1, 0.2, 0.3))
    np.testing.assert_allclose(box.pose.rotation, pin.rpy.rpyToMatrix(0, 0, np.pi / 2), atol=1e-12)
    assert isinstance(cyl, cm.Cylinder) and (cyl.radius, cyl.length) == pytest.approx((0.05, 0.4))
    assert ball.color == (1.0, 0.0, 0.0, 0.5)


def test_order_delete_deleteall_by_namespace_and_unknown_deletes():
    known = ["a/1", "a/2", "b/1"]
    batch = marker_batch(
        [
            marker("c", 1),  # added, then deleted in the same array: nothing
            marker("c", 1, action=DELETE),
            marker("a", 0, action=DELETEALL),  # namespace a only
            marker("a", 3),  # after the DELETEALL: kept
            marker("z", 9, action=DELETE),  # not there: a no-op, as in RViz
        ],
        known=known,
        frames=FRAMES,
    )
    assert sorted(batch.remove) == ["a/1", "a/2"]
    assert [o.name for o in batch.obstacles] == ["a/3"]
    everything = marker_batch([marker("", 0, action=DELETEALL)], known=known, frames=FRAMES)
    assert sorted(everything.remove) == known


def test_unusable_markers_are_reported_not_raised(get_robot):
    frames = world_frames(get_robot("panda").model)
    bad = [
        marker("x", 1, kind=0),  # ARROW
        marker("x", 2, kind=10),  # MESH_RESOURCE
        marker("x", 3, scale=(0.0, 0.1, 0.1)),
        marker("x", 4, q=(0.0, 0.0, 0.0, 0.0)),
        marker("x", 5, p=(float("nan"), 0.0, 0.0)),
        marker("x", 6, frame="panda_hand"),  # moves with the robot: no tf here
        marker("x", 7, frame="camera_link"),
        marker("x", 8, action=7),
    ]
    batch = marker_batch(bad, known=[], frames=frames)
    assert not batch.obstacles
    text = "\n".join(batch.problems)
    assert len(batch.problems) == len(bad), text
    for piece in ("type 0 (ARROW)", "type 10 (MESH_RESOURCE)", "scale [0.0, 0.1, 0.1]", "quaternion of norm 0",
                  "non-finite pose", "frame 'panda_hand' is not fixed", "'camera_link'", "unknown action 7"):  # fmt: skip
        assert piece in text


def test_frames_fixed_to_the_world_are_applied(tmp_path):
    urdf = tmp_path / "arm.urdf"
    urdf.write_text(
        """<robot name="arm"><link name="world"/><link name="base"/><link name="l1"><collision><geometry>
        <box size="0.1 0.1 0.4"/></geometry></collision></link>
        <joint name="mount" type="fixed"><parent link="world"/><child link="base"/><origin xyz="1 0 0.5" rpy="0 0 1.5707963267948966"/></joint>
        <joint name="j1" type="revolute"><parent link="base"/><child link="l1"/><axis xyz="0 0 1"/>
        <limit lower="-2" upper="2" effort="1" velocity="2"/></joint></robot>"""
    )
    robot = cm.load_robot(urdf)
    frames = world_frames(robot.model)
    assert {"", "world", "base"} <= set(frames)
    batch = marker_batch([marker(p=(0.2, 0.0, 0.0), frame="base"), marker(mid=1, frame="/base")], known=[],
                         frames=frames)  # fmt: skip
    np.testing.assert_allclose(batch.obstacles[0].pose.translation, [1.0, 0.2, 0.5], atol=1e-12)
    np.testing.assert_allclose(batch.obstacles[1].pose.translation, [1.0, 0.5, 1.0], atol=1e-12)
    panda = world_frames(cm.load_robot("panda_collision").model)
    assert {"", "world", "universe", "panda_link0"} <= set(panda) and "panda_hand" not in panda
    np.testing.assert_allclose(panda["world"].homogeneous, np.eye(4))
    assert stamp_seconds(NS(sec=0, nanosec=0)) is None
    assert stamp_seconds(NS(sec=3, nanosec=500_000_000)) == pytest.approx(3.5)


BLOCK_ROS = "import sys; sys.modules['rclpy'] = None; sys.modules['sensor_msgs'] = None; "


def test_the_package_imports_without_rclpy_and_names_the_extra():
    code = BLOCK_ROS + (
        "import ccbf_manip.ros, ccbf_manip.ros.node, ccbf_manip.ros.sim, ccbf_manip.ros.bench, ccbf_manip.ros.markers\n"
        "from ccbf_manip.ros import RosUnavailableError, require_rclpy\n"
        "try:\n    require_rclpy()\nexcept RosUnavailableError as exc:\n    print('MESSAGE', exc)\n"
        "from ccbf_manip.cli import main\nsys.exit(main(['ros', 'panda']))"
    )
    out = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert out.returncode == 1, out.stderr
    assert "MESSAGE" in out.stdout and 'pip install "ccbf-manip[ros]"' in out.stdout
    assert "install the [ros] extra" in out.stderr
    for command in ("ros", "ros-sim", "ros-bench"):  # help needs no ROS
        code = BLOCK_ROS + f"from ccbf_manip.cli import main\nsys.exit(main([{command!r}, '--help']))"
        out = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, timeout=120)
        assert out.returncode == 0 and f"ccbf-manip {command}" in out.stdout, out.stderr
