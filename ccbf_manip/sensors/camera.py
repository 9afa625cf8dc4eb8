"""A synthetic depth camera: ray casting a scene of primitives (the "true world") into a point cloud.

Real ray casting, vectorised over the pixels per obstacle in the obstacle's frame: spheres and
capsules (quadratics), cylinders (quadratic and caps), boxes (slabs; a rounded box is cast as its
outer box) and convex meshes (their face planes). Each pixel keeps its nearest hit; Gaussian depth
noise along the ray and random dropouts (pixels without a return) model a real sensor.

Camera frame: the optical convention (z forward, x right, y down); ``pose`` is world <- camera.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from ..scene.poses import as_se3

__all__ = ["DepthCamera", "look_at"]


def look_at(eye: Any, target: Any, up: Any = (0.0, 0.0, 1.0)) -> np.ndarray:
    """4×4 world <- camera pose of a camera at ``eye`` looking at ``target`` (optical frame)."""
    eye, target, up = (np.asarray(v, dtype=float) for v in (eye, target, up))
    z = target - eye
    if not np.linalg.norm(z) > 0.0:
        raise ValueError("look_at: eye and target coincide")
    z /= np.linalg.norm(z)
    x = np.cross(z, up)
    if np.linalg.norm(x) < 1e-9:  # looking along up
        x = np.cross(z, (1.0, 0.0, 0.0) if abs(z[0]) < 0.9 else (0.0, 1.0, 0.0))
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    H = np.eye(4)
    H[:3, :3] = np.stack((x, y, z), axis=1)
    H[:3, 3] = eye
    return H


def _quadratic_hits(b: np.ndarray, c: np.ndarray | float) -> np.ndarray:
    """Smallest t ≥ 0 of t² + 2bt + c = 0 (unit directions), ``inf`` where there is none."""
    disc = b * b - c
    t = np.full(b.shape, np.inf)
    ok = disc >= 0.0
    root = np.sqrt(np.where(ok, disc, 0.0))
    t1, t2 = -b - root, -b + root
    t = np.where(ok & (t1 >= 0.0), t1, np.where(ok & (t2 >= 0.0), t2, np.inf))
    return t


def _sphere(o: np.ndarray, d: np.ndarray, r: float) -> np.ndarray:
    return _quadratic_hits(d @ o, float(o @ o) - r * r)


def _box(o: np.ndarray, d: np.ndarray, half: np.ndarray) -> np.ndarray:
    with np.errstate(divide="ignore", invalid="ignore"):
        inv = 1.0 / d
        t1, t2 = (-half - o) * inv, (half - o) * inv
    t1 = np.where(np.isnan(t1), -np.inf, t1)
    t2 = np.where(np.isnan(t2), np.inf, t2)
    near = np.minimum(t1, t2).max(axis=1)
    far = np.maximum(t1, t2).min(axis=1)
    hit = (far >= np.maximum(near, 0.0)) & np.isfinite(far)
    return np.where(hit, np.where(near >= 0.0, near, far), np.inf)


def _cylinder(o: np.ndarray, d: np.ndarray, r: float, h: float, caps: bool = True) -> np.ndarray:
    a = d[:, 0] ** 2 + d[:, 1] ** 2
    b = o[0] * d[:, 0] + o[1] * d[:, 1]
    c = o[0] ** 2 + o[1] ** 2 - r * r
    with np.errstate(divide="ignore", invalid="ignore"):
        disc = b * b - a * c
        ok = (disc >= 0.0) & (a > 1e-15)
        root = np.sqrt(np.where(ok, disc, 0.0))
        best = np.full(d.shape[0], np.inf)
        for t in ((-b - root) / a, (-b + root) / a):
            z = o[2] + t * d[:, 2]
            good = ok & (t >= 0.0) & (np.abs(z) <= h)
            best = np.where(good & (t < best), t, best)
        if caps:
            for zc in (-h, h):
                t = (zc - o[2]) / d[:, 2]
                x, y = o[0] + t * d[:, 0], o[1] + t * d[:, 1]
                good = np.isfinite(t) & (t >= 0.0) & (x * x + y * y <= r * r)
                best = np.where(good & (t < best), t, best)
    return best


def _convex(o: np.ndarray, d: np.ndarray, planes: np.ndarray) -> np.ndarray:
    n, off = planes[:, :3], planes[:, 3]
    num = -(n @ o + off)  # n·(o + t d) + off ≤ 0  ⇔  t (n·d) ≤ num
    den = d @ n.T
    with np.errstate(divide="ignore", invalid="ignore"):
        t = num / den
    enter = np.where(den < 0.0, t, -np.inf).max(axis=1)
    leave = np.where(den > 0.0, t, np.inf).min(axis=1)
    outside_parallel = ((den == 0.0) & (num < 0.0)).any(axis=1)
    hit = (leave >= np.maximum(enter, 0.0)) & ~outside_parallel
    return np.where(hit, np.where(enter >= 0.0, enter, leave), np.inf)


class DepthCamera:
    """A pinhole depth camera that ray-casts a :class:`~ccbf_manip.scene.Scene` of primitives.

    Args:
        pose: World <- camera (anything :func:`~ccbf_manip.scene.as_se3` accepts); optical frame.
        width: Pixels across (≥ 1).
        height: Pixels down (≥ 1).
        fov: Horizontal field of view (radians, in (0, π)); square pixels.
        noise: Standard deviation (metres) of the Gaussian depth noise along each ray.
        dropout: Probability in [0, 1) that a pixel returns nothing.
        max_range: Farther hits return nothing (metres).
        seed: Seed of the noise and dropout generator (``None``: fresh entropy).
    """

    def __init__(
        self,
        pose: Any,
        width: int,
        height: int,
        fov: float,
        *,
        noise: float = 0.0,
        dropout: float = 0.0,
        max_range: float = 5.0,
        seed: int | None = None,
    ) -> None:
        for name, v in (("width", width), ("height", height)):
            if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < 1:
                raise ValueError(f"DepthCamera: {name} must be an integer >= 1, got {v!r}")
        if not (np.isfinite(fov) and 0.0 < fov < math.pi):
            raise ValueError(f"DepthCamera: fov must be in (0, pi) radians, got {fov!r}")
        if not (np.isfinite(noise) and noise >= 0.0):
            raise ValueError(f"DepthCamera: noise must be >= 0 (metres), got {noise!r}")
        if not (np.isfinite(dropout) and 0.0 <= dropout < 1.0):
            raise ValueError(f"DepthCamera: dropout must be in [0, 1), got {dropout!r}")
        if not (np.isfinite(max_range) and max_range > 0.0):
            raise ValueError(f"DepthCamera: max_range must be > 0 (metres), got {max_range!r}")
        self.pose = as_se3(pose, what="DepthCamera pose")
        self.width, self.height = int(width), int(height)
        self.fov, self.noise, self.dropout, self.max_range = float(fov), float(noise), float(dropout), float(max_range)
        self.rng = np.random.default_rng(seed)
        f = 0.5 * self.width / math.tan(0.5 * self.fov)
        cols = np.arange(self.width) + 0.5 - 0.5 * self.width
        rows = np.arange(self.height) + 0.5 - 0.5 * self.height
        uu, vv = np.meshgrid(cols, rows)
        rays = np.stack((uu / f, vv / f, np.ones_like(uu)), axis=-1).reshape(-1, 3)
        #: unit ray directions in the camera frame, row-major pixels (height × width, 3)
        self.rays = rays / np.linalg.norm(rays, axis=1, keepdims=True)

    def set_pose(self, pose: Any) -> None:
        """Move the camera (world <- camera)."""
        self.pose = as_se3(pose, what="DepthCamera pose")

    def ranges(self, scene: Any) -> np.ndarray:
        """Noise-free range (metres along each ray) per pixel, (height, width); ``inf``: no hit."""
        R, p = np.asarray(self.pose.rotation), np.asarray(self.pose.translation)
        dirs = self.rays @ R.T
        best = np.full(dirs.shape[0], np.inf)
        for obs in scene:
            Ro, po = np.asarray(obs.pose.rotation), np.asarray(obs.pose.translation)
            o, d = Ro.T @ (p - po), dirs @ Ro  # in the obstacle frame
            best = np.minimum(best, self._cast(obs, o, d))
        best[best > self.max_range] = np.inf
        return best.reshape(self.height, self.width)

    @staticmethod
    def _cast(obs: Any, o: np.ndarray, d: np.ndarray) -> np.ndarray:
        kind = obs.kind
        if kind == "sphere":
            return _sphere(o, d, obs.radius)
        if kind == "box":
            return _box(o, d, 0.5 * np.asarray(obs.size))
        if kind == "cylinder":
            return _cylinder(o, d, obs.radius, 0.5 * obs.length)
        if kind == "capsule":
            h = 0.5 * obs.length
            t = _cylinder(o, d, obs.radius, h, caps=False)
            for zc in (-h, h):
                t = np.minimum(t, _sphere(o - (0.0, 0.0, zc), d, obs.radius))
            return t
        if kind == "mesh":
            planes = getattr(obs, "_camera_planes", None)
            if planes is None:
                from scipy.spatial import ConvexHull

                planes = obs._camera_planes = ConvexHull(obs.vertices).equations
            return _convex(o, d, planes)
        if kind == "points":  # a sensed cloud is not part of the true world
            return np.full(d.shape[0], np.inf)
        raise ValueError(
            f"DepthCamera cannot ray-cast obstacle {obs.name!r} of type {kind!r}; "
            "supported: sphere, box, cylinder, capsule, mesh"
        )

    def capture(self, scene: Any, *, frame: str = "world") -> np.ndarray:
        """One frame: the (N, 3) points the camera returns (noise and dropouts applied).

        ``frame="world"`` (default) or ``"camera"`` (for a :class:`~ccbf_manip.scene.PointCloud`
        whose ``pose`` is the camera's).
        """
        if frame not in ("world", "camera"):
            raise ValueError(f"capture: frame must be 'world' or 'camera', got {frame!r}")
        r = self.ranges(scene).ravel()
        hit = np.isfinite(r)
        if self.dropout > 0.0:
            hit &= self.rng.random(r.size) >= self.dropout
        depth = r[hit]
        if self.noise > 0.0:
            depth = np.maximum(depth + self.rng.normal(0.0, self.noise, depth.size), 0.0)
        pts = self.rays[hit] * depth[:, None]
        if frame == "camera":
            return pts
        return pts @ np.asarray(self.pose.rotation).T + np.asarray(self.pose.translation)
