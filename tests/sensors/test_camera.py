"""DepthCamera: ray casting against the analytic primitives, noise, dropouts, bad arguments."""

from __future__ import annotations

import coal
import numpy as np
import pinocchio as pin
import pytest
from cloud_helpers import random_primitive

from ccbf_manip import DepthCamera
from ccbf_manip.scene import Box, Cone, ConvexMesh, Scene, Sphere
from ccbf_manip.sensors.camera import look_at


def _surface_distance(obstacles, p):
    req = coal.DistanceRequest()
    best = np.inf
    for o in obstacles:
        M = o.pose
        res = coal.DistanceResult()
        d = coal.distance(o.geometry(), coal.Transform3s(M.rotation, M.translation), coal.Sphere(1e-12),
                          coal.Transform3s(np.eye(3), p), req, res)  # fmt: skip
        best = min(best, d)
    return best


@pytest.mark.parametrize("seed", range(4))
def test_every_return_lies_on_a_primitive_surface(seed):
    rng = np.random.default_rng(seed)
    prims = [random_primitive(rng, f"p{i}", rng.uniform([0.3, -0.3, 0.1], [0.7, 0.3, 0.6])) for i in range(3)]
    prims.append(ConvexMesh.from_points("hull", rng.uniform(-0.05, 0.05, (12, 3)), pose=[0.5, 0.0, 0.9]))
    cam = DepthCamera(look_at([1.8, 0.3, 1.0], [0.5, 0.0, 0.4]), 64, 48, 1.2)
    pts = cam.capture(Scene(prims))
    assert pts.shape[0] > 50
    eye = np.asarray(cam.pose.translation)
    for p in pts[:: max(1, pts.shape[0] // 200)]:
        u = (p - eye) / np.linalg.norm(p - eye)
        # 0.1 mm before the hit the ray is outside every primitive, within 0.1 mm of a surface
        # (measured outside: Coal's EPA depth of a point on a curved surface is not reliable)
        assert 0.0 < _surface_distance(prims, p - 1e-4 * u) <= 1e-4 + 1e-9
        for s in np.linspace(0.05, 0.95, 10):  # free space all along the ray before the hit
            assert _surface_distance(prims, eye + s * (p - eye)) > 0.0


def test_a_sphere_seen_head_on_has_the_right_depth():
    cam = DepthCamera(look_at([0.0, 0.0, 0.0], [1.0, 0.0, 0.0]), 9, 9, 0.2)
    r = cam.ranges(Scene([Sphere("s", radius=0.25, pose=[2.0, 0.0, 0.0])]))
    assert r[4, 4] == pytest.approx(1.75, abs=1e-12)
    assert np.isinf(cam.ranges(Scene([Sphere("s", radius=0.25, pose=[-2.0, 0.0, 0.0])]))).all()  # behind


def test_noise_and_dropout():
    world = Scene([Box("wall", size=(0.1, 4.0, 4.0), pose=[1.0, 0.0, 0.0])])
    eye = look_at([0.0, 0.0, 0.0], [1.0, 0.0, 0.0])
    clean = DepthCamera(eye, 80, 60, 1.0).capture(world)
    noisy = DepthCamera(eye, 80, 60, 1.0, noise=0.01, dropout=0.3, seed=3).capture(world)
    assert clean.shape[0] == 80 * 60
    assert 0.6 < noisy.shape[0] / clean.shape[0] < 0.8
    assert np.std(noisy[:, 0] - 0.95) > 0.005  # depth noise along the rays (the face at x = 0.95)
    np.testing.assert_allclose(clean[:, 0], 0.95, atol=1e-12)
    cam_frame = DepthCamera(eye, 4, 3, 1.0).capture(world, frame="camera")
    np.testing.assert_allclose(cam_frame[:, 2], 0.95, atol=1e-12)  # optical z forward


def test_bad_arguments_are_named():
    eye = pin.SE3.Identity()
    with pytest.raises(ValueError, match="width"):
        DepthCamera(eye, 0, 10, 1.0)
    with pytest.raises(ValueError, match="fov"):
        DepthCamera(eye, 10, 10, 4.0)
    with pytest.raises(ValueError, match="dropout"):
        DepthCamera(eye, 10, 10, 1.0, dropout=1.0)
    with pytest.raises(ValueError, match="noise"):
        DepthCamera(eye, 10, 10, 1.0, noise=-1.0)
    with pytest.raises(ValueError, match="cannot ray-cast obstacle 'c' of type 'cone'"):
        DepthCamera(eye, 10, 10, 1.0).capture(Scene([Cone("c", radius=0.1, length=0.2, pose=[0, 0, 1])]))
