"""ccbf_manip.terms.invariance: pairs whose distance no joint can change are out of D."""

from __future__ import annotations

import numpy as np

import ccbf_manip as cm
from ccbf_manip.scene import Box, Scene, Sphere
from ccbf_manip.terms.invariance import INVARIANT_TOLERANCE

SPINNER = """<robot name="spinner">
 <link name="base"><collision><geometry><box size="0.2 0.2 0.05"/></geometry></collision></link>
 <link name="rotor"><collision><origin xyz="0 0 0.25"/><geometry><cylinder radius="0.05" length="0.3"/></geometry>
 </collision></link>
 <link name="arm"><collision><origin xyz="0.15 0 0"/><geometry><box size="0.3 0.04 0.04"/></geometry></collision></link>
 <joint name="spin" type="revolute"><parent link="base"/><child link="rotor"/><origin xyz="0 0 0.03"/>
  <axis xyz="0 0 1"/><limit lower="-3" upper="3" effort="1" velocity="1"/></joint>
 <joint name="lift" type="revolute"><parent link="rotor"/><child link="arm"/><origin xyz="0 0 0.45"/>
  <axis xyz="0 1 0"/><limit lower="-1.5" upper="1.5" effort="1" velocity="1"/></joint>
</robot>
"""


def _spinner(tmp_path):
    path = tmp_path / "spinner.urdf"
    path.write_text(SPINNER)
    return cm.load_robot(path)


def test_a_link_spinning_on_its_axis_is_excluded_and_reported(tmp_path):
    """A cylinder turning about its own axis keeps its distance to anything: not a term."""
    robot = _spinner(tmp_path)
    ball = Sphere("ball", 0.05, pose=np.array([0.3, 0.1, 0.25]))  # beside the rotor, within the arm's reach
    field = cm.DistanceField(robot, Scene([ball]))
    reasons = {e.label: e.reason for e in field.excluded_pairs}
    assert reasons == {"base_0 | ball": "fixed", "rotor_0 | ball": "invariant"}
    assert "arm_0 | ball" in field.labels and "rotor_0 | ball" not in field.labels
    # the reported distance is the true (constant) one
    e = next(e for e in field.excluded_pairs if e.label == "rotor_0 | ball")
    assert abs(e.distance - (np.hypot(0.3, 0.1) - 0.1)) < INVARIANT_TOLERANCE


def test_a_moved_obstacle_is_tested_again(get_robot):
    """Under the robot, panda's link1 keeps its distance to the table; moved beside link1 the
    table's distance to it varies: the pair becomes a term and the field follows (m, δ)."""
    robot = get_robot("panda")
    scene = Scene([Box("table", (1.5, 1.5, 0.1), pose=np.array([0.0, 0.0, -0.055]))])
    field = cm.DistanceField(robot, scene)
    assert "panda_link1_0 | table" in [e.label for e in field.excluded_pairs if e.reason == "invariant"]
    scene.set_pose("table", np.array([0.9, 0.0, 0.3]))  # its -x face 15 cm from the base axis
    ev = field.evaluate(robot.q0)
    assert "panda_link1_0 | table" in field.labels and np.isfinite(ev.D)
    assert field.m == len(ev.values) == len(field.labels)
    assert field.margin == field.h * np.log(field.m)


def test_an_obstacle_through_a_spinning_link_is_a_constant_overlap(tmp_path):
    """No command can clear it: the controller stops and says so, never ``ok`` with motion."""
    robot = _spinner(tmp_path)
    scene = Scene([Sphere("through", 0.03, pose=np.array([0.0, 0.0, 0.25]))])  # on the rotor's axis
    field = cm.DistanceField(robot, scene)
    assert [(e.label, e.reason) for e in field.constant_overlaps] == [("rotor_0 | through", "invariant")]
    ctl = cm.CCBFController(field)
    for _ in range(5):
        u, info = ctl.filter(robot.q0, np.full(robot.nv, 0.5))
        assert info.status == "constant_overlap" and not info.ok
        assert np.all(u == 0) and "rotor_0 | through" in info.message


def test_a_box_overlapping_the_shoulder_at_every_q_is_a_constant_overlap(get_robot):
    """The ur5's shoulder turns about z; a box through it overlaps at every q (not invariant)."""
    robot = get_robot("ur5")
    scene = Scene([Box("through", (0.08, 0.08, 0.08), pose=np.array([0.0, 0.0, 0.09]))])
    field = cm.DistanceField(robot, scene, self_collision=True)
    overl = {e.label: e.reason for e in field.constant_overlaps}
    assert "shoulder_link_0 | through" in overl
    ctl = cm.CCBFController(field)
    u, info = ctl.filter(robot.q0, np.zeros(robot.nv))
    assert info.status == "constant_overlap" and np.all(u == 0)


def test_moving_obstacles_are_not_tested(tmp_path):
    """A pose that makes a distance constant now may not later: moving obstacles keep every pair."""
    robot = _spinner(tmp_path)
    scene = Scene([Sphere("ball", 0.05, pose=np.array([0.3, 0.1, 0.25]))])
    scene.set_velocity("ball", (0.0, 0.0, 0.1))
    field = cm.DistanceField(robot, scene)
    assert "rotor_0 | ball" in field.labels
    assert [e.reason for e in field.excluded_pairs] == ["fixed"]
