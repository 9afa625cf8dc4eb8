"""Lower bounds of the signed distance from points to one Coal geometry, vectorised in NumPy.

:func:`local_bound` gives, for a robot geometry, ``f(x) ≤ signed distance(G, x)`` for (k, 3)
points ``x`` in the geometry's frame: exact for spheres, capsules, cylinders and boxes, the largest
face-plane distance for convex polytopes (exact in front of a face, below it near edges and
vertices), ``None`` for other shapes (callers fall back to the bounding capsule). The point-cloud
term ranks candidate voxels with it, and the self filter tests points against it.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import coal
import numpy as np

__all__ = ["DIRECTIONS", "Bound", "hull_planes", "kdop_support", "local_bound", "mul"]

Bound = Callable[[np.ndarray], np.ndarray]


def mul(x: np.ndarray, m: np.ndarray) -> np.ndarray:
    """``x @ m`` for a small (k, j) ``x`` (j = 3 or 6 here) without BLAS.

    OpenBLAS threads small products: (40, 3) @ (3, 300) took 840 µs on the loaded 2-core machine
    against 37 µs for this einsum (which does not call BLAS).
    """
    return np.einsum("ki,im->km", x, m)


def _planes(points: np.ndarray) -> np.ndarray | None:
    """(F, 4) outward face planes [n, offset] (n·x + offset ≤ 0 inside) of the hull of ``points``."""
    from scipy.spatial import ConvexHull, QhullError

    try:
        return np.asarray(ConvexHull(points).equations, dtype=float)
    except (QhullError, ValueError):
        return None


def hull_planes(geometry: Any) -> tuple[np.ndarray, np.ndarray]:
    """(F, 4) face planes and (N, 3) points of a convex geometry (what :func:`local_bound` uses); empty for others."""
    if isinstance(geometry, coal.ConvexBase):
        vertices = np.asarray(geometry.points(), dtype=float).reshape(-1, 3)
        planes = _planes(vertices)
        if planes is not None:
            return np.ascontiguousarray(planes), np.ascontiguousarray(vertices)
    return np.zeros((0, 4)), np.zeros((0, 3))


def local_bound(geometry: Any) -> Bound | None:
    """``f(x) ≤`` signed distance of the points ``x`` (geometry frame) to ``geometry`` (module doc)."""
    inflate = float(geometry.getSweptSphereRadius()) if hasattr(geometry, "getSweptSphereRadius") else 0.0
    if isinstance(geometry, coal.Sphere):
        r = float(geometry.radius) + inflate
        return lambda x: np.sqrt((x * x).sum(axis=1)) - r
    if isinstance(geometry, coal.Capsule):
        r, h = float(geometry.radius) + inflate, float(geometry.halfLength)

        def capsule(x: np.ndarray) -> np.ndarray:
            z = np.clip(x[:, 2], -h, h)
            return np.sqrt(x[:, 0] ** 2 + x[:, 1] ** 2 + (x[:, 2] - z) ** 2) - r

        return capsule
    if isinstance(geometry, coal.Cylinder):
        r, h = float(geometry.radius), float(geometry.halfLength)

        def cylinder(x: np.ndarray) -> np.ndarray:
            rad = np.sqrt(x[:, 0] ** 2 + x[:, 1] ** 2) - r
            ax = np.abs(x[:, 2]) - h
            out = np.sqrt(np.maximum(rad, 0.0) ** 2 + np.maximum(ax, 0.0) ** 2)
            return out + np.minimum(np.maximum(rad, ax), 0.0) - inflate

        return cylinder
    if isinstance(geometry, coal.Box):
        hs = np.asarray(geometry.halfSide, dtype=float)

        def box(x: np.ndarray) -> np.ndarray:
            q = np.abs(x) - hs
            out = np.sqrt((np.maximum(q, 0.0) ** 2).sum(axis=1))
            return out + np.minimum(q.max(axis=1), 0.0) - inflate

        return box
    if isinstance(geometry, coal.ConvexBase):
        planes = _planes(np.asarray(geometry.points(), dtype=float))
        if planes is None:
            return None
        normals, offsets = np.ascontiguousarray(planes[:, :3].T), planes[:, 3]
        vertices = np.asarray(geometry.points(), dtype=float)
        vt = np.ascontiguousarray(vertices.T)
        vv = (vertices * vertices).sum(axis=1)

        def convex(x: np.ndarray) -> np.ndarray:
            # every unit u gives uᵀx − h(u) ≤ signed distance (h: the support function); the face
            # normals are exact in front of a face, u towards x from its nearest vertex is exact
            # where a vertex is nearest and close near an edge
            planes = (mul(x, normals) + offsets).max(axis=1)
            u = x - vertices[np.argmin(vv - 2.0 * mul(x, vt), axis=1)]
            norm = np.sqrt((u * u).sum(axis=1))
            u /= np.where(norm > 0.0, norm, 1.0)[:, None]
            vertex = (u * x).sum(axis=1) - mul(u, vt).max(axis=1)
            return np.maximum(planes, np.where(norm > 0.0, vertex, -np.inf)) - inflate

        return convex
    return None


def _directions(n_spiral: int = 64) -> np.ndarray:
    """The 26 unit directions of a cube's faces, edges and corners and ``n_spiral`` on a Fibonacci sphere."""
    u = np.array([(i, j, k) for i in (-1, 0, 1) for j in (-1, 0, 1) for k in (-1, 0, 1) if (i, j, k) != (0, 0, 0)])
    cube = u / np.linalg.norm(u, axis=1, keepdims=True)
    k = np.arange(n_spiral) + 0.5
    z = 1.0 - 2.0 * k / n_spiral
    phi = np.pi * (1.0 + 5**0.5) * k
    rho = np.sqrt(1.0 - z * z)
    return np.vstack((cube, np.stack((rho * np.cos(phi), rho * np.sin(phi), z), axis=1)))


#: the 90 unit directions of the k-DOP bounds (cube faces, edges, corners; a Fibonacci sphere):
#: (measured choice: docs/pointcloud.md)
DIRECTIONS = _directions()


def kdop_support(geometry: Any) -> np.ndarray:
    """h(u) = max over the geometry of uᵀp for the :data:`DIRECTIONS` u (geometry frame).

    The k-DOP {x : uᵀx ≤ h(u)} contains the geometry, so ``max_u (uᵀx − h(u))`` is below the
    signed distance of x to it: the cheap first test of the point-cloud search. The swept-sphere
    radius is included; shapes without a formula use the corners of Coal's local AABB.
    """
    u = DIRECTIONS
    inflate = float(geometry.getSweptSphereRadius()) if hasattr(geometry, "getSweptSphereRadius") else 0.0
    if isinstance(geometry, coal.Sphere):
        h = np.full(len(u), float(geometry.radius))
    elif isinstance(geometry, coal.Capsule):
        h = float(geometry.radius) + float(geometry.halfLength) * np.abs(u[:, 2])
    elif isinstance(geometry, coal.Cylinder):
        h = float(geometry.radius) * np.hypot(u[:, 0], u[:, 1]) + float(geometry.halfLength) * np.abs(u[:, 2])
    elif isinstance(geometry, coal.Box):
        h = np.abs(u) @ np.asarray(geometry.halfSide, dtype=float)
    else:
        if isinstance(geometry, coal.ConvexBase):
            pts = np.asarray(geometry.points(), dtype=float)
        elif isinstance(geometry, coal.BVHModelBase):
            pts = np.asarray(geometry.vertices(), dtype=float)
        else:
            geometry.computeLocalAABB()
            lo, hi = np.asarray(geometry.aabb_local.min_), np.asarray(geometry.aabb_local.max_)
            pts = np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])])
        if pts.size == 0 or not np.all(np.isfinite(pts)):
            return np.full(len(u), np.inf)
        h = (pts @ u.T).max(axis=0)
    return h + inflate
