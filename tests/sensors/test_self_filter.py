"""Self filter: the robot's own points go, the world's stay."""

from __future__ import annotations

import coal
import numpy as np
import pinocchio as pin
import pytest
from cloud_helpers import surface_samples

from ccbf_manip import SelfFilter, load_robot, self_filter
from ccbf_manip.scene import Box


@pytest.fixture(scope="module")
def panda():
    return load_robot("panda")


def _robot_points(robot, q, n_per=200, rng=None):
    """Points on the robot's collision geometry (hull vertices and box surfaces) at q."""
    rng = rng or np.random.default_rng(0)
    data = robot.model.createData()
    pin.forwardKinematics(robot.model, data, q)
    gd = pin.GeometryData(robot.collision_model)
    pin.updateGeometryPlacements(robot.model, data, robot.collision_model, gd)
    out = []
    for go, M in zip(robot.collision_model.geometryObjects, gd.oMg, strict=True):
        g = go.geometry
        if hasattr(g, "points"):
            local = np.asarray(g.points())
        else:
            local = surface_samples(Box("b", size=tuple(2 * np.asarray(g.halfSide))), n_per, rng)
        out.append(local @ np.asarray(M.rotation).T + np.asarray(M.translation))
    return np.concatenate(out)


@pytest.mark.parametrize("seed", range(3))
def test_own_points_removed_world_points_kept(panda, seed):
    rng = np.random.default_rng(seed)
    q = pin.randomConfiguration(panda.model)
    own = _robot_points(panda, q, rng=rng)
    world = rng.uniform([-1, -1, 0], [1, 1, 1.2], (4000, 3))
    f = SelfFilter(panda, padding=0.02)
    on = f.mask(np.vstack([own, world]), q)
    assert on[: own.shape[0]].all()  # every point on the robot goes
    removed = world[on[own.shape[0] :]]
    kept = world[~on[own.shape[0] :]]
    assert removed.shape[0] > 0
    dist = _robot_distance(panda, q)
    assert all(dist(p) <= 0.02 + 0.03 for p in removed)  # near the robot (hull-bound slack at edges)
    near_kept = kept[np.argsort([dist(p) for p in kept[:1500]])[:100]]
    assert all(dist(p) > 0.02 - 1e-9 for p in near_kept)  # nothing farther than the padding goes
    np.testing.assert_array_equal(self_filter(world, panda, q, padding=0.02), kept)


def _robot_distance(robot, q):
    """Exact distance (Coal) of a point to the robot's collision geometry at q."""
    data = robot.model.createData()
    pin.forwardKinematics(robot.model, data, q)
    gm = robot.collision_model
    gd = pin.GeometryData(gm)
    pin.updateGeometryPlacements(robot.model, data, gm, gd)
    tfs = [coal.Transform3s(M.rotation, M.translation) for M in gd.oMg]
    req, ball = coal.DistanceRequest(), coal.Sphere(1e-9)

    def dist(p):
        return min(
            coal.distance(go.geometry, tf, ball, coal.Transform3s(np.eye(3), p), req, coal.DistanceResult())
            for go, tf in zip(gm.geometryObjects, tfs, strict=True)
        )

    return dist


def test_padding_is_checked(panda):
    with pytest.raises(ValueError, match="padding"):
        SelfFilter(panda, padding=-0.1)
