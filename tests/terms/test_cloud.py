"""The point-cloud term: accuracy against the true primitives, the lower bound, culling, exclusions."""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin
import pytest
from cloud_helpers import random_primitive, surface_samples

from ccbf_manip import DepthCamera, DistanceField, load_robot
from ccbf_manip.scene import PointCloud, Scene
from ccbf_manip.sensors.camera import look_at
from ccbf_manip.terms import KinematicState
from ccbf_manip.terms.cloud import EMPTY_DISTANCE, CloudPairs

RES = 0.02


@pytest.fixture(scope="module")
def panda():
    return load_robot("panda")


def _fields(robot, primitives, points):
    truth = DistanceField(robot, Scene(primitives), joint_limits=False, plateau_lift=False)  # F = d
    cloud = DistanceField(robot, Scene([PointCloud("cloud", points, resolution=RES)]), joint_limits=False)
    return truth, cloud


def _row_pairs(truth, cloud, q):
    """Per robot geometry: the true distance to the primitives and the cloud's row distance."""
    t = truth.evaluate(q)
    c = cloud.evaluate(q)
    true_of = {}
    # F = d here (no joint limits, no self pairs, scale 1)
    for label, d in zip(truth.labels, t.values, strict=True):
        geom = label.split(" | ")[0]
        true_of[geom] = min(true_of.get(geom, math.inf), d)
    rows = [(true_of[lab.split(" | ")[0]], d) for lab, d in zip(cloud.labels, c.values, strict=True)]
    return t, c, np.array(rows)


@pytest.mark.parametrize("source", ["surface", "camera"])
def test_cloud_distance_is_within_the_band_of_the_true_one(panda, source):
    """D and every row within resolution + 5 mm of the true primitives', never above by > resolution."""
    rng = np.random.default_rng(7 if source == "surface" else 8)
    errors, d_errors = [], []
    for scene_k in range(4):
        prims = [random_primitive(rng, f"p{i}", rng.uniform([0.3, -0.4, 0.1], [0.7, 0.4, 0.7])) for i in range(3)]
        if source == "surface":
            pts = np.concatenate([surface_samples(p, 8000, rng) for p in prims])
        else:
            cams = [
                DepthCamera(look_at(eye, [0.5, 0.0, 0.4]), 200, 150, 1.0, noise=0.001, dropout=0.02, seed=scene_k)
                for eye in ([1.8, 0.0, 1.0], [0.5, 1.6, 0.9], [0.5, -1.6, 0.9])
            ]
            pts = np.concatenate([cam.capture(Scene(prims)) for cam in cams])
        truth, cloud = _fields(panda, prims, pts)
        for _ in range(5):
            q = pin.randomConfiguration(panda.model)
            t, c, rows = _row_pairs(truth, cloud, q)
            # rows whose true distance matters; a link already inside a primitive is left out: a
            # cloud is the sensed surface, hollow (docs/pointcloud.md, measured: +70 mm there)
            near = (rows[:, 0] < 0.3) & (rows[:, 0] > 0.0)
            errors.append(rows[near, 1] - rows[near, 0])
            if rows[:, 0].min() > 0.0:
                d_errors.append(c.D - t.D)
    err = np.concatenate(errors)
    assert err.size > 50 and len(d_errors) > 10
    # never above the true distance by more than the resolution (camera: + 3σ of its noise)
    slack = 1e-6 if source == "surface" else 0.003
    assert err.max() <= RES + slack, err.max()
    # and within resolution + 5 mm below it
    assert err.min() >= -(RES + 0.005), err.min()
    d_err = np.array(d_errors)
    assert np.all(np.abs(d_err) <= RES + 0.005), d_err


def test_the_lower_bound_against_the_points_themselves(panda):
    """Against the sensed points (not the surface) the row is a certified lower bound within the band."""
    rng = np.random.default_rng(11)
    pts = rng.uniform([0.2, -0.5, 0.0], [0.8, 0.5, 0.8], (3000, 3))
    term = CloudPairs(panda, Scene([PointCloud("cloud", pts, resolution=RES)]))
    data = panda.model.createData()
    gm = panda.collision_model
    gd = pin.GeometryData(gm)
    import coal

    for _ in range(5):
        q = pin.randomConfiguration(panda.model)
        state = KinematicState.compute(panda.model, data, q)
        d = term.evaluate(state).distances
        pin.updateGeometryPlacements(panda.model, data, gm, gd)
        for row, g in enumerate(term.geoms):
            M = gd.oMg[g]
            tf = coal.Transform3s(M.rotation, M.translation)
            # brute force over every point: the distance to the sensed points
            exact = min(
                coal.distance(gm.geometryObjects[g].geometry, tf, coal.Sphere(1e-9),
                              coal.Transform3s(np.eye(3), p), coal.DistanceRequest(), coal.DistanceResult())
                for p in pts[np.argsort(np.linalg.norm(pts - M.translation, axis=1))[:400]]
            )  # fmt: skip
            assert d[row] <= exact + 1e-7
            assert d[row] >= exact - RES - 1e-7
    assert term.uncertified == 0


def test_culling_reports_lower_bounds_and_the_same_D(panda):
    rng = np.random.default_rng(5)
    prims = [random_primitive(rng, "p", [0.5, 0.3, 0.3])]
    pts = surface_samples(prims[0], 5000, rng)
    scene = Scene([PointCloud("cloud", pts, resolution=RES)])
    term = CloudPairs(panda, scene)
    q = panda.q0
    state = KinematicState.compute(panda.model, panda.model.createData(), q)
    full = term.evaluate(state)
    culled = term.evaluate(state, slack=0.05)
    assert culled.culled is not None and culled.culled.any() and culled.n_queried < full.n_queried
    assert np.all(culled.distances <= full.distances + 1e-12)
    keep = ~culled.culled
    np.testing.assert_allclose(culled.distances[keep], full.distances[keep], atol=1e-12)
    with pytest.raises(ValueError, match="culled rows"):
        term.gradients(state, culled, np.flatnonzero(culled.culled))


def test_empty_cloud_rows_are_far_and_flat(panda):
    term = CloudPairs(panda, Scene([PointCloud("cloud", np.zeros((0, 3)))]))
    state = KinematicState.compute(panda.model, panda.model.createData(), panda.q0)
    rec = term.evaluate(state)
    assert np.all(rec.distances == EMPTY_DISTANCE)
    rows = term.gradients(state, rec, np.arange(len(term.labels))).rows
    assert not rows.any()


def test_robot_geometries_option_and_no_cloud(panda):
    term = CloudPairs(panda, Scene([PointCloud("cloud", [[0.5, 0.0, 0.5]])]), robot_geometries=["panda_hand_0"])
    assert term.labels == ["panda_hand_0 | cloud"]
    assert CloudPairs(panda, Scene()).labels == []
    assert CloudPairs(panda, None).labels == []


def test_set_pose_moves_the_cloud_like_moving_its_points(panda):
    rng = np.random.default_rng(2)
    pts = rng.uniform(-0.1, 0.1, (500, 3))
    moved = Scene([PointCloud("c", pts, pose=[0.5, 0.0, 0.5])])
    field = DistanceField(panda, moved, joint_limits=False)
    before = field.evaluate(panda.q0).values.copy()
    moved.set_pose("c", [0.45, 0.1, 0.45])
    after = field.evaluate(panda.q0).values
    same = DistanceField(panda, Scene([PointCloud("c", pts + [0.45, 0.1, 0.45])]), joint_limits=False)
    assert not np.allclose(before, after)
    # the voxel grid lives in the cloud's frame: a moved cloud equals moved points up to the band
    np.testing.assert_allclose(after, same.evaluate(panda.q0).values, atol=RES)


def test_tiny_and_penetrating_clouds_never_raise(panda):
    data = panda.model.createData()
    pin.framesForwardKinematics(panda.model, data, panda.q0)
    hand = np.asarray(data.oMf[panda.model.getFrameId("panda_hand")].translation)
    for pts in ([[0.5, 0.0, 0.5]], [hand], np.vstack([hand + 0.01 * k for k in range(5)])):
        field = DistanceField(panda, Scene([PointCloud("c", pts)]))
        ev = field.evaluate(panda.q0)
        assert np.isfinite(ev.D) and np.isfinite(ev.gradient).all()
        ctrl_ev = field.evaluate(panda.q0, full_jacobian=False)
        assert ctrl_ev.D == pytest.approx(ev.D, abs=1e-9)
    assert ev.min_distance < 0.0  # a point inside the hand: penetration, reported as such
