"""ccbf_manip.posture: q0 inside the limits and clear of self-contact."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

import ccbf_manip as cm
from ccbf_manip.posture import CLEARANCE, LIMIT_MARGIN_MAX, clear_of_self_contact, neutral_in_limits
from ccbf_manip.robot import SelfCollisionWarning

_LINK = (
    '<link name="{n}"><collision><geometry><box size="0.04 0.04 {L}"/></geometry>'
    '<origin xyz="0 0 {h}"/></collision></link>'
)


def _folded_arm(tmp_path, *, fold: float) -> tuple[str, str]:
    """A 3-link arm whose neutral posture folds link l3 back along l1 (``fold`` rad at j2, j3)."""
    links = _LINK.format(n="base", L=0.02, h=0.0) + "".join(
        _LINK.format(n=n, L=0.3, h=0.15) for n in ("l1", "l2", "l3")
    )

    def joint(name, parent, child, z, rpy):
        return (f'<joint name="{name}" type="revolute"><parent link="{parent}"/><child link="{child}"/>'
                f'<origin xyz="0 0 {z}" rpy="{rpy}"/><axis xyz="0 1 0"/>'
                '<limit lower="-1.5" upper="1.5" effort="1" velocity="1"/></joint>')  # fmt: skip

    joints = (joint("j1", "base", "l1", 0.01, "0 0 0") + joint("j2", "l1", "l2", 0.3, f"0 {fold} 0")
              + joint("j3", "l2", "l3", 0.3, f"0 {fold} 0"))  # fmt: skip
    urdf = tmp_path / "folded.urdf"
    urdf.write_text(f'<robot name="folded">{links}{joints}</robot>')
    srdf = tmp_path / "folded.srdf"
    srdf.write_text('<robot name="folded"><disable_collisions link1="base" link2="l2" reason="Never"/></robot>')
    return str(urdf), str(srdf)


def _min_self_distance(robot: cm.Robot, q: np.ndarray) -> float:
    f = cm.DistanceField(robot, cm.Scene([]), self_collision=True, joint_limits=False, self_pair_scale=False)
    return float(f.evaluate(q).values.min())


def test_neutral_is_moved_inside_the_limits():
    model = pin.buildSampleModelManipulator()
    model.lowerPositionLimit[:] = 0.0  # neutral (0) sits on every lower limit
    q = neutral_in_limits(model)
    span = model.upperPositionLimit - model.lowerPositionLimit
    assert np.all(q >= np.minimum(0.1 * span, LIMIT_MARGIN_MAX) - 1e-12)


def test_a_folded_neutral_is_moved_clear_of_self_contact(tmp_path):
    urdf, srdf = _folded_arm(tmp_path, fold=2.0)  # l3 folded back towards l1 and the base: ~13 mm
    plain = cm.load_robot(urdf)  # no SRDF: q0 stays neutral
    assert np.allclose(plain.q0, 0.0)
    robot = cm.load_robot(urdf, srdf=srdf)
    assert 0.0 < _min_self_distance(robot, pin.neutral(robot.model)) < CLEARANCE
    assert not np.allclose(robot.q0, 0.0)
    assert _min_self_distance(robot, robot.q0) >= CLEARANCE - 1e-9
    lo, hi = robot.model.lowerPositionLimit, robot.model.upperPositionLimit
    assert np.all(robot.q0 > lo) and np.all(robot.q0 < hi)
    field = cm.DistanceField(robot, cm.Scene([]), self_collision=True)
    assert field.evaluate(robot.q0).D > 0
    # deterministic
    assert np.array_equal(cm.load_robot(urdf, srdf=srdf).q0, robot.q0)


def test_a_clear_neutral_is_kept(tmp_path):
    urdf, srdf = _folded_arm(tmp_path, fold=0.5)
    robot = cm.load_robot(urdf, srdf=srdf)
    assert _min_self_distance(robot, pin.neutral(robot.model)) >= CLEARANCE
    assert np.array_equal(robot.q0, neutral_in_limits(robot.model))
    assert clear_of_self_contact(robot.model, robot.collision_model, [], robot.q0) is robot.q0


def test_a_neutral_in_collision_is_left_for_the_warning(tmp_path):
    """A pair colliding at neutral is an SRDF gap: q0 stays neutral and load_robot warns."""
    urdf, srdf = _folded_arm(tmp_path, fold=2.9)  # l3 folded into l1
    with pytest.warns(SelfCollisionWarning, match="l1–l3"):
        robot = cm.load_robot(urdf, srdf=srdf)
    assert _min_self_distance(robot, robot.q0) < 0
    assert np.array_equal(robot.q0, neutral_in_limits(robot.model))
