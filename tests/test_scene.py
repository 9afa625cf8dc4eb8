"""Tests for :mod:`ccbf_manip.scene`."""

from __future__ import annotations

import math
import re
from pathlib import Path

import coal
import numpy as np
import pinocchio as pin
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from ccbf_manip.scene import (
    Box,
    Capsule,
    ConvexMesh,
    Cylinder,
    ObstacleError,
    Scene,
    SceneFormatError,
    Sphere,
    as_se3,
)

DATA = Path(__file__).parent / "data" / "scenes"
PROBE_R = 0.1  # radius of the probe sphere used in distance queries


def probe_distance(obstacle, point, radius: float = PROBE_R) -> float:
    """coal distance between ``obstacle`` and a small sphere centred at ``point``."""
    req, res = coal.DistanceRequest(), coal.DistanceResult()
    probe = coal.Sphere(radius)
    tf = coal.Transform3s(np.eye(3), np.asarray(point, dtype=float))
    return coal.distance(obstacle.geometry(), obstacle.transform(), probe, tf, req, res)


def rot_z(angle: float) -> np.ndarray:
    return np.asarray(pin.rpy.rpyToMatrix(0.0, 0.0, angle))


# --------------------------------------------------------------------------
# Poses
# --------------------------------------------------------------------------


def test_as_se3_accepts_all_forms():
    R = rot_z(0.3)
    p = np.array([1.0, 2.0, 3.0])
    ref = pin.SE3(R, p)
    M = np.eye(4)
    M[:3, :3], M[:3, 3] = R, p
    q = pin.Quaternion(R).coeffs()  # xyzw
    forms = [
        ref,
        M,
        M.tolist(),
        {"position": p, "rpy": [0.0, 0.0, 0.3]},
        {"position": p.tolist(), "quaternion": q.tolist()},
        {"position": p, "rotation": R},
        (p, R),
        (p, q),
        (p.tolist(), [0.0, 0.0, 0.3]),
    ]
    for form in forms:
        out = as_se3(form)
        assert isinstance(out, pin.SE3)
        assert out.isApprox(ref, 1e-12), form
    pos_only = as_se3([1.0, 2.0, 3.0])
    np.testing.assert_array_equal(pos_only.rotation, np.eye(3))
    np.testing.assert_array_equal(pos_only.translation, p)
    # never aliases the input
    out = as_se3(ref)
    out.translation = np.zeros(3)
    np.testing.assert_array_equal(ref.translation, p)


@settings(max_examples=30, deadline=None)
@given(
    rpy=st.tuples(*[st.floats(-3.0, 3.0)] * 3),
    pos=st.tuples(*[st.floats(-10.0, 10.0)] * 3),
)
def test_as_se3_forms_agree(rpy, pos):
    a = as_se3({"position": pos, "rpy": rpy})
    b = as_se3(a.homogeneous)
    c = as_se3((pos, pin.Quaternion(a.rotation).coeffs()))
    assert a.isApprox(b, 1e-12) and a.isApprox(c, 1e-9)


def test_as_se3_rejects_bad_poses():
    R = np.eye(3)
    R[0, 1] = 0.2
    with pytest.raises(ValueError, match=re.escape("rotation is not orthonormal (max |RᵀR−I| = 0.2)")):
        as_se3((np.zeros(3), R))
    with pytest.raises(ValueError, match="determinant"):
        as_se3((np.zeros(3), np.diag([1.0, 1.0, -1.0])))
    with pytest.raises(ValueError, match="pose contains non-finite values"):
        as_se3([0.0, math.nan, 0.0])
    M = np.eye(4)
    M[0, 3] = math.inf
    with pytest.raises(ValueError, match="non-finite"):
        as_se3(M)
    M = np.eye(4)
    M[3, 0] = 1.0
    with pytest.raises(ValueError, match="last row"):
        as_se3(M)
    with pytest.raises(ValueError, match="unit norm"):
        as_se3({"quaternion": [0.0, 0.0, 0.0, 2.0]})
    with pytest.raises(ValueError, match="unknown key"):
        as_se3({"position": [0, 0, 0], "rot": [0, 0, 0]})
    with pytest.raises(ValueError, match="shape"):
        as_se3(np.zeros(5))


def test_obstacle_pose_error_names_obstacle():
    R = np.eye(3)
    R[0, 1] = 0.2
    with pytest.raises(
        ValueError,
        match=re.escape("obstacle 'wall' pose: rotation is not orthonormal (max |RᵀR−I| = 0.2)"),
    ):
        Box("wall", (1.0, 1.0, 1.0), pose=(np.zeros(3), R))


# --------------------------------------------------------------------------
# Obstacle geometry: distances to a probe sphere
# --------------------------------------------------------------------------


def test_sphere_distance():
    s = Sphere("ball", 0.5, pose=[1.0, 2.0, 3.0])
    d = probe_distance(s, [1.0, 2.0, 3.0 + 2.0])
    assert d == pytest.approx(2.0 - 0.5 - PROBE_R, abs=1e-12)


def test_box_distance_face_edge_and_rotation():
    box = Box("cube", (1.0, 1.0, 1.0))
    # probe at distance 1 from the +x face
    assert probe_distance(box, [1.5, 0.0, 0.0]) == pytest.approx(1.0 - PROBE_R, abs=1e-12)
    # distance to an edge
    assert probe_distance(box, [1.5, 1.5, 0.0]) == pytest.approx(math.sqrt(2.0) - PROBE_R, abs=1e-12)
    # non-cubic, rotated and translated box: lx = 2 along world y after a 90 deg yaw
    box = Box("slab", (2.0, 0.5, 0.2), pose={"position": [1.0, 1.0, 0.0], "rpy": [0.0, 0.0, math.pi / 2]})
    assert probe_distance(box, [1.0, 1.0 + 1.0 + 0.7, 0.0]) == pytest.approx(0.7 - PROBE_R, abs=1e-9)
    assert probe_distance(box, [1.0 + 0.25 + 0.7, 1.0, 0.0]) == pytest.approx(0.7 - PROBE_R, abs=1e-9)


def test_rounded_box_keeps_outer_extent():
    box = Box("rbox", (1.0, 2.0, 3.0), rounding=0.2)
    geom = box.geometry()
    assert geom.getSweptSphereRadius() == pytest.approx(0.2)
    # faces stay where the sharp box faces are
    for axis, half in enumerate((0.5, 1.0, 1.5)):
        p = np.zeros(3)
        p[axis] = half + 1.0
        assert probe_distance(box, p) == pytest.approx(1.0 - PROBE_R, abs=1e-12)
    # corner is rounded: distance to the inner box corner minus rounding
    inner = np.array([0.3, 0.8, 1.3])
    p = inner + 1.0
    assert probe_distance(box, p) == pytest.approx(math.sqrt(3.0) - 0.2 - PROBE_R, abs=1e-12)


def test_rounded_box_distance_is_smooth_around_corner():
    """Sweep a probe along y = 0.5 + c past the x-edge of a rounded unit box.

    The distance must match ``|p - clamp(p, inner)| - rounding - r`` and its
    (finite-difference) gradient must turn by at most the geometric bound
    ``h / (rounding + c)`` per step ``h``; a sharp box turns by ~90 degrees
    within a few steps at the same clearance.
    """
    r_round, r_probe, c, h = 0.1, 0.01, 1e-3, 5e-3
    rounded = Box("r", (1.0, 1.0, 1.0), rounding=r_round)
    sharp = Box("s", (1.0, 1.0, 1.0))
    inner = 0.5 - r_round

    def grad(obst, p, eps=1e-6):
        g = np.zeros(3)
        for k in range(3):
            e = np.zeros(3)
            e[k] = eps
            g[k] = (probe_distance(obst, p + e, r_probe) - probe_distance(obst, p - e, r_probe)) / (2 * eps)
        return g

    xs = np.arange(0.3, 0.7 + 1e-12, h)
    pts = [np.array([x, 0.5 + c, 0.0]) for x in xs]
    for p in pts:
        expected = np.linalg.norm(p - np.clip(p, -inner, inner)) - r_round - r_probe
        assert probe_distance(rounded, p, r_probe) == pytest.approx(expected, abs=1e-9)

    def max_turn(obst):
        gs = [grad(obst, p) for p in pts]
        for g in gs:
            assert np.linalg.norm(g) == pytest.approx(1.0, abs=1e-4)
        return max(
            math.acos(np.clip(np.dot(a, b) / (np.linalg.norm(a) * np.linalg.norm(b)), -1.0, 1.0))
            for a, b in zip(gs[:-1], gs[1:])
        )

    turn_rounded = max_turn(rounded)
    assert turn_rounded <= 1.01 * h / (r_round + c) + 1e-4
    assert max_turn(sharp) > 0.5  # > ~30 degrees in a single step


def test_cylinder_distance_axis_is_local_z():
    cyl = Cylinder("pole", 0.5, 2.0, pose=[1.0, 0.0, 0.0])
    assert probe_distance(cyl, [1.0 + 2.0, 0.0, 0.0]) == pytest.approx(2.0 - 0.5 - PROBE_R, abs=1e-9)
    assert probe_distance(cyl, [1.0, 0.0, 3.0]) == pytest.approx(3.0 - 1.0 - PROBE_R, abs=1e-9)
    # rotate the axis onto world x
    cyl = Cylinder("pole", 0.5, 2.0, pose={"position": [0, 0, 0], "rpy": [0.0, math.pi / 2, 0.0]})
    assert probe_distance(cyl, [3.0, 0.0, 0.0]) == pytest.approx(2.0 - PROBE_R, abs=1e-9)
    assert probe_distance(cyl, [0.0, 0.0, 2.0]) == pytest.approx(1.5 - PROBE_R, abs=1e-9)


def test_capsule_distance():
    cap = Capsule("pill", 0.3, 1.0)  # cylindrical part 1.0, total height 1.6
    assert probe_distance(cap, [0.0, 0.0, 2.0]) == pytest.approx(2.0 - 0.5 - 0.3 - PROBE_R, abs=1e-9)
    assert probe_distance(cap, [1.0, 0.0, 0.2]) == pytest.approx(1.0 - 0.3 - PROBE_R, abs=1e-9)
    cap = Capsule("pill", 0.3, 1.0, pose=([0.0, 0.0, 1.0], [0.0, 0.7071067811865476, 0.0, 0.7071067811865476]))
    assert probe_distance(cap, [2.0, 0.0, 1.0]) == pytest.approx(2.0 - 0.5 - 0.3 - PROBE_R, abs=1e-9)


@pytest.mark.parametrize("suffix", [".stl", ".obj"])
def test_convex_mesh_icosphere_file(tmp_path, suffix):
    import trimesh

    path = tmp_path / f"ico{suffix}"
    trimesh.creation.icosphere(subdivisions=3, radius=0.5).export(path)
    mesh = ConvexMesh("ico", path, pose=[1.0, 2.0, 3.0])
    geom = mesh.geometry()
    assert isinstance(geom, coal.Convex)
    assert geom is not mesh.geometry()  # a new geometry each call
    rng = np.random.default_rng(0)
    for _ in range(5):
        u = rng.normal(size=3)
        u /= np.linalg.norm(u)
        d = probe_distance(mesh, np.array([1.0, 2.0, 3.0]) + 2.0 * u)
        analytic = 2.0 - 0.5 - PROBE_R
        assert analytic - 1e-6 <= d <= analytic + 0.01  # hull lies inside the sphere
    # scale
    big = ConvexMesh("ico2", path, scale=2.0)
    assert probe_distance(big, [3.0, 0.0, 0.0]) == pytest.approx(3.0 - 1.0 - PROBE_R, abs=0.02)


def test_convex_mesh_from_points():
    cube = np.array([[x, y, z] for x in (-0.5, 0.5) for y in (-0.5, 0.5) for z in (-0.5, 0.5)])
    pts = np.vstack([cube, 0.1 * np.random.default_rng(1).normal(size=(20, 3))])  # interior points
    mesh = ConvexMesh.from_points("cube", pts, pose=[0.0, 0.0, 1.0])
    assert len(mesh.vertices) == 8
    assert probe_distance(mesh, [1.5, 0.0, 1.0]) == pytest.approx(1.0 - PROBE_R, abs=1e-6)
    with pytest.raises(ValueError, match="ConvexMesh 'flat': points are degenerate"):
        ConvexMesh.from_points("flat", cube[:4])  # coplanar (x = -0.5)
    with pytest.raises(ValueError, match=">= 4 points"):
        ConvexMesh.from_points("few", cube[:3])


def test_convex_mesh_missing_file(tmp_path):
    missing = tmp_path / "nope.stl"
    with pytest.raises(ValueError, match=re.escape(f"ConvexMesh 'm': mesh file not found: '{missing}'")):
        ConvexMesh("m", missing)


# --------------------------------------------------------------------------
# Validation
# --------------------------------------------------------------------------


@pytest.mark.parametrize(
    "make, message",
    [
        (lambda: Sphere("ball", -0.1), "Sphere 'ball': radius must be > 0, got -0.1"),
        (lambda: Sphere("ball", 0.0), "Sphere 'ball': radius must be > 0, got 0.0"),
        (lambda: Sphere("ball", math.nan), "Sphere 'ball': radius must be finite, got nan"),
        (lambda: Sphere("ball", "1"), "Sphere 'ball': radius must be a number, got '1'"),
        (lambda: Cylinder("c", 0.1, -2.0), "Cylinder 'c': length must be > 0, got -2.0"),
        (lambda: Capsule("c", math.inf, 1.0), "Capsule 'c': radius must be finite, got inf"),
        (lambda: Box("b", (1.0, 0.0, 1.0)), "Box 'b': size entries must be finite and > 0"),
        (lambda: Box("b", (1.0, 1.0)), "Box 'b': size must have 3 entries"),
        (lambda: Box("b", (1.0, 0.1, 1.0), rounding=0.05), "Box 'b': rounding must be < min(size)/2 = 0.05"),
        (lambda: Box("b", (1.0, 1.0, 1.0), rounding=-0.1), "Box 'b': rounding must be >= 0"),
        (lambda: Sphere("", 0.1), "Sphere: name must be a non-empty str"),
        (lambda: Sphere("s", 0.1, color=(1.0, 2.0, 0.0)), "Sphere 's': color must be 3 or 4 numbers in"),
    ],
)
def test_invalid_parameters(make, message):
    with pytest.raises(ObstacleError, match=re.escape(message)):
        make()


def test_color_normalised_to_rgba():
    assert Sphere("s", 0.1, color=(1, 0, 0)).color == (1.0, 0.0, 0.0, 1.0)
    assert Sphere("s", 0.1).color is None


# --------------------------------------------------------------------------
# Scene container and version counters
# --------------------------------------------------------------------------


def test_scene_container():
    a, b = Sphere("a", 0.1), Box("b", (1, 1, 1))
    scene = Scene([a, b])
    assert len(scene) == 2 and scene.names == ["a", "b"]
    assert list(scene) == [a, b] and scene["b"] is b and "a" in scene
    with pytest.raises(ValueError, match="duplicate obstacle name 'a'"):
        scene.add(Sphere("a", 0.2))
    with pytest.raises(KeyError, match=re.escape("no obstacle named 'zz'; known: ['a', 'b']")):
        scene["zz"]
    assert scene.remove("a") is a
    assert scene.names == ["b"]
    with pytest.raises(KeyError):
        scene.remove("a")
    with pytest.raises(TypeError):
        scene.add("not an obstacle")  # type: ignore[arg-type]


def test_set_pose_versions():
    ball = Sphere("ball", 0.1)
    scene = Scene([ball, Box("box", (1, 1, 1))])
    v0, s0 = scene.version, scene.structure_version
    assert scene.changed_since(0) == ["ball", "box"]

    scene.set_pose("ball", [1.0, 2.0, 3.0])
    assert scene.version == v0 + 1
    assert scene.structure_version == s0  # no rebuild needed
    assert scene["ball"] is ball
    np.testing.assert_array_equal(ball.pose.translation, [1.0, 2.0, 3.0])
    assert scene.pose_version["ball"] == scene.version
    assert scene.changed_since(v0) == ["ball"]
    assert probe_distance(ball, [1.0, 2.0, 4.0]) == pytest.approx(1.0 - 0.1 - PROBE_R)

    v1 = scene.version
    scene.set_pose("box", {"position": [0, 0, 1], "rpy": [0, 0, 0.5]})
    assert scene.changed_since(v1) == ["box"]
    assert scene.changed_since(v0) == ["ball", "box"]
    assert scene.changed_since(scene.version) == []

    s1 = scene.structure_version
    scene.add(Capsule("cap", 0.1, 0.2))
    assert scene.structure_version == s1 + 1 and scene.changed_since(scene.version - 1) == ["cap"]
    scene.remove("cap")
    assert scene.structure_version == s1 + 2

    with pytest.raises(ValueError, match="obstacle 'ball' pose contains non-finite values"):
        scene.set_pose("ball", [math.nan, 0, 0])
    with pytest.raises(KeyError):
        scene.set_pose("nope", [0, 0, 0])


# --------------------------------------------------------------------------
# Dict / TOML
# --------------------------------------------------------------------------


def test_load_basic_file():
    scene = Scene.from_file(DATA / "basic.toml")
    assert scene.names == ["ball", "wall", "pole", "pill", "tetra"]
    ball, wall, pole, pill, tetra = scene
    assert isinstance(ball, Sphere) and ball.radius == 0.1 and ball.color == (1.0, 0.0, 0.0, 0.8)
    np.testing.assert_allclose(ball.pose.translation, [0.5, 0.0, 0.4])
    assert isinstance(wall, Box) and wall.size == (0.2, 2.0, 1.0) and wall.rounding == 0.05
    np.testing.assert_allclose(wall.pose.rotation, rot_z(math.pi / 2), atol=1e-12)
    assert isinstance(pole, Cylinder) and (pole.radius, pole.length) == (0.05, 1.5)
    assert isinstance(pill, Capsule)
    np.testing.assert_allclose(pill.pose.rotation @ [0, 0, 1], [1, 0, 0], atol=1e-12)
    assert isinstance(tetra, ConvexMesh) and tetra.path == DATA / "tetra.obj"
    # rotated wall: 2 m long along world x after the 90 deg yaw, 0.2 thick along y
    assert probe_distance(wall, [1.0, 0.1 + 0.5, 0.5]) == pytest.approx(0.5 - PROBE_R, abs=1e-12)
    # scaled tetrahedron (vertices 0, 2 e_i) placed at y = -2: face x + y + z = 2
    d = probe_distance(tetra, [2.0, -2.0 + 2.0, 2.0])
    assert d == pytest.approx((6.0 - 2.0) / math.sqrt(3.0) - PROBE_R, abs=1e-6)


def test_dict_round_trip():
    scene = Scene.from_file(DATA / "basic.toml")
    scene.add(ConvexMesh.from_points("pts", np.eye(3).tolist() + [[0, 0, 0]], scale=0.5))
    d = scene.to_dict()
    again = Scene.from_dict(d)
    assert again.names == scene.names
    d2 = again.to_dict()
    for e1, e2 in zip(d["obstacle"], d2["obstacle"]):
        assert e1.keys() == e2.keys()
        for key in e1:
            if isinstance(e1[key], list):
                np.testing.assert_allclose(e1[key], e2[key], atol=1e-12)
            else:
                assert e1[key] == e2[key]
    for o1, o2 in zip(scene, again):
        assert o1.pose.isApprox(o2.pose, 1e-12)
    # other top-level tables are ignored
    assert len(Scene.from_dict({"robot": {"x": 1}, **d})) == len(scene)
    assert len(Scene.from_dict({})) == 0


def test_relative_mesh_path_in_dict_uses_base_dir():
    d = {"obstacle": [{"type": "mesh", "name": "t", "path": "tetra.obj"}]}
    assert Scene.from_dict(d, base_dir=DATA)["t"].path == DATA / "tetra.obj"


def _line_of(path: Path, needle: str) -> int:
    for i, line in enumerate(path.read_text().splitlines(), start=1):
        if needle in line:
            return i
    raise AssertionError(needle)


def test_unknown_key_reports_key_obstacle_and_line():
    path = DATA / "unknown_key.toml"
    with pytest.raises(SceneFormatError) as info:
        Scene.from_file(path)
    err = info.value
    assert err.line == 23 == _line_of(path, "line 23: unknown key")
    assert err.key == "radiuss" and err.obstacle == "typo" and err.path == path
    msg = str(err)
    assert msg.startswith(f"{path}, line 23: ")
    assert "'typo'" in msg and "unknown key 'radiuss'" in msg and "radius" in msg


def test_wrong_type_reports_line():
    path = DATA / "wrong_type.toml"
    with pytest.raises(SceneFormatError, match=r"line 10: obstacle 'pole' .*key 'radius' must be a number, got string") as info:
        Scene.from_file(path)
    assert info.value.line == 10 and info.value.key == "radius"


def test_missing_key_reports_obstacle_header_line():
    path = DATA / "missing_key.toml"
    with pytest.raises(SceneFormatError, match=r"line 9: obstacle 'crate' .*missing required key 'size'") as info:
        Scene.from_file(path)
    assert info.value.line == 9 and info.value.obstacle == "crate"


def test_syntax_error_reports_line():
    path = DATA / "syntax_error.toml"
    with pytest.raises(SceneFormatError, match=re.escape(f"{path}, line 5: invalid TOML syntax")) as info:
        Scene.from_file(path)
    assert info.value.line == 5


def test_invalid_value_reports_line():
    path = DATA / "bad_value.toml"
    with pytest.raises(SceneFormatError, match=r"line 5: obstacle 'ball' .*radius must be > 0, got -0\.1"):
        Scene.from_file(path)


@pytest.mark.parametrize(
    "body, line, pattern",
    [
        # missing name -> obstacle referred to by entry number, header line
        ('[[obstacle]]\ntype = "sphere"\nradius = 1.0\n', 1, r"obstacle #1: missing required key 'name'"),
        ('[[obstacle]]\nname = "x"\ntype = "cone"\n', 3, r"unknown type 'cone'"),
        ('[[obstacle]]\nname = "x"\ntype = "sphere"\nradius = 1\n\n[[obstacle]]\nname = "x"\n'
         'type = "sphere"\nradius = 1\n', 7, r"obstacle 'x' \(entry #2\): duplicate name"),
        ('[[obstacle]]\nname = "x"\ntype = "sphere"\nradius = 1\nrpy = [0, 0, nan]\n', 5, r"rpy contains non-finite"),
        ('[[obstacle]]\nname = "x"\ntype = "box"\nsize = [1, 1]\n', 4, r"key 'size' must be an array of 3 numbers"),
        ('[[obstacle]]\nname = "x"\ntype = "mesh"\npath = "nope.stl"\n', 4, r"mesh file not found"),
        ('[[obstacle]]\nname = "x"\ntype = "sphere"\nradius = 1\nrpy = [0, 0, 0]\nquaternion = [0, 0, 0, 1]\n',
         6, r"at most one of 'rpy' and 'quaternion'"),
        ('[obstacle]\nname = "x"\n', 1, r"'obstacle' must be an array of tables"),
        # inline array form: falls back to the line of the 'obstacle' key
        ('title = "t"\nobstacle = [\n  {name = "x", type = "sphere", radius = -1},\n]\n', 2, r"radius must be > 0"),
        # sub-table of an obstacle
        ('[[obstacle]]\nname = "x"\ntype = "sphere"\nradius = 1\n[obstacle.extra]\na = 1\n', 5, r"unknown key 'extra'"),
    ],
)
def test_file_errors_with_lines(tmp_path, body, line, pattern):
    path = tmp_path / "scene.toml"
    path.write_text(body)
    with pytest.raises(SceneFormatError, match=pattern) as info:
        Scene.from_file(path)
    assert info.value.line == line
    assert str(info.value).startswith(f"{path}, line {line}: ")


def test_from_dict_errors_have_no_line():
    with pytest.raises(SceneFormatError, match=r"^obstacle 'b' \(entry #1\): unknown key 'radius'") as info:
        Scene.from_dict({"obstacle": [{"type": "box", "name": "b", "size": [1, 1, 1], "radius": 1}]})
    assert info.value.line is None


def test_from_dict_accepts_tuples_and_arrays():
    d = {"obstacle": [{"type": "box", "name": "b", "size": (1, 2, 3), "position": np.array([0.0, 1.0, 0.0])}]}
    box = Scene.from_dict(d)["b"]
    assert box.size == (1.0, 2.0, 3.0)
    np.testing.assert_array_equal(box.pose.translation, [0.0, 1.0, 0.0])
