"""Moving obstacles: obstacle twists and ∂F/∂t of collision pairs (math: docs/terms.md, "Time derivative")."""

from __future__ import annotations

from typing import Any

import numpy as np

from ._common import ValueMap, _cross

__all__ = ["ObstacleMotion"]


class ObstacleMotion:
    """The world twists of a pair set's obstacles, and the ∂F/∂t they cause.

    Args:
        scene: The scene (``None``: no obstacle).
        obstacle_names: Obstacle names in the order of the pairs' obstacle indices.
        pair_obstacle: Per pair, the index of its obstacle (geometry 2) or −1 for a self pair.
    """

    def __init__(self, scene: Any, obstacle_names: list[str], pair_obstacle: np.ndarray) -> None:
        self.scene = scene
        self.obstacle_names = obstacle_names
        self.pair_obstacle = pair_obstacle
        self._twist_cache: tuple[Any, np.ndarray | None] | None = None
        self._origin_cache: tuple[Any, np.ndarray] | None = None

    def twists(self) -> tuple[np.ndarray, np.ndarray] | None:
        """World twists [v; ω] (n_obstacles × 6) and frame origins c (n_obstacles × 3), or ``None`` at rest."""
        if self.scene is None or not self.obstacle_names:
            return None
        # twists re-read only when they can have changed (scene.velocity_version; scenes without
        # it: on every change), origins when poses changed (A/B in one process, filter median:
        # K = 100 obstacles 810 → 761 µs, K = 300 1378 → 1261 µs, for the cache per version)
        scene = self.scene
        velocity_key = getattr(scene, "velocity_version", None)
        pose_key = getattr(scene, "version", None)
        if velocity_key is None:
            velocity_key = pose_key
        cached = self._twist_cache
        if cached is None or velocity_key is None or cached[0] != velocity_key:
            read = np.array([scene[name].velocity for name in self.obstacle_names], dtype=float)
            cached = self._twist_cache = (velocity_key, read if read.any() else None)
            self._origin_cache = None
        twists = cached[1]
        if twists is None:
            return None
        origins = self._origin_cache
        if origins is None or pose_key is None or origins[0] != pose_key:
            points = np.array([scene[name].pose.translation for name in self.obstacle_names], dtype=float)
            origins = self._origin_cache = (pose_key, points)
        return twists, origins[1]

    def time_derivative(
        self, idx: np.ndarray, d: np.ndarray, n: np.ndarray, witnesses: np.ndarray, to_values: ValueMap
    ) -> np.ndarray | None:
        """∂F/∂t of the pairs ``idx`` (distances ``d``, normals ``n``, witnesses k × 2 × 3); ``None`` at rest.

        ∂d/∂t = nᵀ(v + ω × (p₂ − c)) for a robot–obstacle pair, 0 for a self pair.
        """
        moving = self.twists()
        if moving is None or idx.size == 0:
            return None
        out = np.zeros(idx.size)
        twists, origins = moving
        obs = self.pair_obstacle[idx]
        sel = np.flatnonzero(obs >= 0)
        if not sel.size:
            return out
        o = obs[sel]
        point_velocity = twists[o, :3] + _cross(twists[o, 3:], witnesses[sel, 1] - origins[o])
        dd = (n[sel] * point_velocity).sum(axis=1)
        out[sel] = to_values.scale_rows(dd, d[sel], idx[sel])
        return out
