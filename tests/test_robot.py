"""load_robot: URDF paths, SRDF (disabled pairs, postures), locked joints, collision geometry."""

from __future__ import annotations

import shutil

import coal
import numpy as np
import pytest

from ccbf_manip import RobotLoadError, load_robot, registry
from ccbf_manip.collision_matrix import SelfCollisionWarning

SRDF = """<?xml version="1.0"?>
<robot name="planar_4dof">
  <group name="arm"><chain base_link="base" tip_link="tip"/></group>
  <group_state name="default" group="arm">
    <joint name="joint1" value="0.5"/><joint name="joint2" value="-0.25"/>
    <joint name="joint3" value="0.125"/><joint name="joint4" value="1.0"/>
  </group_state>
  <group_state name="folded" group="arm">
    <joint name="joint2" value="2.0"/>
  </group_state>
  <group_state name="wrapped" group="arm">
    <joint name="joint2" value="8.2831853072"/>
  </group_state>
  <disable_collisions link1="link1" link2="link3" reason="Never"/>
</robot>
"""


@pytest.fixture()
def planar_files(tmp_path):
    src = registry.own_robots_dir() / "planar_4dof.urdf"
    urdf = tmp_path / "planar_4dof.urdf"
    shutil.copy(src, urdf)
    srdf = tmp_path / "planar_4dof.srdf"
    srdf.write_text(SRDF)
    return urdf, srdf


def test_urdf_path_without_srdf(planar_files):
    urdf, _ = planar_files
    robot = load_robot(urdf)
    assert robot.nq == 4 and robot.name == "planar_4dof"
    # non-adjacent pairs only: (1,3), (1,4), (2,4)
    links = {frozenset((robot.geometry_link(i), robot.geometry_link(j))) for i, j in robot.self_collision_pairs()}
    assert links == {frozenset(p) for p in [("link1", "link3"), ("link1", "link4"), ("link2", "link4")]}
    np.testing.assert_array_equal(robot.q0, np.zeros(4))


def test_srdf_disables_pairs_and_sets_q0(planar_files):
    urdf, srdf = planar_files
    robot = load_robot(urdf, srdf=srdf)
    assert frozenset(("link1", "link3")) in robot.disabled_pairs
    links = {frozenset((robot.geometry_link(i), robot.geometry_link(j))) for i, j in robot.self_collision_pairs()}
    assert links == {frozenset(p) for p in [("link1", "link4"), ("link2", "link4")]}
    np.testing.assert_allclose(robot.q0, [0.5, -0.25, 0.125, 1.0])
    assert set(robot.postures) == {"default", "folded", "wrapped"}
    # an angle given modulo 2π is brought into the joint limits (kinova's SRDF does this)
    np.testing.assert_allclose(robot.postures["wrapped"], [0.0, 2.0, 0.0, 0.0], atol=1e-9)
    np.testing.assert_allclose(robot.postures["folded"], [0.0, 2.0, 0.0, 0.0])  # unnamed joints: neutral
    folded = load_robot(urdf, srdf=srdf, posture="folded")
    np.testing.assert_allclose(folded.q0, [0.0, 2.0, 0.0, 0.0])
    with pytest.raises(RobotLoadError, match="no posture 'nope'.*default"):
        load_robot(urdf, srdf=srdf, posture="nope")


def test_srdf_unknown_link(planar_files, tmp_path):
    urdf, _ = planar_files
    bad = tmp_path / "bad.srdf"
    bad.write_text('<robot name="x"><disable_collisions link1="link1" link2="ghost" reason="x"/></robot>')
    with pytest.raises(RobotLoadError, match="ghost"):
        load_robot(urdf, srdf=bad)
    robot = load_robot(urdf, srdf=bad, srdf_strict=False)
    assert robot.srdf_unknown_links == ["ghost"]


def test_locked_joints_reduce_the_model(planar_files):
    urdf, srdf = planar_files
    robot = load_robot(urdf, srdf=srdf, locked_joints=["joint2"])
    assert robot.nq == robot.nv == 3
    assert "joint2" not in robot.joint_names
    assert robot.locked_joints == ("joint2",)
    np.testing.assert_allclose(robot.q0, [0.5, 0.125, 1.0])  # posture of the remaining joints
    # locked at an explicit value: the tip moves accordingly
    import pinocchio as pin

    def tip(r, q):
        data = r.model.createData()
        pin.framesForwardKinematics(r.model, data, q)
        return data.oMf[r.model.getFrameId("tip")].translation.copy()

    straight = load_robot(urdf, locked_joints={"joint2": 0.0})
    bent = load_robot(urdf, locked_joints={"joint2": np.pi / 2})
    q = np.zeros(3)
    np.testing.assert_allclose(tip(straight, q), [2.8, 0, 0], atol=1e-12)
    np.testing.assert_allclose(tip(bent, q), [0.7, 2.1, 0], atol=1e-12)
    with pytest.raises(RobotLoadError, match="unknown joint.*'joint9'.*joint1"):
        load_robot(urdf, locked_joints=["joint9"])


def test_panda_fingers_locked_by_default(get_robot):
    panda = get_robot("panda")
    assert panda.nq == 7
    assert not any("finger" in n for n in panda.joint_names)
    assert set(panda.locked_joints) == {"panda_finger_joint1", "panda_finger_joint2"}
    full = load_robot("panda", locked_joints=())
    assert full.nq == 9


def test_panda_srdf_pairs_removed_and_posture(get_robot):
    panda = get_robot("panda")
    assert len(panda.disabled_pairs) > 0
    for i, j in panda.self_collision_pairs():
        pair = frozenset((panda.geometry_link(i), panda.geometry_link(j)))
        assert pair not in panda.disabled_pairs
    # the SRDF "default" group_state
    np.testing.assert_allclose(panda.q0, [0, -0.785398, 0, -2.35619, 0, 1.5707, 0.785398])
    # without the SRDF there are more candidate pairs
    urdf, _, pkgs = registry.resolve_paths("panda")
    with pytest.warns(SelfCollisionWarning, match="panda_link5"):  # neutral q0 folds the wrist onto link5
        bare = load_robot(urdf, package_dirs=pkgs, locked_joints=registry.robot_spec("panda").locked_joints)
    assert len(bare.self_collision_pairs()) > len(panda.self_collision_pairs())


def _assert_convex(geom: coal.ConvexBase, what: str) -> None:
    P = np.array(geom.points())
    tris = np.array([[t[0], t[1], t[2]] for t in (geom.polygons(k) for k in range(geom.num_polygons))])
    a, b, c = P[tris[:, 0]], P[tris[:, 1]], P[tris[:, 2]]
    n = np.cross(b - a, c - a)
    keep = np.linalg.norm(n, axis=1) > 1e-12
    n = n[keep] / np.linalg.norm(n[keep], axis=1)[:, None]
    side = P @ n.T - np.einsum("fk,fk->f", a[keep], n)  # (vertices, faces) signed plane distances
    outside = np.minimum(side.max(axis=0), -side.min(axis=0))  # 0 when all points are on one side
    assert outside.max() < 1e-7, f"{what}: not convex (a vertex is {outside.max():.2e} m beyond a face)"


@pytest.mark.parametrize("name", ["ur5", "panda"])
def test_collision_geometry_is_the_convex_hull(get_robot, name):
    """Regression: buildConvexRepresentation kept the non-convex triangles (UR5)."""
    robot = get_robot(name)
    n_convex = 0
    for go in robot.collision_model.geometryObjects:
        if isinstance(go.geometry, coal.ConvexBase):
            _assert_convex(go.geometry, f"{name} {go.name}")
            n_convex += 1
    assert n_convex > 0


def test_mesh_mode_keeps_meshes():
    robot = load_robot("ur5", collision="mesh")
    assert any(isinstance(go.geometry, coal.BVHModelBase) for go in robot.collision_model.geometryObjects)
    with pytest.raises(ValueError, match="collision"):
        load_robot(registry.resolve_paths("point_2d")[0], collision="hull")


def test_missing_mesh_is_reported_precisely(tmp_path):
    urdf = tmp_path / "broken.urdf"
    urdf.write_text(
        '<robot name="broken"><link name="base"/><link name="arm">'
        '<collision><geometry><mesh filename="package://nowhere/arm.stl"/></geometry></collision></link>'
        '<joint name="j" type="revolute"><parent link="base"/><child link="arm"/><axis xyz="0 0 1"/>'
        '<limit lower="-1" upper="1" velocity="1" effort="1"/></joint></robot>'
    )
    with pytest.raises(RobotLoadError) as exc:
        load_robot(urdf, package_dirs=[tmp_path])
    msg = str(exc.value)
    assert "arm" in msg and "package://nowhere/arm.stl" in msg and str(tmp_path) in msg


def test_robot_helpers(get_robot):
    robot = get_robot("planar_4dof")
    rng = np.random.default_rng(0)
    q = robot.random_configuration(rng)
    assert np.all(q >= robot.lower) and np.all(q <= robot.upper)
    assert robot.check_configuration(list(q)).shape == (4,)
    with pytest.raises(ValueError, match=r"q has shape \(3,\)"):
        robot.check_configuration(np.zeros(3))
    with pytest.raises(ValueError, match="non-finite"):
        robot.check_configuration([0, np.nan, 0, 0])
    np.testing.assert_array_equal(robot.velocity_limit, np.ones(4))
