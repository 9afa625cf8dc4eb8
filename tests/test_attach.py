"""Attached objects (ccbf_manip.attach): the held box is robot geometry on the hand's joint."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
from contract.test_terms import check_contract

from ccbf_manip import DistanceField, load_robot
from ccbf_manip.attach import default_touch_links
from ccbf_manip.scene import Box, Scene, Sphere
from ccbf_manip.terms import CollisionPairs, KinematicState


@pytest.fixture()
def panda():
    return load_robot("panda")  # attach mutates the robot: a fresh one per test


def _box():
    return Box("box", size=(0.06, 0.06, 0.2), color=(0.2, 0.4, 0.9, 1.0))


def test_default_touch_links_are_the_hand_subtree(panda):
    touch = default_touch_links(panda, "panda_hand_tcp")
    assert touch == {"panda_hand", "panda_leftfinger", "panda_rightfinger", "panda_link7"}
    free = load_robot("panda", locked_joints=[], grippers="free")  # fingers on their own joints
    assert {"panda_leftfinger", "panda_rightfinger", "panda_hand"} <= default_touch_links(free, "panda_hand")
    assert "panda_link6" not in default_touch_links(free, "panda_hand")


def test_attached_box_pairs_with_obstacles_and_other_links(panda):
    scene = Scene([Sphere("ball", 0.05, pose=[0.6, 0.0, 0.4])])
    rec = panda.attach(_box(), "panda_hand_tcp", pose=[0, 0, 0.1])
    assert panda.attached["box"] is rec
    term = CollisionPairs(panda, scene, self_collision=True)
    labels = term.labels
    assert "box | ball" in labels
    partners = {lab.split(" | ")[0] for lab in labels if lab.endswith("| box")}
    assert "panda_link0_0" in partners and "panda_link4_0" in partners
    assert not any("hand" in p or "finger" in p or "link7" in p for p in partners)
    # its placement follows the TCP frame
    data = panda.model.createData()
    q = panda.random_configuration(np.random.default_rng(1))
    state = KinematicState.compute(panda.model, data, q)
    term.evaluate(state)
    gid = term.geometry_model.getGeometryId("box")
    pin.framesForwardKinematics(panda.model, data, q)
    tcp = data.oMf[panda.model.getFrameId("panda_hand_tcp")]
    expected = tcp * pin.SE3(np.eye(3), np.array([0, 0, 0.1]))
    np.testing.assert_allclose(term.geometry_data.oMg[gid].homogeneous, expected.homogeneous, atol=1e-12)


def test_explicit_touch_links_and_errors(panda):
    panda.attach(_box(), "panda_hand_tcp", pose=[0, 0, 0.1], touch_links=["panda_hand"])
    pairs = panda.self_collision_pairs()
    gos = panda.collision_model.geometryObjects
    partners = {panda.geometry_link(i) for i, j in pairs if gos[j].name == "box"}
    assert "panda_leftfinger" not in partners  # same joint as the box: constant, never a pair
    assert "panda_link6" in partners
    with pytest.raises(ValueError, match="already has a geometry named 'box'"):
        panda.attach(_box(), "panda_hand")
    with pytest.raises(ValueError, match="no frame 'gripper'"):
        panda.attach(Box("b2", size=(0.1, 0.1, 0.1)), "gripper")
    with pytest.raises(ValueError, match="touch_links names unknown link"):
        panda.attach(Box("b3", size=(0.1, 0.1, 0.1)), "panda_hand", touch_links=["finger"])
    with pytest.raises(KeyError, match="attached: \\['box'\\]"):
        panda.detach("crate")


def test_field_picks_up_attach_and_detach(panda):
    scene = Scene([Box("wall", size=(0.1, 1.0, 1.0), pose=[0.7, 0.0, 0.5])])
    field = DistanceField(panda, scene, self_collision=True)
    m0, labels0 = field.m, list(field.labels)
    q = panda.random_configuration(np.random.default_rng(3))
    panda.attach(Box("box", size=(0.06, 0.06, 0.2)), "panda_hand_tcp", pose=[0, 0, 0.1])
    ev = field(q)  # no new field needed: the collision term rebuilds on the robot's geometry version
    assert field.m > m0 and any("box" in lab for lab in field.labels)
    assert np.isfinite(ev.D)
    obstacle = panda.detach("box", q=q)
    field(q)
    assert field.m == m0 and field.labels == labels0
    # pose=None keeps the object where it is: attach and detach at the same q round-trips
    panda.attach(obstacle, "panda_hand_tcp", q=q)
    back = panda.detach("box", q=q)
    np.testing.assert_allclose(back.pose.homogeneous, obstacle.pose.homogeneous, atol=1e-12)


def test_attached_box_rows_match_finite_differences(panda):
    scene = Scene([Sphere("ball", 0.08, pose=[0.45, 0.25, 0.45]), Box("crate", (0.2, 0.3, 0.2), pose=[0.5, -0.3, 0.3])])
    panda.attach(Box("box", size=(0.08, 0.05, 0.25), rounding=0.01), "panda_hand_tcp", pose=[0.0, 0.0, 0.12])
    term = CollisionPairs(panda, scene, self_collision=True, tolerance=1e-10)
    q = np.array([0.3, -0.2, 0.1, -1.9, 0.2, 1.7, 0.5])
    check_contract(term, panda.model, q, atol=2e-6)


def test_culled_evaluation_keeps_the_attached_pairs_exact(panda):
    scene = Scene([Box(f"b{k}", (0.1, 0.1, 0.1), pose=[0.5, -0.6 + 0.12 * k, 0.2 + 0.05 * k]) for k in range(10)])
    panda.attach(Box("box", size=(0.06, 0.06, 0.2)), "panda_hand_tcp", pose=[0, 0, 0.1])
    culled = DistanceField(panda, scene, self_collision=True)
    culled.pairs.cull_min_pairs = 0  # cull on this small set too
    full = DistanceField(panda, scene, self_collision=True, culling=False)
    rng = np.random.default_rng(0)
    for _ in range(20):
        q = panda.random_configuration(rng)
        a, b = culled.evaluate(q, full_jacobian=False), full.evaluate(q, full_jacobian=False)
        assert a.D == pytest.approx(b.D, abs=1e-9)


def test_viewer_draws_the_attached_object_with_the_hand(panda):
    from ccbf_manip.viewer import Viewer

    panda.attach(_box(), "panda_hand_tcp", pose=[0, 0, 0.1])
    v = Viewer(panda, Scene(), server=False)
    from meshcat.servers.tree import find_node

    node = find_node(v.window.tree, ["meshcat", "ccbf", "robot", "visuals", "box"])
    assert node.object is not None


def test_scenario_file_attach_section(tmp_path):
    from ccbf_manip.exceptions import ScenarioFormatError
    from ccbf_manip.io.scenario_file import load_scenario

    q = [0.0, -0.3, 0.0, -2.2, 0.0, 2.0, 0.785]
    text = f"""
[robot]
name = "panda"
[start]
q = {q}
[goal]
q = {[0.5, *q[1:]]}
[[obstacle]]
name = "wall"
type = "box"
size = [0.1, 1.0, 1.0]
position = [0.9, 0.0, 0.5]
[[obstacle]]
name = "box"
type = "box"
size = [0.05, 0.05, 0.15]
position = [0.3, 0.0, 0.4]
[[attach]]
obstacle = "box"
frame = "panda_hand_tcp"
pose = [0.0, 0.0, 0.06]
"""
    path = tmp_path / "carry.toml"
    path.write_text(text)
    sc = load_scenario(path)
    assert "box" in sc.robot.attached and sc.scene.names == ["wall"]
    assert any(lab.startswith("box | ") or lab.endswith("| box") for lab in sc.ccbf.field.labels)
    path.write_text(text.replace('obstacle = "box"', 'obstacle = "crate"'))
    with pytest.raises(ScenarioFormatError, match=r"\[attach\] obstacle: no \[\[obstacle\]\] named 'crate'"):
        load_scenario(path)


def test_moving_obstacle_time_derivative_of_the_attached_box_pairs(panda):
    q = np.array([0.3, -0.2, 0.1, -1.9, 0.2, 1.7, 0.5])
    panda.attach(Box("box", size=(0.06, 0.06, 0.2)), "panda_hand_tcp", pose=[0, 0, 0.1])
    data = panda.model.createData()
    pin.framesForwardKinematics(panda.model, data, q)
    centre = (
        data.oMf[panda.model.getFrameId("panda_hand_tcp")] * pin.SE3(np.eye(3), np.array([0, 0, 0.1]))
    ).translation
    start = centre + np.array([0.3, 0.0, 0.0])
    v = np.array([-0.5, 0.1, 0.0])
    scene = Scene([Sphere("ball", 0.05, pose=start, velocity=v)])
    field = DistanceField(panda, scene, self_collision=True)
    k = field.labels.index("box | ball")
    ev = field(q)
    assert ev.dF_dt[k] < -0.4  # approaching at ~0.5 m/s
    h = 1e-6
    d = []
    for s in (h, -h):
        scene.set_pose("ball", start + v * s, velocity=v)
        d.append(field.pair_distances(q)[k])
    assert ev.dF_dt[k] == pytest.approx((d[0] - d[1]) / (2 * h), abs=1e-6)
