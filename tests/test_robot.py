"""load_robot: URDF paths, SRDF (disabled pairs, postures), locked joints, collision geometry."""

from __future__ import annotations

import shutil

import coal
import numpy as np
import pytest

from ccbf_manip import RobotLoadError, load_robot, registry
from ccbf_manip.collision_matrix import SelfCollisionWarning
from ccbf_manip.exceptions import ConfigurationError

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
    assert full.nq == 8  # panda_finger_joint2 mimics panda_finger_joint1
    assert full.mimic_joints == {"panda_finger_joint2": ("panda_finger_joint1", 1.0, 0.0)}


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


# ---------------------------------------------------------------- honest models
MIMIC_URDF = """<robot name="mimic">
 <link name="base"/><link name="a"/><link name="b"/><link name="c"/>
 <joint name="j1" type="revolute"><parent link="base"/><child link="a"/><axis xyz="0 0 1"/>
  <limit lower="-2" upper="2" effort="1" velocity="1"/></joint>
 <joint name="j2" type="prismatic"><parent link="a"/><child link="b"/><axis xyz="0 1 0"/>
  <limit lower="0" upper="0.2" effort="1" velocity="1"/></joint>
 <joint name="j3" type="prismatic"><parent link="a"/><child link="c"/><axis xyz="0 1 0"/>
  <limit lower="-0.4" upper="0" effort="1" velocity="1"/><mimic joint="j2" multiplier="-2"/></joint>
</robot>
"""


def test_mimic_joint_is_not_a_velocity(tmp_path):
    path = tmp_path / "m.urdf"
    path.write_text(MIMIC_URDF)
    robot = load_robot(path, grippers="free")
    assert (robot.nq, robot.nv) == (2, 2)
    assert robot.mimic_joints == {"j3": ("j2", -2.0, 0.0)}
    assert load_robot(path, mimic=False, grippers="free").nv == 3


@pytest.mark.slow
def test_romeo_mimic_joints_pinocchio_refuses_fall_back_with_a_warning():
    share = registry.erd_share_dir()
    with pytest.warns(UserWarning, match="mimic joints"):
        robot = load_robot(
            share / "example-robot-data/robots/romeo_description/urdf/romeo.urdf", package_dirs=share, grippers="free"
        )
    assert robot.nv == 55


@pytest.mark.parametrize(("base", "nq", "nv"), [("fixed", 4, 4), ("free", 11, 10), ("planar", 8, 7)])
def test_base_root_joint(base, nq, nv):
    robot = load_robot("planar_4dof", base=base)
    assert (robot.nq, robot.nv, robot.base) == (nq, nv, base)


def test_solo12_floating_base_filters_with_nv_18():
    import ccbf_manip as cm

    share = registry.erd_share_dir()
    solo = share / "example-robot-data/robots/solo_description"
    robot = load_robot(solo / "robots/solo12.urdf", srdf=solo / "srdf/solo.srdf", package_dirs=share, base="free")
    assert (robot.nq, robot.nv) == (19, 18)
    field = cm.DistanceField(robot, cm.Scene([cm.Box("floor", (3, 3, 0.1), pose=np.array([0, 0, -0.1]))]))
    assert len(field.limits.labels) == 24  # the 12 leg joints; the free flyer has no limit rows
    ctl = cm.CCBFController(field)
    u, info = ctl.filter(robot.q0, np.r_[0.0, 0.0, -0.5, np.zeros(15)])  # push the trunk down
    assert info.status == "ok" and u.shape == (18,) and np.all(np.isfinite(u))
    q = robot.q0.copy()
    q[2] += 0.05
    goal = robot.q0.copy()
    goal[2] -= 0.3  # the trunk in the floor
    with pytest.warns(RuntimeWarning, match="beta"):
        tr = cm.simulate(ctl, cm.GoalPotential(goal, robot=robot), q, duration=0.5, dt=0.01)
    assert np.min(tr.D) > 0 and np.min(tr.min_distance) > 0


# ---------------------------------------------------------------- package_dirs
def _short(exc: pytest.ExceptionInfo, *names: str) -> None:
    msg = str(exc.value)
    assert len(msg.splitlines()) < 15 and len(msg) < 2000, msg
    for n in names:
        assert n in msg, msg


def _panda_copy(tmp_path, uri: str = "package://example-robot-data/robots/"):
    src, _, _ = registry.resolve_paths("panda")
    text = src.read_text().replace("package://example-robot-data/robots/", uri)
    path = tmp_path / "panda.urdf"
    path.write_text(text)
    return path


def test_package_dirs_single_string_and_tilde(tmp_path, monkeypatch):
    share = registry.erd_share_dir()
    path = _panda_copy(tmp_path)
    assert load_robot(path, package_dirs=str(share)).nv == 7  # the fingers locked by default (grippers="locked")
    assert load_robot(path, package_dirs=share).nv == 7
    monkeypatch.setenv("HOME", str(share.parent))
    robot = load_robot(path, package_dirs=["~/" + share.name])
    assert robot.package_dirs == (str(share),)


def test_package_triple_slash_uri_is_accepted_and_confined(tmp_path):
    share = registry.erd_share_dir()
    path = _panda_copy(tmp_path, "package:///example-robot-data/robots/")
    assert load_robot(path, package_dirs=share).nv == 7
    bad = tmp_path / "bad.urdf"
    bad.write_text(path.read_text().replace("package:///example-robot-data/", "package:///../../../../etc/", 1))
    with pytest.raises(RobotLoadError) as exc:
        load_robot(bad, package_dirs=share)
    _short(exc, "refused", "escapes package directory")


def test_missing_package_names_the_directory_that_has_it(tmp_path):
    share = registry.erd_share_dir()
    path = _panda_copy(tmp_path)
    with pytest.raises(RobotLoadError) as exc:
        load_robot(path, package_dirs=tmp_path)
    _short(exc, "package 'example-robot-data' not found", str(tmp_path), f"package_dirs=['{share}']")


def test_wrong_size_q_is_a_named_configuration_error(get_robot):
    import ccbf_manip as cm
    from ccbf_manip.exceptions import ConfigurationError

    robot = get_robot("panda")
    field = cm.DistanceField(robot, cm.Scene([cm.Sphere("s", 0.1, pose=np.array([0.5, 0, 0.5]))]))
    ctl = cm.CCBFController(field)
    calls = {
        "field.evaluate": lambda: field.evaluate(np.zeros(3)),
        "field.pair_distances": lambda: field.pair_distances(np.zeros(3)),
        "robot.integrate q": lambda: robot.integrate(np.zeros(3), np.zeros(7)),
        "robot.integrate v": lambda: robot.integrate(robot.q0, np.zeros(3)),
        "filter": lambda: ctl.filter(np.zeros(3), np.zeros(7)),
        "simulate": lambda: cm.simulate(ctl, lambda q: np.zeros(7), np.zeros(3), duration=0.01),
    }
    for what, call in calls.items():
        with pytest.raises(ConfigurationError) as exc:
            call()
        _short(exc, "expected (")
        assert "(7,)" in str(exc.value), what


def test_robot_checks_the_configuration_manifold(get_robot):
    """Continuous joints' (cos θ, sin θ) must be unit: tiny errors are normalised on a copy, larger
    ones raise naming the joint; a robot without such joints returns q itself."""
    kinova = get_robot("kinova")
    q = kinova.random_configuration(np.random.default_rng(0))
    assert kinova.check_manifold(q) is q
    rounded = np.round(q, 6)
    fixed = kinova.check_manifold(rounded)
    assert fixed is not rounded and np.allclose(fixed, q, atol=1e-5)
    bad = q.copy()
    bad[:2] *= 1.1
    with pytest.raises(ConfigurationError, match="j2s6s200_joint_1.*pinocchio.normalize"):
        kinova.check_manifold(bad)
    panda = get_robot("panda")
    assert panda.check_manifold(panda.q0) is panda.q0


def test_spherical_joint_is_named_as_unsupported(tmp_path):
    """Not "missing attribute 'velocity'" (what yourdfpy says about its <limit>): the type."""
    path = tmp_path / "ball.urdf"
    path.write_text(
        '<robot name="ball"><link name="base"/><link name="a"/>'
        '<joint name="ball" type="spherical"><parent link="base"/><child link="a"/><limit effort="1"/></joint></robot>'
    )
    with pytest.raises(
        RobotLoadError, match="joint 'ball': type 'spherical'.*spherical joints are not supported"
    ) as exc:
        load_robot(path)
    assert "velocity" not in str(exc.value)


def test_q0_keeps_a_margin_from_every_limit():
    """Without an SRDF posture, q0 is neutral moved inside the limits (z1's joint 2: [0, 2.96])."""
    share = registry.erd_share_dir()
    robot = load_robot(share / "example-robot-data/robots/z1_description/urdf/z1.urdf", package_dirs=share)
    lo, hi = robot.lower, robot.upper
    margin = np.minimum(0.1 * (hi - lo), 0.1)
    assert np.all(robot.q0 >= lo + margin - 1e-12) and np.all(robot.q0 <= hi - margin + 1e-12)
