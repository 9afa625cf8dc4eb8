"""Point clouds sampled from known primitives, for the point-cloud tests (dense surfaces, camera views)."""

from __future__ import annotations

import numpy as np

from ccbf_manip.bench.cloud import surface_samples  # noqa: F401  (re-exported for the tests)
from ccbf_manip.scene import Box, Capsule, Cylinder, Sphere


def random_primitive(rng: np.random.Generator, name: str, centre) -> object:
    """A random box, sphere, cylinder or capsule (random orientation) about ``centre``."""
    import pinocchio as pin

    pose = pin.SE3(pin.exp3(rng.normal(size=3)), np.asarray(centre, dtype=float))
    kind = rng.integers(4)
    if kind == 0:
        return Box(name, size=tuple(rng.uniform(0.06, 0.25, 3)), pose=pose)
    if kind == 1:
        return Sphere(name, radius=float(rng.uniform(0.04, 0.12)), pose=pose)
    if kind == 2:
        return Cylinder(name, radius=float(rng.uniform(0.03, 0.08)), length=float(rng.uniform(0.1, 0.3)), pose=pose)
    return Capsule(name, radius=float(rng.uniform(0.03, 0.07)), length=float(rng.uniform(0.1, 0.25)), pose=pose)
