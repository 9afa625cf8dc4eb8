"""Exact culling of collision pairs: behaviour, not timing.

Culled and unculled fields must give the same D, ∇D and filtered u to 1e-9; a culled pair
reports a lower bound of its true distance (never more than it is), is flagged, and never
becomes the reported minimum distance or the closest row.
"""

from __future__ import annotations

import math

import coal
import numpy as np
import pinocchio as pin
import pytest

from ccbf_manip.control.filter import CCBFController
from ccbf_manip.field import DistanceField
from ccbf_manip.robot import load_robot
from ccbf_manip.scene import Box, Capsule, Cylinder, Scene, Sphere
from ccbf_manip.terms.collision import CollisionPairs, bounding_capsule
from ccbf_manip.terms.term import KinematicState


@pytest.fixture(scope="module")
def panda():
    return load_robot("panda")


def _obstacle(name: str, rng: np.random.Generator, centre, half: float):
    R = pin.rpy.rpyToMatrix(*rng.uniform(-np.pi, np.pi, 3))
    pose = pin.SE3(R, np.asarray(centre) + rng.uniform(-half, half, 3))
    kind = int(rng.integers(5))
    size = rng.uniform(0.03, 0.12)
    if kind == 0:
        return Sphere(name, size / 2, pose=pose)
    if kind == 1:
        return Box(name, tuple(rng.uniform(0.03, 0.12, 3)), pose=pose)
    if kind == 2:
        return Box(name, (size, size, size), rounding=size / 5, pose=pose)
    if kind == 3:
        return Cylinder(name, size / 3, size, pose=pose)
    return Capsule(name, size / 4, size, pose=pose)


def _scene(rng: np.random.Generator, k: int) -> Scene:
    return Scene([_obstacle(f"obs{i}", rng, [0.0, 0.0, 0.5], 0.8) for i in range(k)])


def _random_q(robot, rng: np.random.Generator) -> np.ndarray:
    return rng.uniform(robot.lower, robot.upper)


# ---------------------------------------------------------------------------- bounds
@pytest.mark.parametrize(
    "geometry",
    [
        coal.Sphere(0.1),
        coal.Box(0.1, 0.3, 0.05),
        coal.Cylinder(0.05, 0.4),
        coal.Capsule(0.04, 0.3),
        coal.Ellipsoid(0.1, 0.05, 0.2),
        coal.Cone(0.1, 0.3),
    ],
    ids=lambda g: type(g).__name__,
)
def test_bounding_capsule_contains_the_shape(geometry):
    """For probe spheres all around, Coal's distance ≥ the distance to the bounding capsule."""
    geometry.setSweptSphereRadius(0.01)
    a, b, r = bounding_capsule(geometry)
    rng = np.random.default_rng(3)
    probe = coal.Sphere(1e-3)
    req, identity = coal.DistanceRequest(), coal.Transform3s()
    for _ in range(300):
        p = rng.normal(0.0, 0.25, 3)
        res = coal.DistanceResult()
        coal.distance(geometry, identity, probe, coal.Transform3s(np.eye(3), p), req, res)
        t = np.clip((p - a) @ (b - a) / max(float((b - a) @ (b - a)), 1e-300), 0.0, 1.0)
        bound = float(np.linalg.norm(p - a - t * (b - a))) - r - 1e-3
        assert bound <= res.min_distance + 1e-9


def test_lower_bounds_never_exceed_coal_distances(panda):
    """Convex hulls (robot), every obstacle kind and self pairs, at random configurations."""
    rng = np.random.default_rng(11)
    pairs = CollisionPairs(panda, _scene(rng, 12), self_collision=True)
    data = panda.model.createData()
    for _ in range(60):
        state = KinematicState.compute(panda.model, data, _random_q(panda, rng))
        lower = pairs.lower_bounds(state)
        d = pairs.pair_distances(state)
        assert np.all(lower <= d), float((lower - d).max())


def test_half_spaces_are_never_culled():
    _a, _b, r = bounding_capsule(coal.Halfspace(np.array([0.0, 0.0, 1.0]), 0.0))
    assert r == math.inf


# ---------------------------------------------------------------------------- culled vs unculled
def _fields(robot, scene, **kw):
    culled = DistanceField(robot, scene, **kw)
    culled.pairs.cull_min_pairs = 0  # cull whatever the number of pairs
    plain = DistanceField(robot, scene, culling=False, **kw)
    return culled, plain


def _agree(robot, scene, rng, samples: int, **kw) -> int:
    """Compare culled/unculled evaluations and filters at ``samples`` random q; returns the
    number of culled rows seen (the comparison must have exercised culling)."""
    fc, fu = _fields(robot, scene, **kw)
    cc, cu = CCBFController(fc), CCBFController(fu)
    n_culled = 0
    for _ in range(samples):
        q = _random_q(robot, rng)
        ud = rng.normal(0.0, 0.5, robot.nv)
        a = fc.evaluate(q, full_jacobian=False)
        b = fu.evaluate(q, full_jacobian=False)
        c = a.culled
        n_culled += int(c.sum())
        assert not b.culled.any()
        # D moves down, by at most h·n_c·e^-cutoff (field.evaluate's docstring)
        assert a.D <= b.D + 1e-15
        assert a.D >= b.D - fc.h * c.sum() * math.exp(-fc.cutoff) - 1e-15
        assert abs(a.D - b.D) <= 1e-9
        np.testing.assert_allclose(a.gradient, b.gradient, rtol=0, atol=1e-9)
        # computed rows are exact; culled rows are lower bounds and carry no gradient row
        np.testing.assert_array_equal(a.values[~c], b.values[~c])
        assert np.all(a.values[c] <= b.values[c])
        assert not np.any(a.computed & c)
        np.testing.assert_array_equal(a.jacobian[c], 0.0)
        assert np.all(np.isnan(a.witnesses[c]))
        # what is shown as a distance is a computed one
        assert a.min_distance == b.min_distance and a.min_label == b.min_label
        assert not c[fc.labels.index(a.min_label)]
        assert not c[int(np.argmin(a.values))] and a.closest == b.closest
        u1, i1 = cc.filter(q, ud)
        u2, i2 = cu.filter(q, ud)
        assert i1.status == i2.status
        np.testing.assert_allclose(u1, u2, rtol=0, atol=1e-9)
    return n_culled


@pytest.mark.parametrize(
    "kw",
    [
        {"self_collision": True},
        {"self_collision": True, "squared": True, "distance_scale": 3.0},
        {"self_collision": False, "joint_limits": False},
    ],
    ids=["self", "squared-scaled", "pairs-only"],
)
def test_culled_and_unculled_agree(panda, kw):
    """3 × 6 scenes × 110 random q (plus the filter at each): D, ∇D, u to 1e-9."""
    rng = np.random.default_rng(20261214)
    seen = 0
    for _ in range(6):
        seen += _agree(panda, _scene(rng, int(rng.integers(3, 25))), rng, 110, **kw)
    assert seen > 0


def test_culling_follows_moving_obstacles(panda):
    rng = np.random.default_rng(5)
    scene = _scene(rng, 15)
    fc, fu = _fields(panda, scene, self_collision=True)
    for _ in range(100):
        name = f"obs{int(rng.integers(15))}"
        scene.set_pose(name, rng.uniform([-0.6, -0.6, 0.0], [0.6, 0.6, 1.0]))
        q = _random_q(panda, rng)
        a, b = fc.evaluate(q, full_jacobian=False), fu.evaluate(q, full_jacobian=False)
        assert abs(a.D - b.D) <= 1e-9 and a.min_distance == b.min_distance
        np.testing.assert_allclose(a.gradient, b.gradient, rtol=0, atol=1e-9)


def test_far_obstacles_are_not_queried(panda):
    """100 obstacles: only a small share of the 1744 pairs goes to Coal, all m rows counted."""
    rng = np.random.default_rng(1)
    scene = Scene([_obstacle(f"o{i}", rng, [0.0, 0.0, 0.5], 1.0) for i in range(100)])
    field = DistanceField(panda, scene, self_collision=True)
    ev = field.evaluate(panda.q0, full_jacobian=False)
    assert field.n_computed < 0.25 * len(field.pairs.labels)
    assert ev.culled.sum() == len(field.pairs.labels) - field.n_computed
    assert field.margin == pytest.approx(field.h * math.log(field.m))
    # full_jacobian=True computes every pair exactly
    full = field.evaluate(panda.q0)
    assert not full.culled.any() and full.computed.all()


def test_default_is_on_and_can_be_turned_off(panda):
    scene = _scene(np.random.default_rng(2), 20)
    assert DistanceField(panda, scene).culling and DistanceField(panda, scene).pairs.culling
    off = DistanceField(panda, scene, culling=False)
    off.pairs.cull_min_pairs = 0
    ev = off.evaluate(panda.q0, full_jacobian=False)
    assert not ev.culled.any() and off.n_computed == len(off.pairs.labels)


@pytest.mark.slow
def test_culled_and_unculled_agree_many_samples(panda):
    rng = np.random.default_rng(99)
    for _ in range(20):
        _agree(panda, _scene(rng, int(rng.integers(3, 60))), rng, 150, self_collision=True)
