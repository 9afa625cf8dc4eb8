"""Robot–point-cloud terms: F = s·d of each robot geometry to each cloud's voxel spheres.

One row per (moving robot geometry, :class:`~ccbf_manip.scene.cloud.PointCloud`): d is the Coal
distance of the geometry to the nearest voxel sphere, found exactly by a k-d tree search bounded
with spheres covering the geometry, so d ≤ the distance to the sensed points ≤ d + resolution.
The gradient is the collision pairs' one, through the witness points and the kinematic Jacobians;
culling skips the Coal queries of geometries whose cover-sphere bound proves them negligible.
Derivation and measurements: docs/pointcloud.md.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence
from typing import TYPE_CHECKING, Any

import coal
import numpy as np
import pinocchio as pin

from ._common import EPA_MIN_TOLERANCE, ExcludedPair, ValueMap, _cross
from .culling import BOUND_SLACK, staged_query
from .exclusion import relative_support
from .pairset import _select_geometries, mimic_map, support_masks
from .point_bounds import DIRECTIONS, cover_spheres, kdop_support, local_bound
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


_EYE = np.eye(3)
_DIRS_T = np.ascontiguousarray(DIRECTIONS.T)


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
        self.geometry_model = gm
        self.geometry_data = pin.GeometryData(gm)
        self.geoms = moving
        self._geometry = [gos[g].geometry for g in moving]
        self._local = [local_bound(gos[g].geometry) for g in moving]
        self._support = np.array([kdop_support(gos[g].geometry) for g in moving]).reshape(-1, len(DIRECTIONS))
        # spheres covering each geometry (point_bounds.cover_spheres), grouped by geometry
        covers = [cover_spheres(gos[g].geometry) for g in moving]
        counts = [c.shape[0] for c, _ in covers]
        self._cov_local = np.concatenate([c for c, _ in covers]) if covers else np.zeros((0, 3))
        self._cov_radius = np.concatenate([r for _, r in covers]) if covers else np.zeros(0)
        self._cov_geom = np.repeat(np.arange(len(moving)), counts)
        # and one bounding sphere of each cover (the cheap lower bound of every row)
        self._ball_local = np.array([c.mean(axis=0) for c, _ in covers]).reshape(-1, 3)
        self._ball_radius = np.array(
            [
                float((np.linalg.norm(c - m, axis=1) + r).max())
                for (c, r), m in zip(covers, self._ball_local, strict=True)
            ]
        )
        mask_of = dict(zip(sel, support, strict=True))
        G = len(moving)
        self.pairs = [(k, c) for c in range(len(self.clouds)) for k in range(G)]
        self.labels = [f"{gos[self.geoms[k]].name} | {self.clouds[c].name}" for k, c in self.pairs]
        self.pair_masks = np.array([mask_of[self.geoms[k]] for k, _ in self.pairs]).reshape(
            len(self.pairs), self._masks.shape[1]
        )
        self._scene_structure = getattr(scene, "structure_version", 0)
        n = len(self.pairs)
        self._w = np.zeros((n, 2, 3))
        self._normal = np.zeros((n, 3))
        self._calls += 1
        self._last_values = self._last_rows = None

    def sync(self) -> bool:
        """Rebuild when the scene's obstacles were replaced (new points need nothing: module doc)."""
        if self.scene is None or getattr(self.scene, "structure_version", 0) == self._scene_structure:
            return False
        self.build()
        return True

    # ------------------------------------------------------------------ distances
    def _place(self) -> None:
        """World rotations, origins and cover-sphere centres of the robot geometries (placements updated)."""
        oMg = self.geometry_data.oMg
        H = np.array([oMg[g].homogeneous for g in self.geoms]).reshape(-1, 4, 4)
        self._R, self._t = H[:, :3, :3], H[:, :3, 3]
        g = self._cov_geom
        self._cov_world = np.einsum("ijk,ik->ij", self._R[g], self._cov_local) + self._t[g]
        self._ball_world = np.einsum("ijk,ik->ij", self._R, self._ball_local) + self._t

    def lower_bounds(self, state: KinematicState) -> np.ndarray:
        """d̲ ≤ d of every row (metres): the nearest voxel sphere to the geometry's cover spheres."""
        pin.updateGeometryPlacements(state.model, state.data, self.geometry_model, self.geometry_data)
        self._place()
        return self._lower_bounds()

    def _lower_bounds(self) -> np.ndarray:
        G = len(self.geoms)
        lower = np.full(len(self.pairs), EMPTY_DISTANCE)
        self._first = np.zeros(len(self.pairs), dtype=np.int64)
        for c, cloud in enumerate(self.clouds):
            tree = cloud.tree()
            if tree is None or not G:
                continue
            # one k-d query per geometry, from the centre of its bounding sphere: a cover of 678
            # spheres on the panda cost 5.5 ms here against 0.2 ms (far queries visit many nodes)
            e, nn = tree.query(self._ball_world, k=1)
            lower[c * G : (c + 1) * G] = e - self._ball_radius - cloud.radius - BOUND_SLACK
            self._first[c * G : (c + 1) * G] = nn
        return lower

    def _coal(self, p: int, v: int, centres: np.ndarray, rho: float) -> float:
        """Coal distance of row ``p``'s geometry to the voxel sphere ``v``; witnesses kept when best."""
        k = self.pairs[p][0]
        res = coal.DistanceResult()
        sphere = self._spheres.get(rho)
        if sphere is None:
            sphere = self._spheres[rho] = coal.Sphere(rho)
        tf = coal.Transform3s(self._R[k], self._t[k])
        coal.distance(self._geometry[k], tf, sphere, coal.Transform3s(_EYE, centres[v]), self.request, res)
        d = float(res.min_distance)
        if d < self._best[p]:
            self._best[p] = d
            self._w[p, 0] = res.getNearestPoint1()
            self._w[p, 1] = res.getNearestPoint2()
            self._normal[p] = res.normal
        return d

    def _query(self, idx: np.ndarray) -> np.ndarray:
        """Exact distances of the rows ``idx`` (witnesses kept for :meth:`gradients`).

        Per row: a Coal query on the voxel nearest to the geometry's cover spheres gives d₀; every
        voxel nearer than d₀ is within d₀ + ρ + r_s of a cover sphere (one ball query around the
        cover spheres of every row); the k-DOP bound, then the geometry's own bound
        (point_bounds.py) discard most; the rest are queried in increasing order of their bound
        until it reaches the best distance (docs/pointcloud.md).
        """
        out = np.empty(idx.size)
        G = len(self.geoms)
        self._best = np.full(len(self.pairs), math.inf)
        for c, cloud in enumerate(self.clouds):
            sel = np.flatnonzero((idx >= c * G) & (idx < (c + 1) * G))
            if not sel.size:
                continue
            rows = idx[sel]
            tree = cloud.tree()
            if tree is None:  # no points: far, constant
                k = rows - c * G
                self._w[rows, 0] = self._t[k]
                self._w[rows, 1] = self._t[k] + (0.0, 0.0, EMPTY_DISTANCE)
                self._normal[rows] = (0.0, 0.0, 1.0)
                out[sel] = EMPTY_DISTANCE
                continue
            out[sel] = self._search(rows, rows - c * G, cloud, tree)
        return out

    def _search(self, rows: np.ndarray, geoms: np.ndarray, cloud: Any, tree: Any) -> np.ndarray:
        """The exact search of :meth:`_query` for the rows of one cloud."""
        centres, rho = cloud.world_centres(), cloud.radius
        best = self._best
        first = self._first
        for p in rows.tolist():
            self._coal(p, int(first[p]), centres, rho)
        # every cover sphere of the rows, with the reach of its row: a voxel sphere nearer than the
        # best distance has its centre within best + ρ + r_s of a cover sphere's centre
        of_row = np.full(len(self.geoms), -1)
        of_row[geoms] = np.arange(rows.size)
        mine = np.flatnonzero(of_row[self._cov_geom] >= 0)
        local_row = of_row[self._cov_geom[mine]]
        reach = best[rows][local_row] + rho + self._cov_radius[mine] + BOUND_SLACK
        ok = reach > 0.0
        mine, local_row, reach = mine[ok], local_row[ok], reach[ok]
        if not mine.size:
            return best[rows]
        found = tree.query_ball_point(self._cov_world[mine], reach, return_sorted=False)
        lengths = np.fromiter(map(len, found), np.int64, len(found))
        flat = np.fromiter(itertools.chain.from_iterable(found), np.int64, int(lengths.sum()))
        V = centres.shape[0]
        keys = np.unique(np.repeat(local_row, lengths) * V + flat)
        cand_row, cand = keys // V, keys % V
        k = geoms[cand_row]
        x = np.einsum("ij,ijk->ik", centres[cand] - self._t[k], self._R[k])
        lb = (x @ _DIRS_T - self._support[k]).max(axis=1) - rho
        keep = lb < best[rows][cand_row] - TIE
        cand_row, cand, x, lb = cand_row[keep], cand[keep], x[keep], lb[keep]
        if not cand.size:
            return best[rows]
        split = np.flatnonzero(np.diff(cand_row)) + 1
        for r_local, vox, xs, coarse in zip(
            np.split(cand_row, split), np.split(cand, split), np.split(x, split), np.split(lb, split), strict=True
        ):
            p = int(rows[r_local[0]])
            local = self._local[int(geoms[r_local[0]])]
            # the smallest k-DOP bound first: it brings the best distance down before the filter
            j0 = int(np.argmin(coarse))
            if int(vox[j0]) != int(first[p]):
                self._coal(p, int(vox[j0]), centres, rho)
            keep = coarse < best[p] - TIE
            vox, xs, coarse = vox[keep], xs[keep], coarse[keep]
            if not vox.size:
                continue
            fine = np.maximum(local(xs) - rho, coarse) if local is not None else coarse
            n_queried = 0
            for j in np.argsort(fine).tolist():
                if fine[j] >= best[p] - TIE:
                    break
                if n_queried >= MAX_QUERIES:
                    self.uncertified += 1
                    best[p] = float(fine[j])  # the certified bound (witnesses of the best query)
                    break
                n_queried += 1
                self._coal(p, int(vox[j]), centres, rho)
        return best[rows]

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
