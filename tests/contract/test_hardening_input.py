"""Hardening: bad input gives a clear error that names the problem.

Every case checks the exception type *and* that the message names the offending thing
(file, line, element, key, argument, index, property and amount).
"""

from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np
import pytest

import ccbf_manip as cm
from ccbf_manip.robot import RobotLoadError
from ccbf_manip.scene import ObstacleError, SceneFormatError
from ccbf_manip.urdf_check import check_urdf, parse_srdf


def _msg(excinfo) -> str:
    return str(excinfo.value)


def _has_all(text: str, *fragments: str) -> None:
    missing = [f for f in fragments if f not in text]
    assert not missing, f"message lacks {missing}: {text}"


@pytest.fixture(scope="module")
def point():
    return cm.load_robot("point_2d")


@pytest.fixture(scope="module")
def field(point):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DeprecationWarning)
        return cm.DistanceField(point, cm.Scene([cm.Sphere("ball", 0.5, pose=[1.0, 0.0, 0.0])]))


@pytest.fixture(scope="module")
def controller(field):
    return cm.CCBFController(field)


ONE_LINK = """<?xml version="1.0"?>
<robot name="one">
  <link name="base"/>
  <link name="l1">{geometry}</link>
  <joint name="j1" type="revolute">
    <parent link="base"/><child link="l1"/><axis xyz="0 0 1"/>
    <limit lower="-1" upper="1" velocity="1" effort="1"/>
  </joint>
</robot>
"""


def _write(tmp_path: Path, name: str, text: str) -> Path:
    p = tmp_path / name
    p.parent.mkdir(parents=True, exist_ok=True)
    p.write_text(text)
    return p


# ------------------------------------------------------------------ robot files
def test_nonexistent_urdf_path():
    with pytest.raises(RobotLoadError) as e:
        cm.load_robot("/nonexistent/dir/robot.urdf")
    _has_all(_msg(e), "not found", "/nonexistent/dir/robot.urdf")


def test_malformed_xml_names_file_and_line(tmp_path):
    p = _write(tmp_path, "bad.urdf", '<robot name="a">\n  <link name="x">\n</robot>\n')
    with pytest.raises(RobotLoadError) as e:
        cm.load_robot(p)
    _has_all(_msg(e), str(p), "malformed XML", "line 3")


def test_missing_package_mesh_names_mesh_and_directories(tmp_path):
    geom = '<collision><geometry><mesh filename="package://arm/meshes/l1.stl"/></geometry></collision>'
    p = _write(tmp_path, "r/one.urdf", ONE_LINK.format(geometry=geom))
    pkg1, pkg2 = tmp_path / "pkgA", tmp_path / "pkgB"
    pkg1.mkdir()
    pkg2.mkdir()
    with pytest.raises(RobotLoadError) as e:
        cm.load_robot(p, package_dirs=[pkg1, pkg2])
    _has_all(
        _msg(e),
        "link 'l1'",
        "package://arm/meshes/l1.stl",
        "not found",
        str(pkg1 / "arm/meshes/l1.stl"),
        str(pkg2 / "arm/meshes/l1.stl"),
    )


def test_missing_package_mesh_without_package_dirs(tmp_path):
    geom = '<visual><geometry><mesh filename="package://arm/l1.dae"/></geometry></visual>'
    p = _write(tmp_path, "one.urdf", ONE_LINK.format(geometry=geom))
    with pytest.raises(RobotLoadError) as e:
        cm.load_robot(p)
    _has_all(_msg(e), "link 'l1' visual mesh 'package://arm/l1.dae'", "no package_dirs given")


def test_missing_relative_mesh_names_searched_path(tmp_path):
    geom = '<collision><geometry><mesh filename="meshes/l1.stl"/></geometry></collision>'
    p = _write(tmp_path, "one.urdf", ONE_LINK.format(geometry=geom))
    with pytest.raises(RobotLoadError) as e:
        cm.load_robot(p)
    _has_all(_msg(e), "meshes/l1.stl", "not found", str(tmp_path / "meshes" / "l1.stl"))


def test_urdf_capsule_is_refused_not_dropped(tmp_path):
    # Pinocchio's URDF parser has no <capsule>: it prints an error and silently drops the
    # collision element, leaving a link with no geometry. We refuse instead.
    geom = '<collision><geometry><capsule radius="0.05" length="0.3"/></geometry></collision>'
    p = _write(tmp_path, "cap.urdf", ONE_LINK.format(geometry=geom))
    with pytest.raises(RobotLoadError) as e:
        cm.load_robot(p)
    _has_all(_msg(e), str(p), "capsule")


def test_undefined_link_in_joint(tmp_path):
    text = ONE_LINK.format(geometry="").replace('<child link="l1"/>', '<child link="l9"/>')
    with pytest.raises(RobotLoadError) as e:
        check_urdf(_write(tmp_path, "u.urdf", text))
    _has_all(_msg(e), "joint 'j1'", "child link 'l9' is not defined")


def test_srdf_unknown_links(tmp_path):
    srdf = _write(
        tmp_path,
        "p.srdf",
        '<robot name="planar_4dof">\n'
        '<disable_collisions link1="link1" link2="link_typo" reason="Adjacent"/>\n</robot>\n',
    )
    with pytest.raises(RobotLoadError) as e:
        cm.load_robot("planar_4dof", srdf=srdf)
    _has_all(_msg(e), str(srdf), "link_typo", "unknown link", "link1")


def test_srdf_unknown_links_non_strict_lists_them(tmp_path):
    srdf = _write(tmp_path, "p.srdf", '<robot name="x"><disable_collisions link1="a" link2="zz"/></robot>')
    info = parse_srdf(srdf, link_names=["a", "b"], strict=False)
    assert info.unknown_links == ["zz"] and not info.disabled_pairs


def test_srdf_non_numeric_posture(tmp_path):
    srdf = _write(
        tmp_path,
        "p.srdf",
        '<robot name="x"><group_state name="home" group="arm">'
        '<joint name="joint1" value="zero"/></group_state></robot>',
    )
    with pytest.raises(RobotLoadError) as e:
        parse_srdf(srdf, link_names=[])
    _has_all(_msg(e), "group_state 'home'", "joint 'joint1'", "'zero'")


def test_unknown_registry_name_lists_known():
    with pytest.raises(RobotLoadError) as e:
        cm.load_robot("pandaa")
    _has_all(_msg(e), "unknown robot 'pandaa'", "panda", "ur5", "planar_4dof", "point_2d")


def test_unknown_locked_joints():
    with pytest.raises(RobotLoadError) as e:
        cm.load_robot("planar_4dof", locked_joints=["joint2", "elbow"])
    _has_all(_msg(e), "'elbow'", "joint1", "joint4")
    assert "'joint2'" not in _msg(e).split("joints are")[0]


def test_unknown_posture(tmp_path):
    srdf = _write(
        tmp_path,
        "p.srdf",
        '<robot name="planar_4dof"><group_state name="home" group="arm">'
        '<joint name="joint1" value="0.1"/></group_state></robot>',
    )
    with pytest.raises(RobotLoadError) as e:
        cm.load_robot("planar_4dof", srdf=srdf, posture="ready")
    _has_all(_msg(e), "'ready'", "home")


# ------------------------------------------------------------------ q and u_nominal
@pytest.mark.parametrize(
    "q, fragments",
    [
        (np.zeros(3), ("q has shape (3,)", "expected (2,)")),
        (np.zeros((2, 1)), ("q has shape (2, 1)",)),
        (np.array([np.nan, 0.0]), ("q contains non-finite", "[0]")),
        (np.array([0.0, np.inf]), ("q contains non-finite", "[1]")),
        (np.array([-np.inf, np.nan]), ("q contains non-finite", "[0, 1]")),
        (["a", "b"], ("q must be a numeric vector of size 2",)),
        (None, ("q has shape ()",)),
    ],
)
def test_bad_q(controller, q, fragments):
    with pytest.raises(ValueError) as e:
        controller.filter(q, np.zeros(2))
    _has_all(_msg(e), *fragments)


@pytest.mark.parametrize(
    "u, fragments",
    [
        (np.zeros(3), ("u_nominal has shape (3,)", "expected (2,)")),
        (np.zeros((1, 2)), ("u_nominal has shape (1, 2)",)),
        (np.array([0.0, np.nan]), ("u_nominal contains non-finite", "[1]")),
        (np.array([np.inf, 0.0]), ("u_nominal contains non-finite", "[0]")),
        ("ab", ("u_nominal must be a numeric vector of size 2",)),
    ],
)
def test_bad_u_nominal(controller, u, fragments):
    with pytest.raises(ValueError) as e:
        controller.filter(np.array([-1.0, 0.0]), u)
    _has_all(_msg(e), *fragments)


def test_bad_q0_and_dt_in_simulate(controller):
    nominal = cm.GoalPotential(np.array([2.0, 0.0]))
    with pytest.raises(ValueError, match="q0 contains non-finite"):
        cm.simulate(controller, nominal, np.array([np.nan, 0.0]))
    with pytest.raises(ValueError, match="dt and duration must be > 0"):
        cm.simulate(controller, nominal, np.zeros(2), dt=0.0)


# ------------------------------------------------------------------ obstacles
@pytest.mark.parametrize(
    "pose",
    [
        [np.nan, 0.0, 0.0],
        np.diag([1.0, 1.0, 1.0, np.inf]),
        {"position": [0, 0, 0], "rpy": [0, np.inf, 0]},
        {"position": [0, 0, 0], "quaternion": [0, 0, np.nan, 1]},
    ],
)
def test_non_finite_obstacle_pose(pose):
    with pytest.raises(ObstacleError) as e:
        cm.Sphere("ball", 0.1, pose=pose)
    _has_all(_msg(e), "obstacle 'ball' pose", "non-finite")


def test_non_finite_set_pose():
    scene = cm.Scene([cm.Sphere("ball", 0.1)])
    with pytest.raises(ValueError) as e:
        scene.set_pose("ball", [0.0, np.inf, 0.0])
    _has_all(_msg(e), "obstacle 'ball' pose", "non-finite")
    assert np.allclose(scene["ball"].pose.translation, 0.0)  # unchanged


def test_non_orthonormal_obstacle_rotation():
    R = np.eye(3)
    R[0, 0] = 1.1
    with pytest.raises(ObstacleError) as e:
        cm.Box("crate", (1, 1, 1), pose=(np.zeros(3), R))
    _has_all(_msg(e), "crate", "not orthonormal", "0.21")


@pytest.mark.parametrize(
    "make, fragments",
    [
        (lambda: cm.Sphere("s", -0.5), ("Sphere 's'", "radius must be > 0", "-0.5")),
        (lambda: cm.Sphere("s", 0.0), ("radius must be > 0",)),
        (lambda: cm.Box("b", (1.0, -1.0, 1.0)), ("Box 'b'", "size", "> 0", "-1")),
        (lambda: cm.Box("b", (1.0, 1.0, 1.0), rounding=-0.1), ("rounding must be >= 0",)),
        (lambda: cm.Cylinder("c", 0.1, -1.0), ("Cylinder 'c'", "length must be > 0")),
        (lambda: cm.Cylinder("c", -0.1, 1.0), ("Cylinder 'c'", "radius must be > 0")),
        (lambda: cm.Capsule("k", -0.1, 1.0), ("Capsule 'k'", "radius must be > 0")),
        (lambda: cm.Capsule("k", 0.1, float("nan")), ("Capsule 'k'", "length must be finite")),
        (
            lambda: cm.ConvexMesh.from_points("m", np.random.default_rng(0).random((8, 3)), scale=-1.0),
            ("ConvexMesh 'm'", "scale"),
        ),
    ],
)
def test_negative_sizes(make, fragments):
    with pytest.raises(ObstacleError) as e:
        make()
    _has_all(_msg(e), *fragments)


# ------------------------------------------------------------------ Omega
def test_omega_not_skew_says_by_how_much(field):
    bad = np.array([[0.0, 1.0], [-0.7, 0.0]])
    with pytest.raises(ValueError) as e:
        cm.CCBFController(field, omega=bad)
    _has_all(_msg(e), "not skew-symmetric", "0.3")


def test_omega_not_orthonormal_says_by_how_much(field):
    with pytest.raises(ValueError) as e:
        cm.CCBFController(field, omega=np.array([[0.0, 1.5], [-1.5, 0.0]]))
    _has_all(_msg(e), "not orthonormal", "1.25")


def test_omega_wrong_size(field):
    with pytest.raises(ValueError) as e:
        cm.CCBFController(field, omega=cm.default_omega(4))
    _has_all(_msg(e), "shape (4, 4)", "expected (2, 2)")


def test_omega_odd_wrong_rank():
    with pytest.raises(ValueError) as e:
        cm.check_omega(np.zeros((3, 3)))
    _has_all(_msg(e), "rank 0", "n − 1 = 2")


def test_omega_non_finite():
    w = cm.default_omega(4)
    w[1, 2] = np.nan
    with pytest.raises(ValueError) as e:
        cm.check_omega(w)
    _has_all(_msg(e), "non-finite", "(1, 2)")


# ------------------------------------------------------------------ alpha, beta, margin
@pytest.mark.parametrize(
    "kwargs, fragments",
    [
        ({"alpha": lambda D: 0.1 - D}, ("alpha(0) must be 0", "0.1")),
        ({"alpha": lambda D: D}, ("alpha(D) must be < 0 for D > 0", "alpha(0.001) = 0.001")),
        ({"alpha": cm.LinearAlpha(-1.0)}, ("alpha(D) must be < 0",)),
        ({"beta": lambda D: -D}, ("beta(0) must be > 0",)),
        ({"beta": cm.LinearBeta(2.0, 1.0)}, ("beta(0) = 2.0 must be < r = 1.0",)),
        ({"beta": lambda D: 0.5 + D}, ("beta must be decreasing", "beta(0) = 0.5", "beta(0.05) = 0.55")),
        ({"beta": cm.LinearBeta(0.5, 0.01)}, ("must become negative", "beta(10) = 0.4")),
        ({"beta": cm.LinearBeta(0.5, 0.1), "goal": np.array([3.0, 0.0])}, ("beta(D(q_goal))", "must be < 0")),
        ({"beta": lambda D: float("nan")}, ("beta(0) must be > 0", "nan")),
        ({"velocity_limit": -1.0}, ("velocity_limit must be > 0",)),
        ({"velocity_limit": [1.0, 1.0, 1.0]}, ("velocity_limit has shape (3,)",)),
        ({"constraints": (np.eye(2), np.array([0.1, -1.0]))}, ("exclude μ = 0", "Assumption 1-5")),
        ({"constraints": (np.eye(3), np.zeros(3))}, ("constraints (A, b) must have shapes (l, 2)",)),
    ],
)
def test_controller_assumptions(field, kwargs, fragments):
    with pytest.raises(ValueError) as e:
        cm.CCBFController(field, **kwargs)
    _has_all(_msg(e), *fragments)


def test_alpha_not_positive_in_penetration_warns(field):
    with pytest.warns(UserWarning, match=r"alpha\(-0.001\) = .* not > 0: from a start in penetration"):
        cm.CCBFController(field, alpha=lambda D: -0.5 * abs(D))
    with pytest.warns(UserWarning, match=r"alpha\(-0.001\) = an error \(ValueError"):
        cm.CCBFController(field, alpha=lambda D: -0.5 * __import__("math").sqrt(D) if D < 0 else -0.5 * D)


def test_margin_below_h_ln_m_warns(point):
    scene = cm.Scene([cm.Sphere("ball", 0.5, pose=[1.0, 0.0, 0.0])])
    with pytest.warns(UserWarning, match=r"margin δ = 0.001 < h·ln m = 0.0160944 \(h = 0.01, m = 5\)"):
        cm.DistanceField(point, scene, margin=0.001)
    with warnings.catch_warnings():
        warnings.simplefilter("error", UserWarning)
        cm.DistanceField(point, scene)  # the default δ = h ln m does not warn
        cm.DistanceField(point, scene, margin=0.02)


@pytest.mark.parametrize(
    "kwargs, fragment",
    [
        ({"smoothing": 0.0}, "smoothing h must be a finite number > 0"),
        ({"smoothing": float("nan")}, "smoothing h must be a finite number > 0"),
        ({"margin": float("inf")}, "margin must be finite"),
        ({"distance_scale": -1.0}, "distance_scale must be > 0"),
        ({"joint_limit_gain": 0.0}, "joint_limit_gain must be > 0"),
        ({"robot_geometries": ["nope"]}, "unknown geometry 'nope'"),
    ],
)
def test_distance_field_options(point, kwargs, fragment):
    with pytest.raises(ValueError) as e:
        cm.DistanceField(point, cm.Scene([cm.Sphere("ball", 0.5)]), **kwargs)
    _has_all(_msg(e), fragment)


def test_nominal_options():
    with pytest.raises(ValueError, match="goal must be a finite vector"):
        cm.GoalPotential(np.array([np.nan, 0.0]))
    with pytest.raises(ValueError, match="power p must be >= 1"):
        cm.GoalPotential(np.zeros(2), power=0.5)
    with pytest.raises(ValueError, match="gain must be > 0"):
        cm.GoalPotential(np.zeros(2), gain=-1.0)


# ------------------------------------------------------------------ scene TOML
def test_toml_unknown_key_names_key_and_line(tmp_path):
    p = _write(tmp_path, "s.toml", '[[obstacle]]\ntype = "box"\nname = "crate"\nsize = [1, 1, 1]\ncolour = [1, 0, 0]\n')
    with pytest.raises(SceneFormatError) as e:
        cm.Scene.from_file(p)
    assert e.value.line == 5 and e.value.key == "colour"
    _has_all(_msg(e), f"{p}, line 5", "'crate'", "unknown key 'colour'", "color")


def test_toml_wrong_type_names_key_and_line(tmp_path):
    p = _write(
        tmp_path,
        "s.toml",
        '[[obstacle]]\ntype = "sphere"\nname = "ball"\nradius = 0.1\n\n'
        '[[obstacle]]\ntype = "capsule"\nname = "pill"\nradius = 0.1\nlength = true\n',
    )
    with pytest.raises(SceneFormatError) as e:
        cm.Scene.from_file(p)
    assert e.value.line == 10 and e.value.key == "length"
    _has_all(_msg(e), f"{p}, line 10", "'pill'", "key 'length' must be a number, got boolean")


def test_toml_negative_radius_names_line(tmp_path):
    p = _write(
        tmp_path, "s.toml", '[[obstacle]]\ntype = "sphere"\nname = "ball"\nposition = [0, 0, 0]\nradius = -0.1\n'
    )
    with pytest.raises(SceneFormatError) as e:
        cm.Scene.from_file(p)
    assert e.value.line == 5
    _has_all(_msg(e), "line 5", "radius must be > 0")


def test_toml_non_finite_position(tmp_path):
    p = _write(
        tmp_path, "s.toml", '[[obstacle]]\ntype = "sphere"\nname = "ball"\nradius = 0.1\nposition = [0, nan, 0]\n'
    )
    with pytest.raises(SceneFormatError) as e:
        cm.Scene.from_file(p)
    assert e.value.line == 5 and e.value.key == "position"
    _has_all(_msg(e), "line 5", "non-finite")
