"""Contract test of the point-cloud term: its rows against central differences, in a field and alone."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
from contract.test_terms import check_contract

from ccbf_manip import DistanceField, load_robot
from ccbf_manip.scene import Box, PointCloud, Scene, Sphere
from ccbf_manip.terms.cloud import CloudPairs


def _box_surface(size, n, rng):
    h = np.asarray(size) / 2.0
    pts = rng.uniform(-h, h, (n, 3))
    axis = rng.integers(0, 3, n)
    pts[np.arange(n), axis] = rng.choice([-1.0, 1.0], n) * h[axis]
    return pts


@pytest.fixture(scope="module")
def panda():
    return load_robot("panda")


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_cloud_rows_match_finite_differences(panda, seed):
    rng = np.random.default_rng(seed)
    pts = _box_surface((0.2, 0.3, 0.2), 6000, rng) + [0.45, -0.15, 0.35]
    scene = Scene([PointCloud("cloud", pts, resolution=0.02), Sphere("ball", radius=0.05, pose=[0.3, 0.3, 0.6])])
    term = CloudPairs(panda, scene, tolerance=1e-10)
    assert len(term.labels) == 16 and all(label.endswith("| cloud") for label in term.labels)
    assert [e.label for e in term.excluded] == ["panda_link0_0 | cloud"]  # fixed to the world
    # Pinocchio's own generator, seeded: unseeded, one random q in ~300 put a witness switch inside
    # the FD step (a far fingertip-voxel row, 1.5e-5 off against atol 1e-6) and the test flaked
    pin.seed(seed)
    q = pin.randomConfiguration(panda.model) if seed else panda.q0
    check_contract(term, panda.model, q, atol=1e-6)


def test_the_field_follows_set_points_without_rebuilding(panda):
    rng = np.random.default_rng(3)
    scene = Scene([PointCloud("cloud", np.zeros((0, 3))), Box("crate", size=(0.2, 0.2, 0.2), pose=[0.6, 0.4, 0.2])])
    field = DistanceField(panda, scene)
    labels = list(field.labels)
    far = field.evaluate(panda.q0)
    near_pts = _box_surface((0.2, 0.3, 0.2), 5000, rng) + [0.45, -0.15, 0.35]
    scene.set_points("cloud", near_pts, stamp=1.5)
    near = field.evaluate(panda.q0)
    assert field.labels == labels  # same rows: nothing rebuilt
    assert scene["cloud"].stamp == 1.5 and scene["cloud"].revision == 2
    assert near.D < far.D
    truth = DistanceField(panda, Scene([Box("c", size=(0.2, 0.3, 0.2), pose=[0.45, -0.15, 0.35])]))
    d_true = truth.evaluate(panda.q0).min_distance
    assert d_true - 0.02 - 1e-9 <= near.min_distance <= d_true + 1e-9
    # culled evaluation (the controller's path) agrees on D up to the culling bound
    fast = field.evaluate(panda.q0, full_jacobian=False)
    assert fast.D == pytest.approx(near.D, abs=1e-9)
    np.testing.assert_allclose(fast.gradient, near.gradient, atol=1e-6)
