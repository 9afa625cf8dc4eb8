"""Exact culling of far collision pairs (issue 10): bounding capsules, lower bounds, and the
staged Coal queries of :class:`~ccbf_manip.terms.collision.CollisionPairs` (see that module's
docstring, "Culling", for the math and the guarantee)."""

from __future__ import annotations

import math
from typing import Any

import coal
import numpy as np
import pinocchio as pin

from . import coal_results
from .term import KinematicState

#: pairs queried first (smallest bounds): they give an upper bound on min F
_SEED = 4
#: subtracted from every lower bound (rounding of the one-product distance formula)
BOUND_SLACK = 1e-9

__all__ = ["BOUND_SLACK", "CullingMixin", "bounding_capsule"]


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


class CullingMixin:
    """Bounding-capsule lower bounds and culled queries of :class:`CollisionPairs` (a part of it)."""

    # attributes and methods of CollisionPairs used here (declared for the type checker)
    geometry_model: pin.GeometryModel
    geometry_data: pin.GeometryData
    obstacle_ids: dict[str, int]
    _to_values: Any
    _checked_query: Any
    results: Any
    labels: list[str]
    squared: bool
    distance_scale: float
    culled: np.ndarray
    n_computed: int

    def _build_bounds(self, robot_ids: list[int], pairs: list[tuple[int, int]]) -> None:
        """Bounding capsules of the robot geometries (in their joint frames) and bounding
        spheres of the obstacles (in the world), once per build (see module doc)."""
        gos = self.geometry_model.geometryObjects
        # every obstacle too: one whose pairs are all excluded (fixed, invariant) still has a slot
        used = {g for pair in pairs for g in pair} | set(self.obstacle_ids.values())
        caps = {g: bounding_capsule(gos[g].geometry) for g in used}
        # every robot geometry of a pair, in pair order (robot-obstacle block first)
        geoms = list(
            dict.fromkeys([i for i, _ in pairs] + [j for i, j in pairs if j not in self.obstacle_ids.values()])
        )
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
        names = list(self.obstacle_ids)
        self._obstacle_slot = {name: k for k, name in enumerate(names)}
        self._obs_local = [caps[self.obstacle_ids[n]] for n in names]
        self._obs_centre = np.zeros((len(names), 3))
        # centre (local) and radius r + half-length of each obstacle's bounding sphere
        self._obs_local_centre = np.array([0.5 * (a + b) for a, b, _ in self._obs_local]).reshape(-1, 3)
        self._obs_radius = np.array([r + 0.5 * float(np.linalg.norm(b - a)) for a, b, r in self._obs_local])
        for name in names:
            self._place_obstacle_bound(name)
        # the robot–obstacle pairs come first (build order): a dense (G × K) block of bounds,
        # gathered when some of its pairs are excluded (fixed pairs)
        obstacle_slot = {oid: self._obstacle_slot[n] for n, oid in self.obstacle_ids.items()}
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
        #: the arguments of the compiled bounds (coal_results.lower_bounds; _obs_centre is
        #: updated in place when obstacles move)
        dense = G if self._block_index is None and self._n_robot_obs else -1
        self._bound_pack = (
            np.array(joints, dtype=np.int64), self._geom_joint, np.ascontiguousarray(ends.reshape(-1, 6)),
            self._ro_geom, self._ro_obs, self._obs_centre, self._ro_reach, self._self_a, self._self_b,
            self._self_reach, dense, np.ascontiguousarray(self._radius, dtype=float), self._obs_radius, BOUND_SLACK,
        )  # fmt: skip
        self._refresh_obstacle_cache()

    def _refresh_obstacle_cache(self) -> None:
        """Mark the q-independent parts of the robot × obstacle bounds stale (obstacles moved)."""
        self._obs_cache_stale = True

    def _obstacle_cache(self) -> None:
        """Rebuild them (NumPy path only: the compiled kernel reads the centres directly)."""
        self._obs_centre_t = np.ascontiguousarray(self._obs_centre.T)
        self._obs_norm2 = (self._obs_centre * self._obs_centre).sum(axis=1)[None, :]
        G = self._block_shape[0]
        self._obs_reach = self._radius[:G, None] + self._obs_radius[None, :] + BOUND_SLACK
        self._obs_cache_stale = False

    def _place_obstacle_bound(self, name: str) -> None:
        """World bounding sphere of an obstacle (centre of its capsule, radius r + half-length)."""
        k = self._obstacle_slot[name]
        M = self.geometry_model.geometryObjects[self.obstacle_ids[name]].placement
        self._obs_centre[k] = M.act(self._obs_local_centre[k])

    def lower_bounds(self, state: KinematicState) -> np.ndarray:
        """Lower bounds d̲ ≤ d (metres) of every pair from the bounding capsules (module doc).

        Needs ``data.oMi`` at ``state`` (forward kinematics); no Coal query. Computed by the
        compiled kernel when it is available (:func:`.coal_results.lower_bounds`: the direct
        point–segment distance, one pass over the pairs), else by :meth:`lower_bounds_numpy`;
        they agree to 1e-12 m (tests/test_terms_coal_results.py), far inside ``BOUND_SLACK``.
        """
        use = getattr(self, "_kernel_ok", None)
        if use is False or not coal_results.has_kernel():
            return self.lower_bounds_numpy(state)
        out = np.empty(self._n_robot_obs + self._self_a.size)
        coal_results.lower_bounds(state.data, self._bound_pack, out)
        if use is None:  # first call: check the kernel against NumPy (as coal_results checks its reader)
            ref = self.lower_bounds_numpy(state)
            self._kernel_ok = bool(np.allclose(out, ref, rtol=0.0, atol=1e-12))
            if not self._kernel_ok:
                coal_results.warn_fallback("lower_bounds")
                return ref
        return out

    def lower_bounds_numpy(self, state: KinematicState) -> np.ndarray:
        """:meth:`lower_bounds` in NumPy (the reference, and the path without the compiled kernel).

        The squared point–segment distances of the (robot geometry × obstacle) block come from
        one matrix product, ‖c − a − t e‖² = ‖c‖² − 2cᵀa + ‖a‖² − 2t(cᵀe − aᵀe) + t²‖e‖², which loses up
        to ~1e-15·‖c‖² to rounding; ``BOUND_SLACK`` (1e-9 m) is subtracted to keep d̲ ≤ d.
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

    def _culled_distances(self, state: KinematicState, bound: float, slack: float) -> np.ndarray:
        pin.updateGeometryPlacements(state.model, state.data, self.geometry_model, self.geometry_data)
        d = self._kernel_culled_distances(state, bound, slack)
        return d if d is not None else self._staged_distances(state, bound, slack)

    def _kernel_culled_distances(self, state: KinematicState, bound: float, slack: float) -> np.ndarray | None:
        """:meth:`_staged_distances` in one compiled call (:func:`.coal_results.culled_query`), or
        ``None`` (no kernel, bounds not verified yet, or a failed Coal query: the caller's path
        retries it)."""
        results = self.results
        if not (results.compiled and not results.fallback and getattr(self, "_kernel_ok", None)):
            return None
        if getattr(self, "pair_scale", None) is not None:  # the kernel knows one scale only
            return None
        n = len(self.labels)
        d, computed = np.empty(n), np.empty(n, dtype=bool)
        scale = self.distance_scale
        n_queried, failed = coal_results.culled_query(
            self.geometry_model, self.geometry_data, state.data, self._bound_pack, self.squared, scale, bound, slack,
            _SEED, d, computed, results.table,
        )  # fmt: skip
        if failed:
            return None
        self.culled = ~computed
        self.n_computed = n_queried
        return d

    def _staged_distances(self, state: KinematicState, bound: float, slack: float) -> np.ndarray:
        """The staged queries (module doc) with NumPy and :meth:`_query` (placements updated)."""
        lower = self.lower_bounds(state)
        lower_f = self._to_values(lower)
        d = lower.copy()
        computed = np.zeros(d.size, dtype=bool)
        # the pairs of the smallest bounds first: they give an upper bound on min F
        seed = np.argpartition(lower_f, _SEED - 1)[:_SEED] if d.size > _SEED else np.arange(d.size)
        self._query(seed, d, computed)
        upper = float(self._to_values(d[seed], seed).min())
        if bound < upper:
            upper = bound
        self._query(np.flatnonzero(~computed & (lower_f < upper + slack)), d, computed)
        # the smallest distance reported is a true one
        best = float(d[computed].min())
        if best == best:  # not NaN
            self._query(np.flatnonzero(~computed & (lower <= best)), d, computed)
        self.culled = ~computed
        self.n_computed = int(computed.sum())
        return d

    def _query(self, idx: np.ndarray, d: np.ndarray, computed: np.ndarray) -> None:
        """Coal distances of the pairs ``idx`` only (:meth:`CollisionPairs._checked_query`)."""
        if not idx.size:
            return
        d[idx] = self._checked_query(idx)
        computed[idx] = True
