"""Tests for :mod:`ccbf_manip.io.scene_file` (through :meth:`Scene.from_file` / :meth:`Scene.from_dict`)."""

from __future__ import annotations

import math
import re
from pathlib import Path

import numpy as np
import pytest
from scene_helpers import DATA, PROBE_R, probe_distance, rot_z

from ccbf_manip.scene import Box, Capsule, ConvexMesh, Cylinder, Scene, SceneFormatError, Sphere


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
    scene.add(ConvexMesh.from_points("pts", [*np.eye(3).tolist(), [0, 0, 0]], scale=0.5))
    d = scene.to_dict()
    again = Scene.from_dict(d)
    assert again.names == scene.names
    d2 = again.to_dict()
    for e1, e2 in zip(d["obstacle"], d2["obstacle"], strict=False):
        assert e1.keys() == e2.keys()
        for key in e1:
            if isinstance(e1[key], list):
                np.testing.assert_allclose(e1[key], e2[key], atol=1e-12)
            else:
                assert e1[key] == e2[key]
    for o1, o2 in zip(scene, again, strict=False):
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
    with pytest.raises(
        SceneFormatError, match=r"line 10: obstacle 'pole' .*key 'radius' must be a number, got string"
    ) as info:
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
        ('[[obstacle]]\nname = "x"\ntype = "torus"\n', 3, r"unknown type 'torus'"),
        (
            '[[obstacle]]\nname = "x"\ntype = "sphere"\nradius = 1\n\n[[obstacle]]\nname = "x"\n'
            'type = "sphere"\nradius = 1\n',
            7,
            r"obstacle 'x' \(entry #2\): duplicate name",
        ),
        ('[[obstacle]]\nname = "x"\ntype = "sphere"\nradius = 1\nrpy = [0, 0, nan]\n', 5, r"rpy contains non-finite"),
        ('[[obstacle]]\nname = "x"\ntype = "box"\nsize = [1, 1]\n', 4, r"key 'size' must be an array of 3 numbers"),
        ('[[obstacle]]\nname = "x"\ntype = "mesh"\npath = "nope.stl"\n', 4, r"mesh file not found"),
        (
            '[[obstacle]]\nname = "x"\ntype = "sphere"\nradius = 1\nrpy = [0, 0, 0]\nquaternion = [0, 0, 0, 1]\n',
            6,
            r"at most one of 'rpy' and 'quaternion'",
        ),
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


def test_velocity_in_a_file(tmp_path):
    path = tmp_path / "scene.toml"
    path.write_text(
        '[[obstacle]]\ntype = "sphere"\nname = "ball"\nradius = 0.06\nvelocity = [0.0, -0.6, 0.0]\n\n'
        '[[obstacle]]\ntype = "box"\nname = "belt"\nsize = [1, 1, 1]\nvelocity = [0.2, 0, 0, 0, 0, 0.1]\n\n'
        '[[obstacle]]\ntype = "box"\nname = "still"\nsize = [1, 1, 1]\n'
    )
    scene = Scene.from_file(path)
    np.testing.assert_array_equal(scene["ball"].velocity, [0.0, -0.6, 0.0, 0.0, 0.0, 0.0])
    np.testing.assert_array_equal(scene["belt"].velocity, [0.2, 0.0, 0.0, 0.0, 0.0, 0.1])
    np.testing.assert_array_equal(scene["still"].velocity, np.zeros(6))
    again = Scene.from_dict(scene.to_dict())
    for name in scene.names:
        np.testing.assert_array_equal(again[name].velocity, scene[name].velocity)


@pytest.mark.parametrize(
    "value, pattern",
    [
        ("[1.0, 2.0]", r"key 'velocity' must be an array of 3 or 6 numbers, got array \[1\.0, 2\.0\]"),
        ('"fast"', r"key 'velocity' must be an array of 3 or 6 numbers, got string 'fast'"),
        ("[0.0, nan, 0.0]", r"velocity contains non-finite values"),
    ],
)
def test_bad_velocity_in_a_file_reports_key_and_line(tmp_path, value, pattern):
    path = tmp_path / "scene.toml"
    path.write_text(f'[[obstacle]]\ntype = "sphere"\nname = "ball"\n\nvelocity = {value}\nradius = 0.1\n')
    with pytest.raises(SceneFormatError, match=rf"line 5: obstacle 'ball' \(entry #1\): {pattern}") as info:
        Scene.from_file(path)
    assert info.value.line == 5 and info.value.key == "velocity" and info.value.obstacle == "ball"
