"""MoveIt planning-scene and motion-request import (ccbf_manip.io.moveit)."""

from __future__ import annotations

import textwrap
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

import ccbf_manip as cm
from ccbf_manip.exceptions import SceneFormatError
from ccbf_manip.scene import Box, Cone, ConvexMesh, Cylinder, Sphere

MBM = Path(__file__).resolve().parents[3] / "shared" / "mbm"
if not MBM.is_dir():
    MBM = Path("/work/shared/mbm")


def write(tmp_path: Path, text: str, name: str = "scene.yaml") -> Path:
    p = tmp_path / name
    p.write_text(textwrap.dedent(text).lstrip("\n"))
    return p


def line_of(path: Path, needle: str) -> int:
    return next(i for i, line in enumerate(path.read_text().splitlines(), start=1) if needle in line)


def obj(kind: str, dims: str) -> str:
    return f"""
    world:
      collision_objects:
        - id: thing
          primitives:
            - type: {kind}
              dimensions: {dims}
          primitive_poses:
            - position: [0.1, 0.2, 0.3]
              orientation: [0, 0, 0, 1]
    """


@pytest.mark.parametrize(
    ("kind", "dims", "cls", "check"),
    [
        ("box", "[0.1, 0.2, 0.3]", Box, lambda o: np.allclose(o.size, (0.1, 0.2, 0.3))),
        ("sphere", "[0.05]", Sphere, lambda o: o.radius == 0.05),
        ("cylinder", "[0.14, 0.03]", Cylinder, lambda o: (o.length, o.radius) == (0.14, 0.03)),
        ("cone", "[0.2, 0.05]", Cone, lambda o: (o.length, o.radius) == (0.2, 0.05)),
        ("2", "[0.07]", Sphere, lambda o: o.radius == 0.07),  # shape_msgs number
    ],
)
def test_each_primitive(tmp_path, kind, dims, cls, check):
    scene = cm.load_moveit_scene(write(tmp_path, obj(kind, dims)))
    (o,) = scene.obstacles
    assert type(o) is cls and o.name == "thing" and check(o)
    assert np.allclose(o.pose.translation, (0.1, 0.2, 0.3))


def test_cone_geometry_is_the_moveit_convention():
    cone = Cone("c", radius=0.1, length=0.4)
    pts = cone.surface_points(16)
    assert np.isclose(pts[:, 2].max(), 0.2) and np.isclose(pts[:, 2].min(), -0.2)
    assert cone.geometry().radius == 0.1


def test_mesh_object(tmp_path):
    p = write(
        tmp_path,
        """
        world:
          collision_objects:
            - id: tet
              meshes:
                - vertices: [[0, 0, 0], [0.1, 0, 0], [0, 0.1, 0], {x: 0, y: 0, z: 0.1}]
                  triangles: [{vertex_indices: [0, 1, 2]}, [0, 1, 3], [0, 2, 3], [1, 2, 3]]
              mesh_poses:
                - position: {x: 1, y: 0, z: 0}
                  orientation: {x: 0, y: 0, z: 0, w: 1}
        """,
    )
    (o,) = cm.load_moveit_scene(p).obstacles
    assert isinstance(o, ConvexMesh) and len(o.vertices) == 4
    assert np.allclose(o.pose.translation, (1, 0, 0))


def test_pose_composition_is_object_pose_times_primitive_pose(tmp_path):
    """world = frame · pose · primitive_pose: the primitive offset is turned by the object's yaw."""
    p = write(
        tmp_path,
        """
        fixed_frame_transforms:
          - child_frame_id: shelf_frame
            transform: {translation: [0, 0, 1], rotation: [0, 0, 0, 1]}
        world:
          collision_objects:
            - id: a
              header: {frame_id: shelf_frame}
              pose: {position: [1, 0, 0], orientation: [0, 0, 0.7071067811865476, 0.7071067811865476]}
              primitives: [{type: box, dimensions: [0.1, 0.1, 0.1]}, {type: sphere, dimensions: [0.1]}]
              primitive_poses:
                - position: [0.5, 0, 0]
                - position: [0, 0, 0]
                  orientation: [0, 0, 0.7071067811865476, 0.7071067811865476]
        """,
    )
    scene = cm.load_moveit_scene(p)
    assert scene.names == ["a/0", "a/1"]
    # yaw 90° turns the primitive's +x offset into +y: (1, 0.5, 1), not (1.5, 0, 1)
    assert np.allclose(scene["a/0"].pose.translation, (1.0, 0.5, 1.0))
    yaw = pin.rpy.matrixToRpy(scene["a/1"].pose.rotation)[2]
    assert np.isclose(abs(yaw), np.pi)


def test_unknown_fields_are_ignored_and_dicts_load():
    data = {
        "name": "x",
        "robot_state": {"joint_state": {"name": [], "position": []}},
        "allowed_collision_matrix": {"entry_names": []},
        "world": {
            "collision_objects": [
                {"id": "s", "type": {"key": "", "db": ""}, "primitives": [{"type": "sphere", "dimensions": [0.1]}]}
            ],
            "something_new": 3,
        },
    }
    scene = cm.load_moveit_scene(data)
    assert scene.names == ["s"] and np.allclose(scene["s"].pose.translation, 0)


@pytest.mark.parametrize(
    ("text", "needle", "message"),
    [
        (obj("box", "[0.1, 0.2]"), "dimensions", "box dimensions must be a list of 3"),
        (obj("torus", "[0.1]"), "type: torus", "unknown primitive type 'torus'"),
        (obj("sphere", "[-1]"), "dimensions", "must be > 0"),
        (
            """
            world:
              collision_objects:
                - id: floor
                  planes: [{coef: [0, 0, 1, 0]}]
            """,
            "planes",
            "planes are not supported",
        ),
        (
            """
            world:
              collision_objects:
                - id: b
                  header: {frame_id: nowhere}
                  primitives: [{type: sphere, dimensions: [0.1]}]
            """,
            "header",
            "unknown frame 'nowhere'",
        ),
        (
            """
            world:
              collision_objects:
                - id: b
                  primitives: [{type: sphere, dimensions: [0.1]}]
                  primitive_poses:
                    - position: [0, 0, 0]
                      orientation: [0, 0, 0, 0]
            """,
            "orientation",
            "zero quaternion",
        ),
        (
            """
            robot_state:
              attached_collision_objects: [{link_name: hand}]
            world: {}
            """,
            "attached_collision_objects",
            "attached collision objects are not supported",
        ),
    ],
)
def test_errors_name_the_line_and_the_field(tmp_path, text, needle, message):
    p = write(tmp_path, text)
    with pytest.raises(SceneFormatError, match=message) as exc:
        cm.load_moveit_scene(p)
    assert exc.value.line == line_of(p, needle)
    assert f"{p}, line {exc.value.line}:" in str(exc.value)


def test_yaml_syntax_error_has_a_line(tmp_path):
    p = write(tmp_path, "world:\n  collision_objects: [\n    - id: a\n")
    with pytest.raises(SceneFormatError, match="invalid YAML") as exc:
        cm.load_moveit_scene(p)
    assert exc.value.line is not None


def test_missing_file():
    with pytest.raises(FileNotFoundError):
        cm.load_moveit_scene("/nonexistent/scene.yaml")


REQUEST = """
start_state:
  joint_state:
    name: [panda_joint7, panda_joint1, panda_joint2, panda_joint3, panda_joint4, panda_joint5, panda_joint6]
    position: [0.7, 0.1, 0.2, 0.3, -1.4, 0.5, 1.6]
goal_constraints:
  - joint_constraints:
      - joint_name: panda_joint2
        position: -0.5
      - joint_name: panda_joint1
        position: 1.0
group_name: panda_arm
"""


def test_request_joints_matched_by_name(tmp_path, get_robot):
    robot = get_robot("panda")
    req = cm.load_motion_request(write(tmp_path, REQUEST, "request.yaml"), robot)
    assert np.allclose(req.q_start, [0.1, 0.2, 0.3, -1.4, 0.5, 1.6, 0.7])
    # joints the goal does not name keep their start value
    assert np.allclose(req.q_goal, [1.0, -0.5, 0.3, -1.4, 0.5, 1.6, 0.7])
    assert req.goal_names == ["panda_joint2", "panda_joint1"] and req.group == "panda_arm"


def test_request_unknown_goal_joint_is_named_with_its_line(tmp_path, get_robot):
    text = REQUEST.replace("joint_name: panda_joint1", "joint_name: elbow_joint")
    p = write(tmp_path, text, "request.yaml")
    with pytest.raises(SceneFormatError, match="joints not in the model .*elbow_joint") as exc:
        cm.load_motion_request(p, get_robot("panda"))
    assert exc.value.line == line_of(p, "elbow_joint")


def test_request_out_of_limits_and_bad_lengths(tmp_path, get_robot):
    robot = get_robot("panda")
    p = write(tmp_path, REQUEST.replace("position: -0.5", "position: -2.5"), "r1.yaml")
    with pytest.raises(SceneFormatError, match="panda_joint2 = -2.5 is outside its limits"):
        cm.load_motion_request(p, robot)
    p = write(tmp_path, REQUEST.replace("[0.7, 0.1, 0.2, 0.3, -1.4, 0.5, 1.6]", "[0.7, 0.1]"), "r2.yaml")
    with pytest.raises(SceneFormatError, match="one per name") as exc:
        cm.load_motion_request(p, robot)
    assert exc.value.line == line_of(p, "position: [0.7, 0.1]")
    p = write(tmp_path, "start_state: {}\n", "r3.yaml")
    with pytest.raises(SceneFormatError, match="no goal_constraints"):
        cm.load_motion_request(p, robot)


@pytest.mark.skipif(not MBM.is_dir(), reason="MotionBenchMaker development split not available")
def test_mbm_files_load():
    """The shipped layout: fingers fixed in the URDF are named by the start state and skipped."""
    d = MBM / "panda"
    robot = cm.load_robot(d / "panda.urdf", srdf=d / "panda.srdf", package_dirs=[d])
    folder = d / "problems" / "bookshelf_small_panda"
    scene = cm.load_moveit_scene(folder / "scene0001.yaml")
    req = cm.load_motion_request(folder / "request0001.yaml", robot)
    assert {"Can1", "shelf_bottom"} <= set(scene.names)
    assert len(req.goal_names) == 7 and req.q_goal.shape == (7,)
    field = cm.DistanceField(robot, scene)
    assert field(req.q_start).min_distance > 0 and field(req.q_goal).min_distance > 0
