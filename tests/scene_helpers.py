"""Helpers shared by the scene and scene-file tests."""

from __future__ import annotations

from pathlib import Path

import coal
import numpy as np
import pinocchio as pin

DATA = Path(__file__).parent / "data" / "scenes"
PROBE_R = 0.1  # radius of the probe sphere used in distance queries


def probe_distance(obstacle, point, radius: float = PROBE_R) -> float:
    """coal distance between ``obstacle`` and a small sphere centred at ``point``."""
    req, res = coal.DistanceRequest(), coal.DistanceResult()
    probe = coal.Sphere(radius)
    tf = coal.Transform3s(np.eye(3), np.asarray(point, dtype=float))
    return coal.distance(obstacle.geometry(), obstacle.transform(), probe, tf, req, res)


def rot_z(angle: float) -> np.ndarray:
    return np.asarray(pin.rpy.rpyToMatrix(0.0, 0.0, angle))
