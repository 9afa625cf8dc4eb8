"""Geometry helpers of the shapes: the drawing spec, convex hulls, mesh loading, circle samples."""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ..exceptions import ObstacleError

__all__ = ["DrawingSpec", "circle", "convex_hull", "hull_2d", "load_vertices", "rings"]


@dataclass(frozen=True)
class DrawingSpec:
    """What a drawing backend needs to draw a shape, in the obstacle's local frame.

    ``primitive`` is ``"sphere"`` (params ``radius``), ``"box"`` (``size``, ``rounding``),
    ``"cylinder"`` or ``"capsule"`` (``radius``, ``length``; axis = local z, coal's
    conventions) or ``"mesh"`` (``vertices`` (N, 3), ``faces`` (M, 3) triangles). A backend
    draws an unknown primitive from :meth:`Obstacle.surface_points` instead.
    """

    primitive: str
    params: Mapping[str, Any]


def hull_2d(points: np.ndarray) -> np.ndarray:
    """2-D convex hull (Andrew's monotone chain), counter-clockwise."""
    pts = sorted(set(map(tuple, np.round(points, 9))))
    if len(pts) <= 2:
        return np.array(pts)

    def cross(o: Any, a: Any, b: Any) -> float:
        return float((a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0]))

    lower: list[Any] = []
    upper: list[Any] = []
    for p in pts:
        while len(lower) >= 2 and cross(lower[-2], lower[-1], p) <= 0:
            lower.pop()
        lower.append(p)
    for p in reversed(pts):
        while len(upper) >= 2 and cross(upper[-2], upper[-1], p) <= 0:
            upper.pop()
        upper.append(p)
    return np.array(lower[:-1] + upper[:-1])


def circle(samples: int) -> np.ndarray:
    """(samples, 2) unit circle, counter-clockwise from angle 0 (endpoint excluded)."""
    th = np.linspace(0.0, 2 * np.pi, samples, endpoint=False)
    return np.stack([np.cos(th), np.sin(th)], 1)


def rings(radius: float, half: float, samples: int) -> np.ndarray:
    """Two circles of ``radius`` in the planes z = ±half."""
    ring = np.hstack([circle(samples) * radius, np.zeros((samples, 1))])
    offset = np.array([0.0, 0.0, half])
    return np.vstack([ring + offset, ring - offset])


def convex_hull(
    points: np.ndarray, fail: Callable[[str, str], ObstacleError], field_name: str
) -> tuple[np.ndarray, np.ndarray]:
    """Convex hull (vertices, triangles) of an (N, 3) point set.

    Degenerate (flat) input is rejected *before* reaching qhull: coal's own
    ``Convex.convexHull`` segfaults on coplanar points and trimesh silently
    returns a broken hull.
    """
    import trimesh  # local import: heavy

    if points.ndim != 2 or points.shape[1] != 3:
        raise fail(field_name, f"points must have shape (N, 3), got {points.shape}")
    if not np.all(np.isfinite(points)):
        raise fail(field_name, "points contain non-finite values")
    if points.shape[0] < 4:
        raise fail(field_name, f"a convex hull needs >= 4 points, got {points.shape[0]}")
    centred = points - points.mean(axis=0)
    sv = np.linalg.svd(centred, compute_uv=False)
    if sv[0] == 0.0 or sv[-1] <= 1e-9 * sv[0]:
        raise fail(field_name, "points are degenerate (all coplanar or collinear); the convex hull has no volume")
    try:
        hull = trimesh.convex.convex_hull(points)
    except Exception as exc:  # qhull errors
        raise fail(field_name, f"convex hull computation failed: {exc}") from None
    vertices = np.ascontiguousarray(hull.vertices, dtype=float)
    faces = np.ascontiguousarray(hull.faces, dtype=np.int64)
    if len(faces) < 4:
        raise fail(field_name, "convex hull is degenerate")
    return vertices, faces


def load_vertices(path: Path, fail: Callable[[str, str], ObstacleError]) -> np.ndarray:
    """The vertices (N, 3) of a mesh file readable by trimesh; ``fail(field, message)`` builds the error."""
    import trimesh  # local import: heavy

    if not path.is_file():
        raise fail("path", f"mesh file not found: '{path}'")
    try:
        mesh: Any = trimesh.load(str(path), force="mesh")
        vertices = np.asarray(mesh.vertices, dtype=float)
    except Exception as exc:
        raise fail("path", f"cannot load mesh '{path}': {exc}") from None
    if vertices.size == 0:
        raise fail("path", f"mesh '{path}' has no vertices")
    return vertices
