"""Safety with sensed obstacles only: driven towards goals behind primitives it knows only as a camera
cloud (self-filtered), the panda keeps the true distance (to the primitives) above −resolution and
never penetrates. 3 scenes by default, 20 behind --runslow."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
from cloud_helpers import random_primitive

import ccbf_manip as cm
from ccbf_manip.scene import PointCloud, Scene
from ccbf_manip.sensors.camera import look_at

RES = 0.02


def _hand(robot, q):
    data = robot.model.createData()
    pin.framesForwardKinematics(robot.model, data, q)
    return np.asarray(data.oMf[robot.model.getFrameId("panda_hand")].translation)


def _scene(robot, seed):
    """A start, a goal and one primitive across the hand's straight path between them."""
    rng = np.random.default_rng(seed)
    model = robot.model
    while True:
        q0 = pin.randomConfiguration(model)
        q1 = pin.randomConfiguration(model)
        mid = _hand(robot, pin.interpolate(model, q0, q1, 0.5))
        if mid[2] < 0.15 or np.linalg.norm(mid[:2]) < 0.3:
            continue
        prim = random_primitive(rng, "obstacle", mid)
        truth = cm.DistanceField(robot, Scene([prim]), joint_limits=False)
        if min(truth.pair_distances(q0).min(), truth.pair_distances(q1).min()) > 0.1:
            return q0, q1, prim, truth


def _run(robot, seed, steps=150):
    q0, q1, prim, truth = _scene(robot, seed)
    world = Scene([prim])
    cams = [
        cm.DepthCamera(
            look_at(eye, np.asarray(prim.pose.translation)), 120, 90, 1.0, noise=0.001, dropout=0.02, seed=seed
        )
        for eye in ([1.8, 0.0, 1.2], [0.2, 1.7, 1.0], [0.2, -1.7, 1.0])
    ]
    filt = cm.SelfFilter(robot, padding=0.02)
    scene = Scene([PointCloud("camera", np.zeros((0, 3)), resolution=RES)])
    field = cm.DistanceField(robot, scene)
    ctrl = cm.CCBFController(field)
    nominal = cm.GoalPotential(q1, gain=0.5, power=2.0, saturation=1.0, robot=robot)
    q, worst, dt = q0.copy(), np.inf, 0.02
    for k in range(steps):
        if k % 5 == 0:  # the camera at 10 Hz of a 50 Hz loop
            scene.set_points("camera", filt(np.concatenate([c.capture(world) for c in cams]), q), stamp=k * dt)
        u, info = ctrl.filter(q, nominal(q))
        q = pin.integrate(robot.model, q, u * dt)
        worst = min(worst, float(truth.pair_distances(q).min()))
    return worst


@pytest.fixture(scope="module")
def panda():
    return cm.load_robot("panda")


def _sweep(robot, seeds):
    worst = np.array([_run(robot, s) for s in seeds])
    assert np.all(worst >= -RES), worst
    assert int((worst < 0.0).sum()) == 0, worst
    return worst


def test_no_penetration_with_a_sensed_obstacle(panda):
    _sweep(panda, range(3))


@pytest.mark.slow
def test_no_penetration_across_twenty_scenes(panda):
    _sweep(panda, range(100, 120))


@pytest.mark.slow
def test_memory_is_flat_over_set_points_and_filter_cycles(panda):
    """3000 set_points + filter cycles (20 k-point frames): resident memory flat after warm-up."""
    import psutil

    from ccbf_manip.bench.cloud import primitives, surface_cloud

    rng = np.random.default_rng(0)
    frames = [surface_cloud(primitives(), 20000, rng) for _ in range(4)]
    scene = Scene([PointCloud("camera", frames[0], resolution=RES)])
    ctrl = cm.CCBFController(cm.DistanceField(panda, scene))
    proc = psutil.Process()
    rss = []
    for k in range(3000):
        scene.set_points("camera", frames[k % 4], stamp=k)
        ctrl.filter(panda.q0, np.zeros(panda.nv))
        if k % 100 == 99:
            rss.append(proc.memory_info().rss)
    growth = (rss[-1] - rss[2]) / 2**20
    assert growth < 8.0, f"resident memory grew by {growth:.1f} MiB"
