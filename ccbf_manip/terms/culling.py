"""Exact culling of far collision pairs: bounding capsules, lower bounds d̲ ≤ d, the staged query.

The math and the guarantee (a culled pair has F ≥ min F + cutoff·h) are in docs/terms.md, "Culling".
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

import coal
import numpy as np
import pinocchio as pin

from .term import KinematicState

#: pairs queried first (smallest bounds): they give an upper bound on min F
SEEDS = 4
#: subtracted from every lower bound (rounding of the one-product distance formula)
BOUND_SLACK = 1e-9

__all__ = ["BOUND_SLACK", "SEEDS", "CapsuleBounds", "bounding_capsule", "staged_query"]


def _capsule_of_points(pts: np.ndarray) -> tuple[np.ndarray, np.ndarray, float]:
    """A capsule [a, b], r containing the points (hence their convex hull).

    Axis: the principal direction of the points; r = the largest distance to the axis; the
    segment is shortened as far as every point stays within r of it.
    """
    pts = np.asarray(pts, dtype=float).reshape(-1, 3)
    c = 0.5 * (pts.min(axis=0) + pts.max(axis=0))
    x = pts - c
    if pts.shape[0] < 2 or not np.any(x):
        return c.copy(), c.copy(), 0.0
    u = np.linalg.eigh(x.T @ x)[1][:, -1]
    t = x @ u
    rho = np.linalg.norm(x - t[:, None] * u, axis=1)
    r = float(rho.max())
    reach = np.sqrt(np.maximum(r * r - rho * rho, 0.0))
    t0, t1 = float((t + reach).min()), float((t - reach).max())
    if t0 > t1:  # a sphere is enough: centre on the axis, radius to the farthest point
        tm = 0.5 * (t0 + t1)
        centre = c + tm * u
        return centre, centre.copy(), float(np.linalg.norm(pts - centre, axis=1).max())
    return c + t0 * u, c + t1 * u, r


def bounding_capsule(geometry: Any) -> tuple[np.ndarray, np.ndarray, float]:
    """Segment [a, b] and radius r (geometry frame) of a capsule containing ``geometry``.

    Convex and BVH models: from their vertices; Sphere, Capsule, Cylinder, Box, Ellipsoid:
    analytically; other shapes: the corners of Coal's local AABB; Halfspace and Plane:
    r = ∞ (never culled). The swept-sphere radius (inflation, rounded boxes) is added.
    """
    zero = np.zeros(3)
    inflate = float(geometry.getSweptSphereRadius()) if hasattr(geometry, "getSweptSphereRadius") else 0.0
    if isinstance(geometry, (coal.Halfspace, coal.Plane)):
        return zero, zero.copy(), math.inf
    if isinstance(geometry, coal.Sphere):
        return zero, zero.copy(), float(geometry.radius) + inflate
    if isinstance(geometry, (coal.Capsule, coal.Cylinder)):
        half = np.array([0.0, 0.0, float(geometry.halfLength)])
        return -half, half, float(geometry.radius) + inflate
    if isinstance(geometry, coal.Ellipsoid):
        return zero, zero.copy(), float(np.max(geometry.radii)) + inflate
    if isinstance(geometry, coal.Box):
        hs = np.asarray(geometry.halfSide, dtype=float)
        pts = hs * np.array([[i, j, k] for i in (-1, 1) for j in (-1, 1) for k in (-1, 1)], dtype=float)
    elif isinstance(geometry, coal.ConvexBase):
        pts = np.asarray(geometry.points(), dtype=float)
    elif isinstance(geometry, coal.BVHModelBase):
        pts = np.asarray(geometry.vertices(), dtype=float)
    else:
        geometry.computeLocalAABB()
        box = geometry.aabb_local
        lo, hi = np.asarray(box.min_, dtype=float), np.asarray(box.max_, dtype=float)
        pts = np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])])
    if pts.size == 0 or not np.all(np.isfinite(pts)):
        return zero, zero.copy(), math.inf
    a, b, r = _capsule_of_points(pts)
    return a, b, r + inflate


def staged_query(
    lower: np.ndarray, to_values: Callable[..., np.ndarray], bound: float, slack: float,
    query: Callable[[np.ndarray], np.ndarray],
) -> tuple[np.ndarray, np.ndarray]:  # fmt: skip
    """(d, computed): the staged culled query on lower bounds ``lower`` (docs/terms.md, "Culling").

    ``query(idx)`` gives the distances of the pairs ``idx``. First the :data:`SEEDS` pairs of
    smallest F(d̲): their smallest F, or ``bound`` if lower, is F̄ ≥ min F; then every pair with
    F(d̲) < F̄ + ``slack``; then every pair with d̲ below the smallest computed distance. Pairs
    not queried keep d̲.
    """
    lower_f = to_values(lower)
    d = lower.copy()
    computed = np.zeros(d.size, dtype=bool)

    def run(idx: np.ndarray) -> None:
        if idx.size:
            d[idx] = query(idx)
            computed[idx] = True

    seed = np.argpartition(lower_f, SEEDS - 1)[:SEEDS] if d.size > SEEDS else np.arange(d.size)
    run(seed)
    upper = float(to_values(d[seed], seed).min()) if seed.size else math.inf
    if bound < upper:
        upper = bound
    run(np.flatnonzero(~computed & (lower_f < upper + slack)))
    # the smallest distance reported is a true one
    best = float(d[computed].min()) if computed.any() else math.nan
    if best == best:  # not NaN
        run(np.flatnonzero(~computed & (lower <= best)))
    return d, computed


class CapsuleBounds:
    """Bounding capsules of the robot geometries and bounding spheres of the obstacles of a pair set.

    Built once per pair set; :meth:`place_obstacle` follows a moved obstacle. :meth:`numpy` is
    the NumPy reference of the lower bounds, :attr:`pack` the arguments of the compiled ones.

    Args:
        geometry_model: The pairs' geometry model (robot geometries and obstacles).
        obstacle_ids: Obstacle name → geometry id in ``geometry_model``.
        pairs: The (geometry 1, geometry 2) pairs, robot–obstacle pairs first.
    """

    def __init__(
        self, geometry_model: pin.GeometryModel, obstacle_ids: dict[str, int], pairs: list[tuple[int, int]]
    ) -> None:
        self.geometry_model = geometry_model
        self.obstacle_ids = obstacle_ids
        self.n_pairs = len(pairs)
        gos = geometry_model.geometryObjects
        # every obstacle too: one whose pairs are all excluded (fixed, invariant) still has a slot
        used = {g for pair in pairs for g in pair} | set(obstacle_ids.values())
        caps = {g: bounding_capsule(gos[g].geometry) for g in used}
        # every robot geometry of a pair, in pair order (robot-obstacle block first)
        geoms = list(dict.fromkeys([i for i, _ in pairs] + [j for i, j in pairs if j not in obstacle_ids.values()]))
        slot = {g: k for k, g in enumerate(geoms)}
        joints = sorted({int(gos[g].parentJoint) for g in geoms})
        self._bound_joints = joints
        self._geom_joint = np.array([joints.index(int(gos[g].parentJoint)) for g in geoms], dtype=np.int64)
        ends = np.zeros((len(geoms), 2, 3))
        for k, g in enumerate(geoms):
            a, b, _ = caps[g]
            M = gos[g].placement
            ends[k] = [M.act(a), M.act(b)]
        self._ends_local = ends  # (G, 2, 3) in the parent joint's frame
        self._radius = np.array([caps[g][2] for g in geoms])
        names = list(obstacle_ids)
        self._obstacle_slot = {name: k for k, name in enumerate(names)}
        self._obs_local = [caps[obstacle_ids[n]] for n in names]
        self._obs_centre = np.zeros((len(names), 3))
        # centre (local) and radius r + half-length of each obstacle's bounding sphere
        self._obs_local_centre = np.array([0.5 * (a + b) for a, b, _ in self._obs_local]).reshape(-1, 3)
        self._obs_radius = np.array([r + 0.5 * float(np.linalg.norm(b - a)) for a, b, r in self._obs_local])
        for name in names:
            self.place_obstacle(name)
        # the robot–obstacle pairs come first (build order): a dense (G × K) block of bounds,
        # gathered when some of its pairs are excluded (fixed pairs)
        obstacle_slot = {oid: self._obstacle_slot[n] for n, oid in obstacle_ids.items()}
        self._n_robot_obs = sum(1 for _, j in pairs if j in obstacle_slot)
        n_obs = len(names)
        G = len({i for i, _ in pairs[: self._n_robot_obs]}) if n_obs else 0
        self._block_shape = (G, n_obs)
        # per robot–obstacle pair: its robot geometry's slot and its obstacle's slot
        ro = pairs[: self._n_robot_obs]
        self._ro_geom = np.array([slot[i] for i, _ in ro], dtype=np.int64)
        self._ro_obs = np.array([obstacle_slot[j] for _, j in ro], dtype=np.int64)
        flat = self._ro_geom * n_obs + self._ro_obs
        if not np.all(flat < G * n_obs):
            raise RuntimeError("robot–obstacle pairs must come before the self pairs (culling bounds)")
        self._block_index = None if np.array_equal(flat, np.arange(G * n_obs)) else flat
        self._self_a = np.array([slot[i] for i, _ in pairs[self._n_robot_obs :]], dtype=np.int64)
        self._self_b = np.array([slot[j] for _, j in pairs[self._n_robot_obs :]], dtype=np.int64)
        # r_a + r_b (the capsule half-length of b is added per step) and the rounding slack
        self._self_reach = self._radius[self._self_a] + self._radius[self._self_b] + BOUND_SLACK
        self._ro_reach = self._radius[self._ro_geom] + self._obs_radius[self._ro_obs] + BOUND_SLACK
        #: the arguments of the compiled bounds (coal_results.lower_bounds; the obstacle centres
        #: are updated in place when obstacles move)
        dense = G if self._block_index is None and self._n_robot_obs else -1
        self.pack = (
            np.array(joints, dtype=np.int64), self._geom_joint, np.ascontiguousarray(ends.reshape(-1, 6)),
            self._ro_geom, self._ro_obs, self._obs_centre, self._ro_reach, self._self_a, self._self_b,
            self._self_reach, dense, np.ascontiguousarray(self._radius, dtype=float), self._obs_radius, BOUND_SLACK,
        )  # fmt: skip
        self._obs_cache_stale = True

    def _obstacle_cache(self) -> None:
        """The q-independent parts of the robot × obstacle bounds (NumPy path only)."""
        self._obs_centre_t = np.ascontiguousarray(self._obs_centre.T)
        self._obs_norm2 = (self._obs_centre * self._obs_centre).sum(axis=1)[None, :]
        G = self._block_shape[0]
        self._obs_reach = self._radius[:G, None] + self._obs_radius[None, :] + BOUND_SLACK
        self._obs_cache_stale = False

    def place_obstacle(self, name: str, placement: pin.SE3 | None = None) -> None:
        """World bounding sphere of a (moved) obstacle: centre of its capsule, radius r + half-length.

        ``placement``: the obstacle's new world placement, if the caller has it at hand (else it is
        read from the geometry model).
        """
        k = self._obstacle_slot[name]
        M = (
            placement
            if placement is not None
            else self.geometry_model.geometryObjects[self.obstacle_ids[name]].placement
        )
        self._obs_centre[k] = M.act(self._obs_local_centre[k])
        self._obs_cache_stale = True

    def numpy(self, state: KinematicState) -> np.ndarray:
        """Lower bounds d̲ ≤ d (metres) of every pair in NumPy, from ``data.oMi`` at ``state``.

        The squared point–segment distances of the (robot geometry × obstacle) block come from
        one matrix product, which loses up to ~1e-15·‖c‖² to rounding; ``BOUND_SLACK`` (1e-9 m)
        keeps d̲ ≤ d.
        """
        if self._obs_cache_stale:
            self._obstacle_cache()
        oMi = state.data.oMi
        H = np.array([oMi[j].homogeneous for j in self._bound_joints])[self._geom_joint]
        # ends (G, 2, 3) = R·ends_local + p, written as a batched product (faster than einsum here)
        ends = np.matmul(self._ends_local, H[:, :3, :3].transpose(0, 2, 1)) + H[:, None, :3, 3]
        a = ends[:, 0]
        e = ends[:, 1] - a
        ee = (e * e).sum(axis=1)
        ae = (a * e).sum(axis=1)
        inv = self._inv_len2(ee)
        G, K = self._block_shape
        if K:
            ce = e[:G] @ self._obs_centre_t  # (G, K)
            ca = a[:G] @ self._obs_centre_t
            ce -= ae[:G, None]  # cᵀe − aᵀe
            t = ce * inv[:G, None]
            np.minimum(np.maximum(t, 0.0, out=t), 1.0, out=t)
            d2 = self._obs_norm2 - 2.0 * ca
            d2 += ((a[:G] * a[:G]).sum(axis=1))[:, None]
            d2 -= t * (2.0 * ce - t * ee[:G, None])
            np.maximum(d2, 0.0, out=d2)
            block = np.sqrt(d2, out=d2)
            block -= self._obs_reach[:G]
            block = block.ravel() if self._block_index is None else block.ravel()[self._block_index]
            if not self._self_a.size:
                return block
        ia, ib = self._self_a, self._self_b
        w = a[ib] + 0.5 * e[ib] - a[ia]
        t = (w * e[ia]).sum(axis=1) * inv[ia]
        np.minimum(np.maximum(t, 0.0, out=t), 1.0, out=t)
        x = w - t[:, None] * e[ia]
        self_lb = np.sqrt((x * x).sum(axis=1)) - self._self_reach - 0.5 * np.sqrt(ee[ib])
        return np.concatenate((block, self_lb)) if K else self_lb

    @staticmethod
    def _inv_len2(ee: np.ndarray) -> np.ndarray:
        """1/‖e‖² (0 for a point: t = 0)."""
        inv = np.zeros_like(ee)
        np.divide(1.0, ee, out=inv, where=ee > 0.0)
        return inv
