"""Tests for :mod:`ccbf_manip.scene.shapes`: geometry (distances to a probe sphere), validation, drawing data."""

from __future__ import annotations

import itertools
import math
import re
from collections.abc import Mapping
from dataclasses import dataclass
from typing import ClassVar

import coal
import numpy as np
import pytest
from scene_helpers import PROBE_R, probe_distance

from ccbf_manip import plots
from ccbf_manip.scene import (
    OBSTACLE_TYPES,
    Box,
    Capsule,
    ConvexMesh,
    Cylinder,
    Obstacle,
    ObstacleError,
    Scene,
    SceneFormatError,
    Sphere,
)
from ccbf_manip.scene.schema import NUMBER, KeyType


def test_obstacle_pose_error_names_obstacle():
    R = np.eye(3)
    R[0, 1] = 0.2
    with pytest.raises(
        ValueError,
        match=re.escape("obstacle 'wall' pose: rotation is not orthonormal (max |RᵀR−I| = 0.2)"),
    ):
        Box("wall", (1.0, 1.0, 1.0), pose=(np.zeros(3), R))


def test_pose_none_is_the_world_frame_for_every_obstacle_type():
    """``pose=None`` (the issue's ``PointCloud(name, points, *, resolution=…, pose=None)``) is identity."""
    from ccbf_manip import PointCloud

    made = [
        Sphere("s", 0.1, pose=None),
        Box("b", (0.1, 0.2, 0.3), pose=None),
        Cylinder("c", 0.1, 0.2, pose=None),
        Capsule("k", 0.1, 0.2, pose=None),
        PointCloud("p", np.zeros((3, 3)), resolution=0.02, pose=None),
    ]
    for ob in made:
        assert np.array_equal(ob.pose.homogeneous, np.eye(4)), ob.name
    assert {type(ob).kind for ob in made} == {"sphere", "box", "cylinder", "capsule", "points"}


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
            for a, b in itertools.pairwise(gs)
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
# Drawing data: outlines and drawing specs come from the shape itself
# --------------------------------------------------------------------------


def _bbox(outline):
    return np.vstack([outline.min(axis=0), outline.max(axis=0)])


def test_outlines_have_the_projected_extent():
    yaw = Box("b", (2.0, 1.0, 0.5), pose={"position": [1.0, 2.0, 3.0], "rpy": [0.0, 0.0, math.pi / 2]})
    np.testing.assert_allclose(_bbox(yaw.outline((0, 1))), [[0.5, 1.0], [1.5, 3.0]], atol=1e-12)
    np.testing.assert_allclose(_bbox(yaw.outline((1, 2))), [[1.0, 2.75], [3.0, 3.25]], atol=1e-12)
    s = Sphere("s", 0.3, pose=[1.0, -1.0, 0.5])
    ring = s.outline((0, 2), samples=32)
    assert ring.shape == (32, 2)
    np.testing.assert_allclose(np.linalg.norm(ring - [1.0, 0.5], axis=1), 0.3, atol=1e-12)
    cyl = Cylinder("c", 0.2, 1.0)
    np.testing.assert_allclose(_bbox(cyl.outline((0, 2))), [[-0.2, -0.5], [0.2, 0.5]], atol=1e-12)
    cap = Capsule("p", 0.2, 1.0)
    np.testing.assert_allclose(_bbox(cap.outline((1, 2))), [[-0.2, -0.7], [0.2, 0.7]], atol=1e-12)
    cube = np.array([[x, y, z] for x in (-0.5, 0.5) for y in (-0.5, 0.5) for z in (-0.5, 0.5)])
    mesh = ConvexMesh.from_points("m", cube, pose=[0.0, 0.0, 2.0])
    out = mesh.outline((0, 2))
    assert len(out) == 4  # a square: the hull of the projected vertices, no duplicates
    np.testing.assert_allclose(_bbox(out), [[-0.5, 1.5], [0.5, 2.5]], atol=1e-12)


def test_drawing_specs():
    assert Sphere("s", 0.3).drawing().primitive == "sphere"
    box = Box("b", (1.0, 2.0, 3.0), rounding=0.1).drawing()
    assert box.primitive == "box" and box.params == {"size": (1.0, 2.0, 3.0), "rounding": 0.1}
    assert Cylinder("c", 0.2, 1.0).drawing().params == {"radius": 0.2, "length": 1.0}
    assert Capsule("p", 0.2, 1.0).drawing().primitive == "capsule"
    cube = np.array([[x, y, z] for x in (0.0, 1.0) for y in (0.0, 1.0) for z in (0.0, 1.0)])
    spec = ConvexMesh.from_points("m", cube).drawing()
    assert (
        spec.primitive == "mesh" and spec.params["vertices"].shape == (8, 3) and spec.params["faces"].shape == (12, 3)
    )


@dataclass(eq=False)
class _Tetra(Obstacle):
    """A test shape written as one class: the regular tetrahedron of circumradius ``size``."""

    kind: ClassVar[str] = "tetra"
    required_keys: ClassVar[tuple[str, ...]] = ("size",)
    key_types: ClassVar[Mapping[str, KeyType]] = {"size": NUMBER}
    size: float

    def _validate(self) -> None:
        self.size = self._positive("size", self.size)

    def surface_points(self, samples: int = 48) -> np.ndarray:
        return self.size * np.array([[1, 1, 1], [1, -1, -1], [-1, 1, -1], [-1, -1, 1]]) / math.sqrt(3.0)

    def geometry(self) -> coal.Convex:
        pts = coal.StdVec_Vec3s()
        pts.extend(list(self.surface_points()))
        tris = coal.StdVec_Triangle()
        tris.extend([coal.Triangle(0, 2, 1), coal.Triangle(0, 1, 3), coal.Triangle(0, 3, 2), coal.Triangle(1, 2, 3)])
        return coal.Convex(pts, tris)

    def _shape_dict(self) -> dict:
        return {"size": self.size}


def test_a_new_shape_is_one_class(monkeypatch):
    """Schema, file loading, outline (plots) and drawing data of a shape the library does not know."""
    monkeypatch.setitem(OBSTACLE_TYPES, "tetra", _Tetra)
    scene = Scene.from_dict({"obstacle": [{"type": "tetra", "name": "t", "size": 0.5, "position": [1.0, 0.0, 0.0]}]})
    t = scene["t"]
    assert isinstance(t, _Tetra) and Scene.from_dict(scene.to_dict())["t"].size == 0.5
    with pytest.raises(SceneFormatError, match=r"key 'size' must be a number, got string"):
        Scene.from_dict({"obstacle": [{"type": "tetra", "name": "t", "size": "big"}]})
    with pytest.raises(SceneFormatError, match=r"unknown key 'radius' for type 'tetra'"):
        Scene.from_dict({"obstacle": [{"type": "tetra", "name": "t", "size": 1.0, "radius": 1.0}]})
    outline = plots.obstacle_outline(t, (0, 1))
    half = 0.5 / math.sqrt(3.0)  # the projection onto xy is the square [1 ± half] × [± half]
    assert len(outline) == 4
    np.testing.assert_allclose(
        _bbox(outline), [[1.0 - half, -half], [1.0 + half, half]], atol=1e-8
    )  # hull rounds to 1e-9
    spec = t.drawing()  # the default: the convex hull of the surface points as a mesh
    assert spec.primitive == "mesh" and spec.params["faces"].shape == (4, 3)
    assert probe_distance(t, [3.0, 0.0, 0.0]) == pytest.approx(2.0 - 0.5 / math.sqrt(3.0) - PROBE_R, abs=1e-9)


# --------------------------------------------------------------------------
# Velocity (a world-frame twist [v; ω])
# --------------------------------------------------------------------------


def test_velocity_defaults_to_zero_and_is_read_only():
    s = Sphere("s", 0.1)
    np.testing.assert_array_equal(s.velocity, np.zeros(6))
    assert "velocity" not in s.to_dict()  # a static obstacle serialises as before
    with pytest.raises(ValueError, match="read-only"):
        s.velocity[0] = 1.0
    b = Box("b", (1, 1, 1), velocity=[0.1, 0.2, 0.3])
    np.testing.assert_array_equal(b.velocity, [0.1, 0.2, 0.3, 0.0, 0.0, 0.0])
    c = Cylinder("c", 0.1, 1.0, velocity=(1, 2, 3, 4, 5, 6))
    np.testing.assert_array_equal(c.velocity, [1, 2, 3, 4, 5, 6])
    assert c.to_dict()["velocity"] == [1.0, 2.0, 3.0, 4.0, 5.0, 6.0]


@pytest.mark.parametrize(
    "velocity, message",
    [
        ([1.0, 2.0], "Sphere 's': velocity must be 3 linear components or a 6-vector twist [v; ω], got shape (2,)"),
        ([0.0, math.nan, 0.0], "Sphere 's': velocity contains non-finite values"),
        ("fast", "Sphere 's': velocity must be 3 linear components or a 6-vector twist [v; ω], got 'fast'"),
    ],
)
def test_invalid_velocity_names_obstacle_and_field(velocity, message):
    with pytest.raises(ObstacleError, match=re.escape(message)) as info:
        Sphere("s", 0.1, velocity=velocity)
    assert info.value.obstacle == "s" and info.value.field == "velocity"
