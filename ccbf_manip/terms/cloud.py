"""Robot–point-cloud terms: F = s·d of each robot geometry to each cloud's voxel spheres.

One row per (moving robot geometry, :class:`~ccbf_manip.scene.cloud.PointCloud`): d is the Coal
distance of the geometry to the nearest voxel sphere, found exactly by a search over the cloud's
voxel blocks (bounding capsule, k-DOP and the geometry's own bounds, Coal in compiled batches), so
d ≤ the distance to the sensed points ≤ d + resolution. The gradient is the collision pairs' one,
through the witness points and the kinematic Jacobians; culling skips the search of geometries
whose block bound proves them negligible.
Derivation and measurements: docs/pointcloud.md.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Sequence
from typing import TYPE_CHECKING, Any

import coal
import numpy as np
import pinocchio as pin

from ..exceptions import PerformanceWarning
from . import coal_results
from ._common import EPA_MIN_TOLERANCE, ExcludedPair, ValueMap, _cross
from .cloud_compiled import CompiledSearch
from .culling import BOUND_SLACK, bounding_capsule, staged_query
from .exclusion import relative_support
from .pairset import _select_geometries, mimic_map, support_masks
from .point_bounds import DIRECTIONS, kdop_support, local_bound, mul
from .term import KinematicState, StatefulMethods, TermRows, TermValues

if TYPE_CHECKING:
    from ..robot import Robot

__all__ = ["EMPTY_DISTANCE", "PROBES", "CloudPairs"]

#: The distance (metres) reported for a cloud with no points: far enough to weigh nothing in D.
EMPTY_DISTANCE = 10.0
#: Bounds within this (metres) of the best distance are not queried: ties of voxels on a grid
#: in front of a flat face, whose bound is exact (point_bounds.py).
TIE = 1e-9
#: Coal queries per row at most; beyond, the row reports the certified lower bound.
MAX_QUERIES = 48
#: voxel spheres queried per compiled batch (one row's probes)
PROBES = 8
#: the compiled search's first results must equal the NumPy search's within this (metres) where a
#: row is separated (the same GJK queries, through pinocchio there: 3e-7 m apart at most, measured)
VERIFY_TOLERANCE = 1e-5


_EYE = np.eye(3)
_DIRS_T = np.ascontiguousarray(DIRECTIONS.T)
_DIRS26_T = np.ascontiguousarray(DIRECTIONS[:26].T)


class CloudPairs(StatefulMethods):
    """Robot geometries × point clouds of a scene (a :class:`~.term.Term`; module doc).

    Args:
        robot: The robot.
        scene: The scene; its :class:`~ccbf_manip.scene.cloud.PointCloud` obstacles are the clouds.
        squared: F = s·d|d| instead of F = s·d.
        distance_scale: s.
        robot_geometries: Indices or names of the robot geometries to use (default: all).
        tolerance: Coal's GJK tolerance (EPA: at least 1e-6).
        culling: Skip the search of rows whose block bound proves them negligible.
        compiled: Run the search in the compiled module when it has it
            (:mod:`.cloud_compiled`); ``False``: the NumPy search, the reference.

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
        compiled: bool = True,
    ) -> None:
        self.robot = robot
        self.scene = scene
        self.culling = bool(culling)
        self.compiled = bool(compiled)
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
        self._support26 = np.ascontiguousarray(self._support[:, :26])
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
        self._compiled: CompiledSearch | None = None
        self._verified = False
        self._checks = 0
        if self.compiled and G and CompiledSearch.available():
            self._compiled = CompiledSearch(
                model, self._geometry, cap_a=self._cap_a, cap_b=self._cap_b, cap_r=self._cap_r,
                support=self._support, slack=BOUND_SLACK, tie=TIE, max_queries=MAX_QUERIES, probes=PROBES,
            )  # fmt: skip

    @property
    def compiled_search(self) -> bool:
        """Whether the rows are searched by the compiled module (:mod:`.cloud_compiled`) rather than NumPy."""
        return self._compiled is not None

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
        if self._compiled is None:  # the compiled search reads the placements itself
            self._place()
        return self._lower_bounds()

    def _lower_bounds(self) -> np.ndarray:
        G = len(self.geoms)
        lower = np.full(len(self.pairs), EMPTY_DISTANCE)
        self._block_lb: list[np.ndarray | None] = []
        if self._compiled is not None:
            for c, cloud in enumerate(self.clouds):
                n_blocks = cloud.block_centres.shape[0]
                if not n_blocks or not G:
                    self._block_lb.append(None)
                    continue
                L = np.empty((G, n_blocks))
                self._compiled.block_bounds(self.geometry_data, cloud, L)
                self._block_lb.append(L)
                lower[c * G : (c + 1) * G] = L.min(axis=1)
            return lower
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

    def _fine(self, k: int, x: np.ndarray, rho: float) -> np.ndarray:
        """The geometry's own bound (point_bounds.local_bound) or the 90-direction k-DOP one."""
        local = self._local[k]
        if local is not None:
            return local(x) - rho
        return (mul(x, _DIRS_T) - self._support[k]).max(axis=1) - rho

    def _keep(self, p: int, d: float, w1: np.ndarray, w2: np.ndarray, normal: np.ndarray) -> None:
        if d < self._best[p]:
            self._best[p] = d
            self._w[p, 0] = w1
            self._w[p, 1] = w2
            self._normal[p] = normal

    def _coal(self, rows: np.ndarray, slots: np.ndarray, centres: np.ndarray, rho: float) -> None:
        """Coal distances of the rows' geometries to voxel spheres at ``centres`` (world); each row's best kept.

        ``slots``: distinct probe slots (< :data:`PROBES`) of each row's queries in this batch.
        """
        if self._native:
            pair = rows * PROBES + slots
            oMg = self.geometry_data.oMg
            base = len(self.geoms)
            for i, x in zip(pair.tolist(), centres, strict=True):
                oMg[base + i].translation = x
            coal_results.query(self.geometry_model, self.geometry_data, pair, self._table)
            out = self._table[pair]
            order = np.lexsort((out[:, 0], rows))
            first = order[np.flatnonzero(np.diff(rows[order], prepend=-1))]
            p, out = rows[first], out[first]
            better = out[:, 0] < self._best[p]
            p, out = p[better], out[better]
            self._best[p] = out[:, 0]
            self._w[p, 0] = out[:, 1:4]
            self._w[p, 1] = out[:, 4:7]
            self._normal[p] = out[:, 7:10]
            return
        sphere = self._spheres.get(rho)
        if sphere is None:
            sphere = self._spheres[rho] = coal.Sphere(rho)
        for p, x in zip(rows.tolist(), centres, strict=True):
            k = self.pairs[p][0]
            res = coal.DistanceResult()
            tf = coal.Transform3s(self._R[k], self._t[k])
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
                oMg = self.geometry_data.oMg
                origin = np.array([oMg[k].translation for k in (rows - c * G).tolist()]).reshape(-1, 3)
                self._w[rows, 0] = origin
                self._w[rows, 1] = origin + (0.0, 0.0, EMPTY_DISTANCE)
                self._normal[rows] = (0.0, 0.0, 1.0)
                out[sel] = EMPTY_DISTANCE
                continue
            if self._compiled is not None:
                out[sel] = self._search_compiled(rows, rows - c * G, cloud, L)
            else:
                out[sel] = self._search(rows, rows - c * G, cloud, L[rows - c * G])
        return out

    def _warn(self, problem: str) -> None:
        warnings.warn(f"{problem}: using the NumPy search", PerformanceWarning, stacklevel=4)

    def _fallback(self, problem: str, rows: np.ndarray, geoms: np.ndarray, cloud: Any, L: np.ndarray) -> np.ndarray:
        """Stop using the compiled search (warned once) and search ``rows`` with NumPy."""
        self._compiled = None
        self._warn(problem)
        self._place()
        return self._search(rows, geoms, cloud, L[geoms])

    def _search_compiled(self, rows: np.ndarray, geoms: np.ndarray, cloud: Any, L: np.ndarray) -> np.ndarray:
        """:meth:`_search` in one compiled call; its first results are checked against :meth:`_search`."""
        assert self._compiled is not None
        table = np.empty((rows.size, coal_results.COLUMNS))
        try:
            _, uncertified, _ = self._compiled.search(
                self.geometry_model, self.geometry_data, geoms, cloud, L, self.request, table
            )
        except (RuntimeError, ValueError, IndexError) as exc:  # the kernel's own checks
            return self._fallback(f"the compiled point-cloud search failed ({exc})", rows, geoms, cloud, L)
        d = table[:, 0]
        if not self._verified:
            before = self.uncertified
            self._place()
            ref = self._search(rows, geoms, cloud, L[geoms])
            exact = uncertified == 0 and self.uncertified == before  # a capped row reports a bound
            self.uncertified = before
            # rows where both penetrate are not compared: there Coal's EPA is not the exact depth (a
            # sphere in a cylinder: up to 9 mm off), so each search's minimum is that of its queries
            sep = np.maximum(d, ref) > 0.0
            if exact and not np.allclose(d[sep], ref[sep], rtol=0.0, atol=VERIFY_TOLERANCE):
                gap = float(np.abs(d - ref)[sep].max())
                self._compiled = None
                self._warn(
                    f"the compiled point-cloud search disagrees with the NumPy search (max |difference| {gap:.3g} m)"
                )
                return ref
            # checked when a separated row was compared; else again next call (10 calls at most)
            self._checks += 1
            self._verified = (exact and bool(sep.any())) or self._checks >= 10
        self.uncertified += uncertified
        self._w[rows, 0] = table[:, 1:4]
        self._w[rows, 1] = table[:, 4:7]
        self._normal[rows] = table[:, 7:10]
        return d

    def _expand(self, cloud: Any, owner: np.ndarray, blocks: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(owner of each voxel, voxel index) of the ``blocks`` (``owner``: their row positions)."""
        starts, ends = cloud.block_start[blocks], cloud.block_end[blocks]
        lengths = ends - starts
        offsets = np.cumsum(lengths) - lengths
        vox = np.repeat(starts - offsets, lengths) + np.arange(int(lengths.sum()))
        return np.repeat(owner, lengths), vox

    def _search(self, rows: np.ndarray, geoms: np.ndarray, cloud: Any, L: np.ndarray) -> np.ndarray:
        """The exact search of :meth:`_query` for the ``rows`` of one cloud (``L``: their block bounds), all rows at once."""
        centres, rho = cloud.world_centres(), cloud.radius
        best = self._best
        n = rows.size
        pos = np.arange(n)
        # an upper bound per row: the PROBES voxels of smallest 26-DOP bound in its block of
        # smallest bound, in one compiled batch
        who, vox = self._expand(cloud, pos, np.argmin(L, axis=1))
        k = geoms[who]
        x = np.einsum("mi,mij->mj", centres[vox] - self._t[k], self._R[k])
        coarse = (mul(x, _DIRS26_T) - self._support26[k]).max(axis=1)
        order = np.lexsort((coarse, who))
        who, vox = who[order], vox[order]
        group = np.flatnonzero(np.diff(who, prepend=-1))
        rank = np.arange(who.size) - np.repeat(group, np.diff(np.append(group, who.size)))
        first = rank < (PROBES if self._native else 1)
        who, vox, rank = who[first], vox[first], rank[first]
        self._coal(rows[who], rank, centres[vox], rho)
        V = centres.shape[0]
        done = who * V + vox
        # every voxel of every block whose bound is below the row's best distance; the bounds from
        # cheap to tight, each on the survivors of the previous one: the bounding capsule (world
        # frame), the 26-direction k-DOP, the geometry's own bound
        top = best[rows] - TIE
        r_b, b_b = np.nonzero(L < top[:, None])
        # the blocks' own 90-direction k-DOP bound (block centre in the geometry frame, minus the
        # block and voxel radii) drops most of them before their voxels are expanded
        kb = geoms[r_b]
        xb = np.einsum("mi,mij->mj", cloud.world_blocks()[b_b] - self._t[kb], self._R[kb])
        lbb = (mul(xb, _DIRS_T) - self._support[kb]).max(axis=1) - (cloud.block_radius[b_b] + rho + BOUND_SLACK)
        near = lbb < top[r_b]
        r_b, b_b = r_b[near], b_b[near]
        who, vox = self._expand(cloud, r_b, b_b)
        k = geoms[who]
        A, e = self._A[k], self._B[k] - self._A[k]
        y = centres[vox] - A
        ee = (e * e).sum(axis=1)
        t = np.clip((y * e).sum(axis=1) / np.where(ee > 0.0, ee, 1.0), 0.0, 1.0)
        y -= t[:, None] * e
        cap = np.sqrt((y * y).sum(axis=1)) - (self._cap_r[k] + rho + BOUND_SLACK)
        keep = (cap < top[who]) & ~np.isin(who * V + vox, done)
        who, vox, k = who[keep], vox[keep], k[keep]
        x = np.einsum("mi,mij->mj", centres[vox] - self._t[k], self._R[k])
        keep = (mul(x, _DIRS26_T) - self._support26[k]).max(axis=1) - rho < top[who]
        who, vox, k, x = who[keep], vox[keep], k[keep], x[keep]
        if not who.size:
            return best[rows]
        # the 90-direction k-DOP, all rows in one product; the geometries' own bounds (one call per
        # row) only for the rows still open after their first batch of Coal queries
        fine = (mul(x, _DIRS_T) - self._support[k]).max(axis=1) - rho
        keep = fine < top[who]
        who, vox, fine = who[keep], vox[keep], fine[keep]
        order = np.lexsort((fine, who))
        who, vox, fine = who[order], vox[order], fine[order]
        # rounds: each row still open queries its next PROBES candidates (one compiled batch per round)
        start = np.searchsorted(who, pos)
        end = np.searchsorted(who, pos, side="right")
        batch = PROBES if self._native else 1
        queried = np.zeros(n, dtype=np.int64)
        refined = np.zeros(n, dtype=bool)
        while True:
            open_ = np.flatnonzero(start < end)
            if open_.size:
                open_ = open_[fine[start[open_]] < best[rows[open_]] - TIE]
            if open_.size and queried[open_].any():
                # a row still open after its first batch: the geometry's own bound on the rest
                for r in open_[~refined[open_] & (queried[open_] > 0)].tolist():
                    refined[r] = True
                    seg = slice(int(start[r]), int(end[r]))
                    kk = int(geoms[r])
                    x = np.einsum("mi,ij->mj", centres[vox[seg]] - self._t[kk], self._R[kk])
                    f2 = np.maximum(self._fine(kk, x, rho), fine[seg])
                    order = np.argsort(f2)
                    vox[seg], fine[seg] = vox[seg][order], f2[order]
                open_ = open_[fine[start[open_]] < best[rows[open_]] - TIE]
            if not open_.size:
                break
            capped = open_[queried[open_] >= MAX_QUERIES]
            for r in capped.tolist():  # the certified bound (witnesses of the best query)
                self.uncertified += 1
                best[rows[r]] = float(fine[start[r]])
                start[r] = end[r]
            open_ = open_[queried[open_] < MAX_QUERIES]
            if not open_.size:
                break
            take = np.minimum(end[open_] - start[open_], batch)
            who_q = np.repeat(open_, take)
            slot = np.arange(int(take.sum())) - np.repeat(np.cumsum(take) - take, take)
            j = start[who_q] + slot
            self._coal(rows[who_q], slot, centres[vox[j]], rho)
            start[open_] += take
            queried[open_] += take
        bad = np.flatnonzero(~np.isfinite(best[rows]))
        if bad.size:  # every Coal query of these rows failed: the certified block bound, no gradient
            self.uncertified += int(bad.size)
            best[rows[bad]] = L[bad].min(axis=1)
            self._w[rows[bad]] = 0.0
        return best[rows]

    # ------------------------------------------------------------------ the Term protocol
    def evaluate(self, state: KinematicState, *, bound: float = math.inf, slack: float = math.inf) -> TermValues:
        """F of every row; with a finite ``slack`` (and culling on) far rows report F(d̲)."""
        pin.updateGeometryPlacements(state.model, state.data, self.geometry_model, self.geometry_data)
        self._calls += 1
        n = len(self.pairs)
        if n == 0:
            return TermValues(np.zeros(0), np.zeros(0), None, 0, self._calls)
        if self._compiled is None:  # the compiled search reads the placements itself
            self._place()
        lower = self._lower_bounds()
        if self.culling and math.isfinite(slack):
            d, computed = self._culled(lower, bound, slack)
            culled = ~computed
        else:
            d, culled = self._query(np.arange(n)), None
        queried = n if culled is None else int((~culled).sum())
        return TermValues(self.value_map(d), d, culled, queried, self._calls)

    def _culled(self, lower: np.ndarray, bound: float, slack: float) -> tuple[np.ndarray, np.ndarray]:
        """(d, computed) of the culled query: with a finite ``bound`` (min F of the terms before), one search.

        Every row with F(d̲) < ``bound`` + ``slack`` is searched in one pass (a culled row then has
        F ≥ min F + slack, the guarantee of :func:`.culling.staged_query`, which runs otherwise),
        then every row with d̲ below the smallest distance found.
        """
        computed = self.value_map(lower) < bound + slack
        idx = np.flatnonzero(computed)
        if not math.isfinite(bound) or not idx.size:  # the seeds give a true smallest distance
            return staged_query(lower, self.value_map, bound, slack, self._query)
        d = lower.copy()
        d[idx] = self._query(idx)
        rest = np.flatnonzero(~computed & (lower <= float(d[idx].min())))
        if rest.size:
            d[rest] = self._query(rest)
            computed[rest] = True
        return d, computed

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
        # mul, not @: OpenBLAS threads small products (point_bounds.mul)
        rows = mul(np.concatenate((n, _cross(p1, n)), axis=1), state.data.J) * self.pair_masks[idx]
        rows[d >= EMPTY_DISTANCE] = 0.0
        if self.mimic is not None:
            rows = rows @ self.mimic
        rows = self.value_map.scale_rows(rows, d)
        return TermRows(rows, w.copy())
