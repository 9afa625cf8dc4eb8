"""Point clouds sampled from known primitives, for the point-cloud tests (dense surfaces, camera views)."""

from __future__ import annotations

import numpy as np

from ccbf_manip.scene import Box, Capsule, Cylinder, Sphere


def surface_samples(obstacle, n: int, rng: np.random.Generator) -> np.ndarray:
    """``n`` world points uniformly on the surface of a box, sphere, cylinder or capsule."""
    if isinstance(obstacle, Box):
        h = np.asarray(obstacle.size) / 2.0
        area = np.array([h[1] * h[2], h[0] * h[2], h[0] * h[1]])
        axis = rng.choice(3, n, p=area / area.sum())
        pts = rng.uniform(-h, h, (n, 3))
        pts[np.arange(n), axis] = rng.choice([-1.0, 1.0], n) * h[axis]
    elif isinstance(obstacle, Sphere):
        u = rng.normal(size=(n, 3))
        pts = obstacle.radius * u / np.linalg.norm(u, axis=1, keepdims=True)
    elif isinstance(obstacle, (Cylinder, Capsule)):
        r, h = obstacle.radius, obstacle.length / 2.0
        th = rng.uniform(0.0, 2 * np.pi, n)
        side = r * 2 * h if isinstance(obstacle, Cylinder) else 2 * h
        ends = r / 2.0 if isinstance(obstacle, Cylinder) else 2 * r / 2.0
        on_side = rng.random(n) < side / (side + 2 * ends)
        pts = np.stack((r * np.cos(th), r * np.sin(th), rng.uniform(-h, h, n)), axis=1)
        k = ~on_side
        if isinstance(obstacle, Cylinder):
            rad = r * np.sqrt(rng.random(k.sum()))
            pts[k] = np.stack((rad * np.cos(th[k]), rad * np.sin(th[k]), rng.choice([-h, h], k.sum())), axis=1)
        else:
            u = rng.normal(size=(k.sum(), 3))
            u = r * u / np.linalg.norm(u, axis=1, keepdims=True)
            u[:, 2] += np.sign(u[:, 2]) * h
            pts[k] = u
    else:
        raise TypeError(type(obstacle).__name__)
    R, t = np.asarray(obstacle.pose.rotation), np.asarray(obstacle.pose.translation)
    return pts @ R.T + t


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
