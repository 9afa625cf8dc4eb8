"""The ``cloud`` demo: a panda whose only knowledge of the world is a depth camera's point cloud.

The true world holds a box sliding across the workspace and a sphere reaching in towards the
hand (a person's arm); two :class:`~ccbf_manip.sensors.DepthCamera` views ray-cast it at 10 Hz,
the :class:`~ccbf_manip.sensors.SelfFilter` removes the robot's own points and
:meth:`Scene.set_points` hands the rest to the filter, which never sees the primitives. The true
distance to them is measured at every step (the demo's safety figure).
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import pinocchio as pin

from ..control.filter import CCBFController
from ..field import DistanceField
from ..nominal import GoalPotential
from ..robot import load_robot
from ..scene.cloud import PointCloud
from ..scene.scene import Scene
from ..scene.shapes import Box, Sphere
from ..sensors.camera import DepthCamera, look_at
from ..sensors.self_filter import SelfFilter

__all__ = ["CloudDemoResult", "move_world", "run_cloud_demo", "true_world"]

#: loop period (s) and camera period (s)
DT, CAMERA_DT = 0.02, 0.1


def _poses(t: float) -> dict[str, list[float]]:
    y = 0.45 * np.cos(0.5 * t)
    reach = min(t / 6.0, 1.0)
    return {"box": [0.55, y, 0.25], "arm": [0.9 - 0.35 * reach, 0.1, 0.75]}


def true_world(t: float = 0.0) -> Scene:
    """The true world at time ``t``: a box sliding along y, a sphere reaching in towards the hand."""
    p = _poses(t)
    return Scene(
        [
            Box("box", size=(0.18, 0.18, 0.18), pose=p["box"], color=(0.85, 0.33, 0.25, 0.35)),
            Sphere("arm", radius=0.08, pose=p["arm"], color=(0.95, 0.75, 0.1, 0.35)),
        ]
    )


def move_world(world: Scene, t: float) -> None:
    """Place the obstacles of :func:`true_world` at time ``t``."""
    for name, pose in _poses(t).items():
        world.set_pose(name, pose)


@dataclass
class CloudDemoResult:
    """What a run of the demo measured."""

    steps: int
    min_true_distance: float
    penetrations: int
    points_per_frame: float
    step_ms: list[float] = field(default_factory=list)
    statuses: set[str] = field(default_factory=set)
    goal_error: float = float("nan")


def run_cloud_demo(
    *, duration: float = 8.0, resolution: float = 0.02, on_step: Callable[..., Any] | None = None
) -> tuple[CloudDemoResult, Scene, Any]:
    """Run the demo headless (``on_step(k, t, q, scene, world)`` after each step, e.g. a viewer).

    Returns the result, the sensed scene (the cloud) and the robot.
    """
    robot = load_robot("panda")
    q = np.array([0.0, -0.3, 0.0, -2.0, 0.0, 1.9, 0.785])
    goal = np.array([0.6, 0.5, 0.0, -1.6, 0.0, 2.1, 0.785])
    cameras = [
        DepthCamera(look_at([1.7, -0.6, 1.1], [0.5, 0.0, 0.4]), 96, 72, 1.1, noise=0.002, dropout=0.02, seed=1),
        DepthCamera(look_at([1.2, 1.4, 1.0], [0.5, 0.0, 0.4]), 96, 72, 1.1, noise=0.002, dropout=0.02, seed=2),
    ]
    self_filter = SelfFilter(robot, padding=0.03)
    scene = Scene([PointCloud("camera", np.zeros((0, 3)), resolution=resolution, color=(0.15, 0.55, 0.95, 1.0))])
    field_ = DistanceField(robot, scene)
    ctrl = CCBFController(field_)
    nominal = GoalPotential(goal, gain=0.5, power=2.0, saturation=1.0, robot=robot)
    steps = round(duration / DT)
    every = max(1, round(CAMERA_DT / DT))
    result = CloudDemoResult(steps, float("inf"), 0, 0.0)
    counts = []
    world = true_world(0.0)
    truth = DistanceField(robot, world, joint_limits=False)
    for k in range(steps):
        t = k * DT
        move_world(world, t)
        if k % every == 0:
            pts = np.concatenate([cam.capture(world) for cam in cameras])
            kept = self_filter(pts, q)
            counts.append(kept.shape[0])
            scene.set_points("camera", kept, stamp=t)
        t0 = time.perf_counter()
        u, info = ctrl.filter(q, nominal(q))
        result.step_ms.append((time.perf_counter() - t0) * 1e3)
        result.statuses.add(str(info.status))
        q = pin.integrate(robot.model, q, u * DT)
        move_world(world, t + DT)
        d = float(truth.pair_distances(q).min())
        result.min_true_distance = min(result.min_true_distance, d)
        result.penetrations += int(d < 0.0)
        if on_step is not None:
            on_step(k, t, q, scene, world)
    result.points_per_frame = float(np.mean(counts)) if counts else 0.0
    result.goal_error = float(np.linalg.norm(pin.difference(robot.model, q, goal)))
    return result, scene, robot
