"""Tests for :mod:`ccbf_manip.scene.scene`: the container and its version counters."""

from __future__ import annotations

import math
import re

import numpy as np
import pytest
from scene_helpers import PROBE_R, probe_distance

from ccbf_manip.scene import Box, Capsule, ObstacleError, Scene, Sphere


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


def test_set_pose_with_velocity_and_set_velocity():
    scene = Scene([Sphere("ball", 0.1), Box("box", (1, 1, 1))])
    ball = scene["ball"]
    v0 = scene.version
    scene.set_pose("ball", [1.0, 0.0, 0.0], velocity=[0.0, -0.6, 0.0])
    np.testing.assert_array_equal(ball.velocity, [0.0, -0.6, 0.0, 0.0, 0.0, 0.0])
    assert scene.version == v0 + 1 and scene.changed_since(v0) == ["ball"]
    scene.set_pose("ball", [1.0, -0.1, 0.0])  # velocity=None keeps the twist
    np.testing.assert_array_equal(ball.velocity, [0.0, -0.6, 0.0, 0.0, 0.0, 0.0])
    scene.set_pose("ball", [1.0, -0.1, 0.0], velocity=np.arange(6.0))
    np.testing.assert_array_equal(ball.velocity, np.arange(6.0))

    v1 = scene.version
    scene.set_velocity("box", [0.1, 0.0, 0.0], angular=[0.0, 0.0, 0.5])
    np.testing.assert_array_equal(scene["box"].velocity, [0.1, 0.0, 0.0, 0.0, 0.0, 0.5])
    assert scene.version == v1 + 1 and scene.changed_since(v1) == []  # the pose did not change
    scene.set_velocity("box", (0.0, 0.0, 0.0))
    np.testing.assert_array_equal(scene["box"].velocity, np.zeros(6))


def test_bad_velocity_changes_nothing_and_names_obstacle():
    scene = Scene([Sphere("ball", 0.1, pose=[0.5, 0.0, 0.0])])
    v0 = scene.version
    with pytest.raises(ObstacleError, match=re.escape("obstacle 'ball' velocity must be 3 linear components")) as info:
        scene.set_pose("ball", [1.0, 0.0, 0.0], velocity=[1.0, 2.0, 3.0, 4.0])
    assert info.value.obstacle == "ball" and info.value.field == "velocity"
    np.testing.assert_array_equal(scene["ball"].pose.translation, [0.5, 0.0, 0.0])  # pose unchanged too
    with pytest.raises(ObstacleError, match=re.escape("obstacle 'ball' velocity: linear must have shape (3,)")):
        scene.set_velocity("ball", [1.0, 2.0])
    with pytest.raises(ObstacleError, match=re.escape("obstacle 'ball' velocity: angular contains non-finite values")):
        scene.set_velocity("ball", [1.0, 2.0, 3.0], angular=[0.0, math.inf, 0.0])
    with pytest.raises(KeyError):
        scene.set_velocity("nope", [0.0, 0.0, 0.0])
    assert scene.version == v0
    np.testing.assert_array_equal(scene["ball"].velocity, np.zeros(6))
