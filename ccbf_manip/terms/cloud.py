"""Robot–point-cloud terms: F = s·d of each robot geometry to each cloud's voxel spheres.

One row per (moving robot geometry, :class:`~ccbf_manip.scene.cloud.PointCloud`): d is the Coal
distance of the geometry to the nearest voxel sphere, found exactly by a k-d tree search bounded
with spheres covering the geometry, so d ≤ the distance to the sensed points ≤ d + resolution.
The gradient is the collision pairs' one, through the witness points and the kinematic Jacobians;
culling skips the Coal queries of geometries whose cover-sphere bound proves them negligible.
Derivation and measurements: docs/pointcloud.md.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import TYPE_CHECKING, Any

import coal
import numpy as np
import pinocchio as pin

from . import coal_results
from ._common import EPA_MIN_TOLERANCE, ExcludedPair, ValueMap, _cross
from .culling import BOUND_SLACK, bounding_capsule, staged_query
from .exclusion import relative_support
from .pairset import _select_geometries, mimic_map, support_masks
from .point_bounds import DIRECTIONS, kdop_support, local_bound
from .term import KinematicState, StatefulMethods, TermRows, TermValues

if TYPE_CHECKING:
    from ..robot import Robot

__all__ = ["EMPTY_DISTANCE", "CloudPairs", "point_segment_distances"]

#: The distance (metres) reported for a cloud with no points: far enough to weigh nothing in D.
EMPTY_DISTANCE = 10.0
#: Bounds within this (metres) of the best distance are not queried: ties of voxels on a grid
#: in front of a flat face, whose bound is exact (point_bounds.py).
TIE = 1e-9
#: Coal queries per row at most; beyond, the row reports the certified lower bound.
MAX_QUERIES = 48
#: voxel spheres queried per compiled batch (one row's probes)
PROBES = 4


_EYE = np.eye(3)
_DIRS_T = np.ascontiguousarray(DIRECTIONS.T)
_DIRS26_T = np.ascontiguousarray(DIRECTIONS[:26].T)


def point_segment_distances(points: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Distances of (k, 3) ``points`` to the segment [a, b]."""
    e = b - a
    ee = float(e @ e)
    x = points - a
    t = np.clip(x @ e / ee, 0.0, 1.0) if ee > 0.0 else np.zeros(points.shape[0])
    r = x - t[:, None] * e
    return np.sqrt((r * r).sum(axis=1))


class CloudPairs(StatefulMethods):
    """Robot geometries × point clouds of a scene (a :class:`~.term.Term`; module doc).

    Args:
        robot: The robot.
        scene: The scene; its :class:`~ccbf_manip.scene.cloud.PointCloud` obstacles are the clouds.
        squared: F = s·d|d| instead of F = s·d.
        distance_scale: s.
        robot_geometries: Indices or names of the robot geometries to use (default: all).
        tolerance: Coal's GJK tolerance (EPA: at least 1e-6).
        culling: Skip the Coal queries of rows whose cover-sphere bound proves them negligible.

    Attributes:
        excluded: Rows left out: robot geometries no joint moves (their distance to a cloud
            changes only when the cloud does, never with q).
        uncertified: Rows reported at their certified lower bound because the search stopped
            at :data:`MAX_QUERIES` (a count over the term's life).
    """

    geometric = True
    sparse = True
    cullable = True

    def __init__(
        self,
        robot: Robot,
        scene: Any = None,
        *,
        squared: bool = False,
        distance_scale: float = 1.0,
        robot_geometries: Sequence[int | str] | None = None,
        tolerance: float = 1e-10,
        culling: bool = True,
    ) -> None:
        self.robot = robot
        self.scene = scene
        self.culling = bool(culling)
        self.value_map = ValueMap(bool(squared), float(distance_scale), None)
        self.request = coal.DistanceRequest()
        self.request.gjk_tolerance = float(tolerance)
        self.request.epa_tolerance = max(float(tolerance), EPA_MIN_TOLERANCE)
        self.coincident = 1e3 * float(tolerance)
        self._geom_sel = robot_geometries
        self.mimic = mimic_map(robot.model)
        self._masks = support_masks(robot.model)
        self.uncertified = 0
        self._spheres: dict[float, coal.Sphere] = {}
        self._calls = 0
        self.build()

    def build(self) -> None:
        """(Re)build the rows from the scene's clouds."""
        scene = self.scene
        self.clouds = [o for o in scene if getattr(o, "kind", "") == "points"] if scene is not None else []
        gm = self.robot.collision_model
        gos = gm.geometryObjects
        sel = _select_geometries(self.robot, self._geom_sel)
        joints = np.array([[gos[g].parentJoint, 0] for g in sel], dtype=int).reshape(-1, 2)
        support = relative_support(self._masks, joints)
        moving = [g for g, s in zip(sel, support, strict=True) if np.any(s != 0)]
        self.excluded = [
            ExcludedPair(f"{gos[g].name} | {c.name}", math.nan, "fixed")
            for c in self.clouds
            for g in sel
            if g not in moving
        ]
        self.geoms = moving
        self._geometry = [gos[g].geometry for g in moving]
        self._local = [local_bound(gos[g].geometry) for g in moving]
        self._support = np.array([kdop_support(gos[g].geometry) for g in moving]).reshape(-1, len(DIRECTIONS))
        caps = [bounding_capsule(gos[g].geometry) for g in moving]
        self._cap_a = np.array([a for a, _, _ in caps]).reshape(-1, 3)
        self._cap_b = np.array([b for _, b, _ in caps]).reshape(-1, 3)
        self._cap_r = np.array([r for _, _, r in caps])
        mask_of = dict(zip(sel, support, strict=True))
        G = len(moving)
        self.pairs = [(k, c) for c in range(len(self.clouds)) for k in range(G)]
        self.labels = [f"{gos[self.geoms[k]].name} | {self.clouds[c].name}" for k, c in self.pairs]
        self.pair_masks = np.array([mask_of[self.geoms[k]] for k, _ in self.pairs]).reshape(
            len(self.pairs), self._masks.shape[1]
        )
        self._build_probes(gos)
        self._scene_structure = getattr(scene, "structure_version", 0)
        n = len(self.pairs)
        self._w = np.zeros((n, 2, 3))
        self._normal = np.zeros((n, 3))
        self._calls += 1
        self._last_values = self._last_rows = None

    def _build_probes(self, gos: Any) -> None:
        """The term's geometry model: the moving robot geometries, then :data:`PROBES` voxel spheres per row.

        With the compiled kernels, a batch of voxel spheres is placed on a row's probes and queried
        in one call (1.3 µs per Coal query against 56 µs through the Python bindings, measured on
        the panda's convex links).
        """
        G = len(self.geoms)
        model = pin.GeometryModel()
        for g in self.geoms:
            model.addGeometryObject(gos[g])
        self._native = coal_results.has_kernel() and bool(self.pairs)
        if self._native:
            for p, (k, c) in enumerate(self.pairs):
                sphere = coal.Sphere(self.clouds[c].radius)
                for j in range(PROBES):
                    model.addGeometryObject(pin.GeometryObject(f"probe {p} {j}", 0, pin.SE3.Identity(), sphere))
                    model.addCollisionPair(pin.CollisionPair(k, G + p * PROBES + j))
        self.geometry_model = model
        self.geometry_data = pin.GeometryData(model)
        for req in self.geometry_data.distanceRequests:
            req.gjk_tolerance = self.request.gjk_tolerance
            req.epa_tolerance = self.request.epa_tolerance
        self._table = np.zeros((len(model.collisionPairs), coal_results.COLUMNS))

    def sync(self) -> bool:
        """Rebuild when the scene's obstacles were replaced (new points need nothing: module doc)."""
        if self.scene is None or getattr(self.scene, "structure_version", 0) == self._scene_structure:
            return False
        self.build()
        return True

    # ------------------------------------------------------------------ distances
    def _place(self) -> None:
        """World rotations, origins and bounding-capsule ends of the robot geometries (placements updated)."""
        oMg = self.geometry_data.oMg
        H = np.array([oMg[k].homogeneous for k in range(len(self.geoms))]).reshape(-1, 4, 4)
        self._R, self._t = H[:, :3, :3], H[:, :3, 3]
        self._A = np.einsum("ijk,ik->ij", self._R, self._cap_a) + self._t
        self._B = np.einsum("ijk,ik->ij", self._R, self._cap_b) + self._t

    def lower_bounds(self, state: KinematicState) -> np.ndarray:
        """d̲ ≤ d of every row (metres): the bounding capsule against the clouds' block spheres."""
        pin.updateGeometryPlacements(state.model, state.data, self.geometry_model, self.geometry_data)
        self._place()
        return self._lower_bounds()

    def _lower_bounds(self) -> np.ndarray:
        G = len(self.geoms)
        lower = np.full(len(self.pairs), EMPTY_DISTANCE)
        self._block_lb: list[np.ndarray | None] = []
        e = self._B - self._A
        ee = (e * e).sum(axis=1)
        inv = np.divide(1.0, ee, out=np.zeros_like(ee), where=ee > 0.0)
        for c, cloud in enumerate(self.clouds):
            blocks = cloud.world_blocks()
            if not blocks.shape[0] or not G:
                self._block_lb.append(None)
                continue
            # (G, B): capsule axis to block centre, minus the capsule, block and voxel radii
            x = blocks[None, :, :] - self._A[:, None, :]
            t = np.clip(np.einsum("gbi,gi->gb", x, e) * inv[:, None], 0.0, 1.0)
            r = x - t[:, :, None] * e[:, None, :]
            L = np.sqrt((r * r).sum(axis=2)) - (
                self._cap_r[:, None] + cloud.block_radius[None, :] + cloud.radius + BOUND_SLACK
            )
            self._block_lb.append(L)
            lower[c * G : (c + 1) * G] = L.min(axis=1)
        return lower

    def _local_x(self, k: int, centres: np.ndarray) -> np.ndarray:
        """``centres`` (world) in geometry ``k``'s frame."""
        return (centres - self._t[k]) @ self._R[k]

    def _coarse(self, k: int, x: np.ndarray, rho: float) -> np.ndarray:
        """The 26-direction k-DOP bound of geometry ``k`` to voxel spheres at local ``x`` (cheap, ≤ the fine one's target)."""
        return (x @ _DIRS26_T - self._support[k, :26]).max(axis=1) - rho

    def _fine(self, k: int, x: np.ndarray, rho: float) -> np.ndarray:
        """The geometry's own bound (point_bounds.local_bound) or the 90-direction k-DOP one."""
        local = self._local[k]
        if local is not None:
            return local(x) - rho
        return (x @ _DIRS_T - self._support[k]).max(axis=1) - rho

    def _keep(self, p: int, d: float, w1: np.ndarray, w2: np.ndarray, normal: np.ndarray) -> None:
        if d < self._best[p]:
            self._best[p] = d
            self._w[p, 0] = w1
            self._w[p, 1] = w2
            self._normal[p] = normal

    def _coal(self, p: int, centres: np.ndarray, rho: float) -> None:
        """Coal distances of row ``p``'s geometry to the voxel spheres at ``centres`` (at most PROBES); best kept."""
        if self._native:
            base = len(self.geoms) + p * PROBES
            oMg = self.geometry_data.oMg
            for j in range(centres.shape[0]):
                oMg[base + j].translation = centres[j]
            idx = np.arange(p * PROBES, p * PROBES + centres.shape[0], dtype=np.int64)
            coal_results.query(self.geometry_model, self.geometry_data, idx, self._table)
            rows = self._table[idx]
            j = int(np.argmin(rows[:, 0]))
            self._keep(p, float(rows[j, 0]), rows[j, 1:4], rows[j, 4:7], rows[j, 7:10])
            return
        k = self.pairs[p][0]
        sphere = self._spheres.get(rho)
        if sphere is None:
            sphere = self._spheres[rho] = coal.Sphere(rho)
        tf = coal.Transform3s(self._R[k], self._t[k])
        for x in centres:
            res = coal.DistanceResult()
            coal.distance(self._geometry[k], tf, sphere, coal.Transform3s(_EYE, x), self.request, res)
            self._keep(p, float(res.min_distance), res.getNearestPoint1(), res.getNearestPoint2(), res.normal)

    def _query(self, idx: np.ndarray) -> np.ndarray:
        """Exact distances of the rows ``idx`` (witnesses kept for :meth:`gradients`; docs/pointcloud.md).

        Per row: the voxel of smallest bound in the block of smallest bound gives, by a Coal query,
        an upper bound d₀; every block whose bound is below it is expanded, its voxels bounded by
        the geometry's own bound (point_bounds.py), and queried in increasing order of that bound
        until it reaches the best distance.
        """
        out = np.empty(idx.size)
        G = len(self.geoms)
        self._best = np.full(len(self.pairs), math.inf)
        for c, cloud in enumerate(self.clouds):
            sel = np.flatnonzero((idx >= c * G) & (idx < (c + 1) * G))
            if not sel.size:
                continue
            rows = idx[sel]
            L = self._block_lb[c]
            if L is None:  # no points: far, constant
                k = rows - c * G
                self._w[rows, 0] = self._t[k]
                self._w[rows, 1] = self._t[k] + (0.0, 0.0, EMPTY_DISTANCE)
                self._normal[rows] = (0.0, 0.0, 1.0)
                out[sel] = EMPTY_DISTANCE
                continue
            for i, p in zip(sel.tolist(), rows.tolist(), strict=True):
                out[i] = self._search(p, p - c * G, cloud, L[p - c * G])
        return out

    def _search(self, p: int, k: int, cloud: Any, L: np.ndarray) -> float:
        """The exact search of :meth:`_query` for row ``p`` (geometry ``k``; ``L`` its block bounds)."""
        centres, rho = cloud.world_centres(), cloud.radius
        starts, ends = cloud.block_start, cloud.block_end
        # an upper bound: the voxel of smallest k-DOP bound in the block of smallest bound
        b0 = int(np.argmin(L))
        x0 = self._local_x(k, centres[starts[b0] : ends[b0]])
        v0 = int(starts[b0]) + int(np.argmin(self._coarse(k, x0, rho)))
        self._coal(p, centres[v0 : v0 + 1], rho)
        best = self._best
        blocks = np.flatnonzero(L < best[p] - TIE)
        if not blocks.size:
            return float(best[p])
        lengths = ends[blocks] - starts[blocks]
        offsets = np.cumsum(lengths) - lengths
        vox = np.repeat(starts[blocks] - offsets, lengths) + np.arange(int(lengths.sum()))
        # the bounds from cheap to tight, each on the survivors of the previous one: the bounding
        # capsule (world frame), the 26-direction k-DOP, the geometry's own bound
        cap = point_segment_distances(centres[vox], self._A[k], self._B[k]) - (self._cap_r[k] + rho + BOUND_SLACK)
        vox = vox[(cap < best[p] - TIE) & (vox != v0)]
        x = self._local_x(k, centres[vox])
        keep = self._coarse(k, x, rho) < best[p] - TIE
        vox, x = vox[keep], x[keep]
        fine = self._fine(k, x, rho)
        keep = fine < best[p] - TIE
        vox, fine = vox[keep], fine[keep]
        order = np.argsort(fine)
        vox, fine = vox[order], fine[order]
        batch = PROBES if self._native else 1
        i, n_queried = 0, 0
        while i < vox.size and fine[i] < best[p] - TIE:
            if n_queried >= MAX_QUERIES:
                self.uncertified += 1
                best[p] = float(fine[i])  # the certified bound (witnesses of the best query)
                break
            j = i + 1
            while j < vox.size and j - i < batch and fine[j] < best[p] - TIE:
                j += 1
            self._coal(p, centres[vox[i:j]], rho)
            n_queried += j - i
            i = j
        return float(best[p])

    # ------------------------------------------------------------------ the Term protocol
    def evaluate(self, state: KinematicState, *, bound: float = math.inf, slack: float = math.inf) -> TermValues:
        """F of every row; with a finite ``slack`` (and culling on) far rows report F(d̲)."""
        pin.updateGeometryPlacements(state.model, state.data, self.geometry_model, self.geometry_data)
        self._calls += 1
        n = len(self.pairs)
        if n == 0:
            return TermValues(np.zeros(0), np.zeros(0), None, 0, self._calls)
        self._place()
        lower = self._lower_bounds()
        if self.culling and math.isfinite(slack):
            d, computed = staged_query(lower, self.value_map, bound, slack, self._query)
            culled = ~computed
        else:
            d, culled = self._query(np.arange(n)), None
        queried = n if culled is None else int((~culled).sum())
        return TermValues(self.value_map(d), d, culled, queried, self._calls)

    def gradients(
        self, state: KinematicState, values: TermValues, idx: np.ndarray, *, exact_below: float = math.inf
    ) -> TermRows:
        """∇F rows and witness points of the rows ``idx`` (``values``: the latest :meth:`evaluate`)."""
        if values.token != self._calls:
            raise ValueError("gradients() needs the values of this term's latest evaluate()")
        if values.culled is not None and values.culled[idx].any():
            raise ValueError("gradients(idx): idx holds culled rows (no Coal query was made for them)")
        k = idx.size
        if k == 0:
            return TermRows(np.zeros((0, state.model.nv)), np.zeros((0, 2, 3)))
        assert values.distances is not None
        d = values.distances[idx]
        w = self._w[idx]
        p1 = w[:, 0]
        n = self._normal[idx].copy()
        far = np.abs(d) >= self.coincident
        n[far] = (w[far, 1] - p1[far]) / d[far, None]
        rows = (np.concatenate((n, _cross(p1, n)), axis=1) @ state.data.J) * self.pair_masks[idx]
        rows[d >= EMPTY_DISTANCE] = 0.0
        if self.mimic is not None:
            rows = rows @ self.mimic
        rows = self.value_map.scale_rows(rows, d)
        return TermRows(rows, w.copy())
