"""Several robots in one model (ccbf_manip.combine): names, kinematics, pairs, one filter over all joints."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

import ccbf_manip as cm
from ccbf_manip import CCBFController, DistanceField, RobotLoadError, load_cell, load_robot
from ccbf_manip.combine import combine, default_prefixes
from ccbf_manip.omega import check_omega


@pytest.fixture(scope="module")
def panda(get_robot):
    return get_robot("panda")


@pytest.fixture(scope="module")
def ur5(get_robot):
    return get_robot("ur5")


@pytest.fixture(scope="module")
def dual(panda):
    return combine(panda, panda, placements=[[0, 0.45, 0], [0, -0.45, 0]], prefixes=["l_", "r_"])


def test_names_sizes_and_q0_are_the_robots_side_by_side(panda, dual):
    assert dual.nq == 2 * panda.nq and dual.nv == 14
    assert dual.joint_names == [f"l_{n}" for n in panda.joint_names] + [f"r_{n}" for n in panda.joint_names]
    np.testing.assert_array_equal(dual.q0, np.concatenate([panda.q0, panda.q0]))
    assert frozenset(("l_panda_link0", "l_panda_link1")) in dual.disabled_pairs or not panda.disabled_pairs
    assert {frozenset("l_" + x for x in p) for p in panda.disabled_pairs} <= dual.disabled_pairs
    assert dual.groups["r_panda_hand"] == "r_" and dual.groups["l_panda_link3"] == "l_"
    np.testing.assert_array_equal(dual.velocity_limit, np.concatenate([panda.velocity_limit] * 2))


def test_kinematics_are_each_robot_at_its_base(panda, dual):
    rng = np.random.default_rng(0)
    qa, qb = panda.random_configuration(rng), panda.random_configuration(rng)
    d1, d2 = panda.model.createData(), dual.model.createData()
    pin.framesForwardKinematics(dual.model, d2, np.concatenate([qa, qb]))
    for q, prefix, y in ((qa, "l_", 0.45), (qb, "r_", -0.45)):
        pin.framesForwardKinematics(panda.model, d1, q)
        single = pin.SE3(np.eye(3), np.array([0.0, y, 0.0])) * d1.oMf[panda.model.getFrameId("panda_hand")]
        both = d2.oMf[dual.model.getFrameId(prefix + "panda_hand")]
        np.testing.assert_allclose(both.homogeneous, single.homogeneous, atol=1e-12)


def test_pairs_are_each_robots_own_plus_every_inter_robot_pair(panda, dual):
    own = len(panda.self_collision_pairs())
    gos = dual.collision_model.geometryObjects
    pairs = dual.self_collision_pairs()
    inter = [(gos[i].name, gos[j].name) for i, j in pairs if gos[i].name[:2] != gos[j].name[:2]]
    assert len(pairs) - len(inter) == 2 * own
    # the other arm's first link is not "adjacent" to this arm's base (both hang on the universe)
    assert ("l_panda_link0_0", "r_panda_link1_0") in inter
    n = len(panda.collision_model.geometryObjects)
    assert len(inter) == n * n - len([1 for a in gos if a.name.startswith("l_") and a.parentJoint == 0]) * len(
        [1 for b in gos if b.name.startswith("r_") and b.parentJoint == 0]
    )  # every pair but the two fixed bases


def test_bad_arguments_name_the_problem(panda, ur5):
    with pytest.raises(ValueError, match="two or more robots"):
        combine(panda, placements=[[0, 0, 0]])
    with pytest.raises(ValueError, match="placements must give one base pose per robot"):
        combine(panda, ur5)
    with pytest.raises(ValueError, match="distinct"):
        combine(panda, ur5, placements=[[0, 0, 0], [1, 0, 0]], prefixes=["a_", "a_"])
    with pytest.raises(RobotLoadError, match="load_cell"):
        load_robot("dual_panda")
    assert default_prefixes([panda, panda, ur5]) == ["panda0_", "panda1_", "ur5_"]


def test_registry_cells_load_and_filter(get_robot):
    for name, n in (("dual_panda", 14), ("dual_ur5", 12)):
        robot = load_cell(name)
        assert robot.nv == n and robot.name == name
        field = DistanceField(robot, None, self_collision=True)
        assert field(robot.q0).D > 0


@pytest.mark.parametrize("parts", [("panda", "ur5"), ("ur5", "ur5")])
def test_one_filter_over_all_joints_odd_and_even(get_robot, parts):
    robots = [get_robot(p) for p in parts]
    robot = combine(*robots, placements=[[0, 0.5, 0], [0, -0.5, 0]])
    n = robot.nv
    assert n == sum(r.nv for r in robots)
    ctrl = CCBFController(DistanceField(robot, None, self_collision=True))
    q = robot.q0
    u, info = ctrl.filter(q, -np.ones(n))
    assert info.status == "ok" and u.shape == (n,) and np.all(np.isfinite(u))
    # Ω over the combined joint set: orthonormal for even n, the paper's odd-n fallback for 13
    omega = check_omega(ctrl.omega, n)
    assert (np.linalg.matrix_rank(omega) == n - 1) == (n % 2 == 1)
    assert abs(float(info.N @ info.T)) < 1e-9


def test_viewer_shows_both_robots(dual):
    from meshcat.servers.tree import find_node

    v = cm.Viewer(dual, None, server=False)
    names = [go.name for go in dual.visual_model.geometryObjects]
    assert any(n.startswith("l_") for n in names) and any(n.startswith("r_") for n in names)
    for name in names:
        assert find_node(v.window.tree, ["meshcat", "ccbf", "robot", "visuals", name]).object is not None


def test_combined_rows_match_finite_differences(panda, dual):
    """Every pair, inter-robot ones included (appendModel's own collision pairs must not shift Coal's results)."""
    from contract.test_terms import check_contract

    from ccbf_manip.scene import Scene, Sphere
    from ccbf_manip.terms import CollisionPairs

    assert len(dual.collision_model.collisionPairs) == 0
    rng = np.random.default_rng(4)
    q = np.concatenate([panda.random_configuration(rng), panda.random_configuration(rng)])
    term = CollisionPairs(dual, Scene([Sphere("ball", 0.1, pose=[0.5, 0.0, 0.4])]), self_collision=True)
    check_contract(term, dual.model, q, atol=2e-6)


def test_attached_objects_come_along_prefixed(ur5):
    from ccbf_manip.scene import Box

    holder = load_robot("ur5")
    holder.attach(Box("part", (0.05, 0.05, 0.1)), "tool0", pose=[0, 0, 0.05])
    cell = combine(holder, ur5, placements=[[0, 0.5, 0], [0, -0.5, 0]], prefixes=["a_", "b_"])
    rec = cell.attached["a_part"]
    assert rec.frame == "a_tool0" and rec.touch_links == {"a_" + t for t in holder.attached["part"].touch_links}
    gos = cell.collision_model.geometryObjects
    partners = [
        j if gos[i].name == "a_part" else i
        for i, j in cell.self_collision_pairs()
        if "a_part" in (gos[i].name, gos[j].name)
    ]
    assert any(gos[k].name.startswith("b_") for k in partners)  # the other arm
    assert any(gos[k].name.startswith("a_") for k in partners)  # its own arm's upper links
    assert not any(cell.geometry_link(k) in rec.touch_links for k in partners)
    cell.detach("a_part")
    assert "a_part" not in [g.name for g in cell.collision_model.geometryObjects]


def test_scenario_file_loads_a_cell_by_name():
    from ccbf_manip.io.scenario_file import load_scenario

    sc = load_scenario({"robot": {"name": "dual_ur5"}, "start": {"q": [0.0] * 12}, "goal": {"q": [0.3] + [0.0] * 11}})
    assert sc.robot.nv == 12 and sc.robot.name == "dual_ur5"
