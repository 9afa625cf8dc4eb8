"""ccbf_manip.grippers: gripper joints locked by default; mimic groups lock whole or raise."""

from __future__ import annotations

import numpy as np
import pytest

import ccbf_manip as cm
from ccbf_manip.grippers import gripper_joints, mimic_groups
from ccbf_manip.registry import erd_share_dir
from ccbf_manip.urdf_check import RobotLoadError

SHARE = erd_share_dir()
PANDA = SHARE / "example-robot-data/robots/panda_description/urdf/panda.urdf"


def test_panda_fingers_are_found_and_locked_by_default():
    free = cm.load_robot(PANDA, package_dirs=SHARE, grippers="free")
    assert mimic_groups(free.model) == {"panda_finger_joint1": ["panda_finger_joint2"]}
    assert gripper_joints(free.model) == ["panda_finger_joint1", "panda_finger_joint2"]
    robot = cm.load_robot(PANDA, package_dirs=SHARE)
    assert robot.nv == 7 and robot.locked_joints == ("panda_finger_joint1", "panda_finger_joint2")
    # the default controller builds: the finger's 0.2 m/s no longer caps the velocity box
    field = cm.DistanceField(robot, None, self_collision=False)
    assert cm.CCBFController(field).radius > 0.5


def test_free_fingers_build_with_the_default_beta():
    """With the fingers free the box radius is the finger's 0.2 m/s: the default β fits under it."""
    robot = cm.load_robot(PANDA, package_dirs=SHARE, grippers="free")
    ctl = cm.CCBFController(cm.DistanceField(robot, None))
    assert ctl.radius == pytest.approx(0.2) and ctl.beta(0.0) < ctl.radius
    with pytest.raises(ValueError, match=r"beta\(0\) = 0.5 must be < r.*LinearBeta\(0.1"):
        cm.CCBFController(cm.DistanceField(robot, None), beta=cm.LinearBeta())  # explicit: still refused


def test_locking_the_driving_finger_locks_its_mimic():
    robot = cm.load_robot(PANDA, package_dirs=SHARE, grippers="free", locked_joints={"panda_finger_joint1": 0.03})
    assert robot.nv == 7 and "panda_finger_joint2" in robot.locked_joints and not robot.mimic_joints
    field = cm.DistanceField(robot, None, self_collision=True)
    assert np.isfinite(field.evaluate(robot.q0).D)


def test_locking_only_the_mimic_finger_is_refused_with_the_fix():
    with pytest.raises(
        RobotLoadError, match=r"'panda_finger_joint2' mimics 'panda_finger_joint1'.*panda_finger_joint1"
    ):
        cm.load_robot(PANDA, package_dirs=SHARE, grippers="free", locked_joints=["panda_finger_joint2"])


def test_a_multi_joint_hand_is_locked_from_its_roots_and_a_lone_hand_is_not():
    tiago = cm.load_robot(SHARE / "example-robot-data/robots/tiago_description/robots/tiago.urdf", package_dirs=SHARE)
    assert not any(n.startswith("hand_") for n in tiago.joint_names)
    assert "arm_7_joint" in tiago.joint_names and "wheel_left_joint" in tiago.joint_names
    hand = SHARE / "example-robot-data/robots/allegro_hand_description/urdf/allegro_left_hand.urdf"
    assert cm.load_robot(hand, package_dirs=SHARE).nv == 16  # only a hand: nothing locked


def _chain_urdf(tmp_path, *, mimic_parent: str) -> str:
    """A 4-joint serial arm whose joint ``j3b`` mimics ``j3``; ``j4`` hangs below ``mimic_parent``."""
    links = "".join(
        f'<link name="{n}"><collision><geometry><box size="0.05 0.05 0.2"/></geometry></collision></link>'
        for n in ("base", "l1", "l2", "l3", "l3b", "l4")
    )

    def joint(name: str, parent: str, child: str, extra: str = "") -> str:
        return (
            f'<joint name="{name}" type="revolute"><parent link="{parent}"/><child link="{child}"/>'
            f'<origin xyz="0 0 0.2"/><axis xyz="0 1 0"/>'
            f'<limit lower="-2" upper="2" effort="10" velocity="1"/>{extra}</joint>'
        )

    joints = (
        joint("j1", "base", "l1")
        + joint("j2", "l1", "l2")
        + joint("j3", "l2", "l3")
        + joint("j3b", "l3", "l3b", '<mimic joint="j3" multiplier="-1" offset="0"/>')
        + joint("j4", mimic_parent, "l4")
    )
    path = tmp_path / "chain.urdf"
    path.write_text(f'<robot name="chain">{links}{joints}</robot>')
    return str(path)


def test_a_coupled_wrist_mimic_is_not_a_gripper(tmp_path):
    """A mimic pair with an arm joint below it (ABB IRB 5400's joint5/joint5b) stays free."""
    robot = cm.load_robot(_chain_urdf(tmp_path, mimic_parent="l3b"))
    assert mimic_groups(robot.model) == {"j3": ["j3b"]}
    assert gripper_joints(robot.model) == [] and tuple(robot.locked_joints) == ()
    assert robot.nv == 4  # j1, j2, j3 (driving j3b), j4


def test_a_mimic_pair_at_the_leaves_is_a_gripper(tmp_path):
    """The same pair with nothing below it (j4 hangs from l2) is a gripper, locked as a whole."""
    urdf = _chain_urdf(tmp_path, mimic_parent="l2")
    assert gripper_joints(cm.load_robot(urdf, grippers="free").model) == ["j3", "j3b"]
    robot = cm.load_robot(urdf)
    assert robot.locked_joints == ("j3", "j3b") and robot.nv == 3


def test_bad_grippers_value_is_named():
    with pytest.raises(ValueError, match="grippers must be 'locked' or 'free'"):
        cm.load_robot(PANDA, package_dirs=SHARE, grippers="open")
