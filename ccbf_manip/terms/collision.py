"""Collision-pair terms: signed Coal distances F = s·d (or s·d|d|) between robot geometries and obstacles.

:class:`CollisionPairs` composes small parts, each owning its data: the :class:`~.pairset.PairSet`
(geometry model, pairs, exclusions), one kernel strategy (:mod:`.kernels`), the culling bounds
(:mod:`.culling`), the repair ladder (:mod:`.repair`) and the obstacle motion (:mod:`.motion`).
The gradient, culling and time-derivative derivations are in docs/terms.md.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Sequence
from typing import TYPE_CHECKING, Any

import coal
import numpy as np
import pinocchio as pin

from . import refine
from ._common import COAL_FAILED, CONTACT_DISTANCE, EPA_MIN_TOLERANCE, ExcludedPair, ValueMap, _cross
from .culling import BOUND_SLACK, CapsuleBounds, bounding_capsule
from .kernels import PythonKernel, choose_kernel
from .motion import ObstacleMotion
from .pairset import PairSet, mimic_map, support_masks
from .repair import RepairLadder
from .term import KinematicState, StatefulMethods, TermRows, TermValues

if TYPE_CHECKING:
    from ..robot import Robot

__all__ = [
    "BOUND_SLACK",
    "COAL_FAILED",
    "CONTACT_DISTANCE",
    "EPA_MIN_TOLERANCE",
    "CollisionPairs",
    "ExcludedPair",
    "bounding_capsule",
    "mimic_map",
    "support_masks",
]


class CollisionPairs(StatefulMethods):
    """Robot–obstacle and self-collision pairs, evaluated with Coal (a :class:`~.term.Term`).

    Args:
        robot: The robot (its collision model is copied; the robot is not modified).
        scene: Obstacles; each selected robot geometry is paired with each obstacle. ``None``: none.
        self_collision: Add robot–robot pairs (all pairs minus adjacent links and SRDF-disabled pairs).
        squared: F = s·d|d| instead of F = s·d.
        distance_scale: s.
        robot_geometries: Indices (or names) of robot collision geometries to use (default: all).
        tolerance: Coal's GJK tolerance (metres); EPA uses max(tolerance, 1e-6).
        culling: Skip the Coal queries that the bounding capsules prove negligible when
            :meth:`evaluate` is given a finite ``slack`` and there are at least
            :attr:`cull_min_pairs` pairs. ``False``: every pair is always queried.
        compiled: The kernel strategy: ``None`` (default) compiled when available, ``True``
            compiled (raises when it is not available), ``False`` Python.
        self_pair_scale: Scale each always-close self pair so that it does not cap D
            (:mod:`.scaling`: F_i = s_i·d_i, s_i ≥ 1); ``False``: s_i = 1.
        plateau_lift: Lift each plateau pair's F near its peak so that its flat top is not the
            smallest term (:mod:`.scaling`); ``False``: no lift.
    """

    geometric = True
    sparse = True
    cullable = True
    #: Below this many pairs every pair is queried even with culling on: the bounds and the
    #: staged queries cost more than Coal saves. Measured (panda, interleaved, field.evaluate
    #: with full_jacobian=False, culled vs all pairs): 95 pairs 283 vs 200 µs, 214 pairs 358 vs
    #: 322 µs, 554 pairs 438 vs 612 µs.
    cull_min_pairs = 256

    def __init__(
        self,
        robot: Robot,
        scene: Any = None,
        *,
        self_collision: bool = False,
        squared: bool = False,
        distance_scale: float = 1.0,
        robot_geometries: Sequence[int | str] | None = None,
        tolerance: float = 1e-10,
        culling: bool = True,
        compiled: bool | None = None,
        self_pair_scale: bool = True,
        plateau_lift: bool = True,
    ) -> None:
        self.robot = robot
        self.self_pair_scale = bool(self_pair_scale)
        self.plateau_lift = bool(plateau_lift)
        self.culling = bool(culling)
        self.scene = scene
        self.self_collision = bool(self_collision)
        self.squared = bool(squared)
        self.distance_scale = float(distance_scale)
        self.tolerance = float(tolerance)
        self.epa_tolerance = max(self.tolerance, EPA_MIN_TOLERANCE)
        # below this |d| the witness points (nearly) coincide: read Coal's normal instead
        self.coincident = 1e3 * self.tolerance
        self._geom_sel = robot_geometries
        self._compiled = compiled
        self.masks = support_masks(robot.model)
        self.mimic = mimic_map(robot.model)
        self._calls = 0
        self.build()

    # ------------------------------------------------------------------ building
    def keeps_fixed_pairs(self, obstacle: Any) -> bool:
        """Whether an obstacle keeps its pairs with robot geometries fixed to the world.

        No joint velocity changes such a pair (∇_q F = 0), also when the obstacle moves, so it
        is never a term of D by default (docs/terms.md, "Excluded pairs"); :attr:`excluded`
        lists them. Override this hook to keep them.
        """
        return False

    def build(self) -> None:
        """(Re)build the pair set and the parts that depend on it (kernel, bounds, ladder, motion)."""
        ps = PairSet(
            self.robot,
            self.scene,
            self_collision=self.self_collision,
            robot_geometries=self._geom_sel,
            keeps_fixed_pairs=self.keeps_fixed_pairs,
            masks=self.masks,
            tolerance=self.tolerance,
            epa_tolerance=self.epa_tolerance,
            self_pair_scale=self.self_pair_scale,
            plateau_lift=self.plateau_lift,
        )
        self.pair_set = ps
        #: F of d (per-pair factors and plateau lifts come with the pair set; sync() replaces it
        #: without the lifts of obstacles that move)
        self.value_map = ValueMap(self.squared, self.distance_scale, ps.pair_scale, ps.pair_lift, ps.pair_peak)
        self._lifted_obstacles = set(ps.lifted_obstacles)
        self.geometry_data = pin.GeometryData(ps.geometry_model)
        self._configure_requests()
        #: the kernel strategy (:mod:`.kernels`); a compiled one that fails a check replaces itself
        self.kernel: PythonKernel = choose_kernel(
            ps.geometry_model, self.geometry_data, compiled=self._compiled, on_swap=self._use_kernel
        )
        self.bounds = CapsuleBounds(ps.geometry_model, ps.obstacle_ids, ps.pairs)
        self.ladder = RepairLadder(
            ps.geometry_model, self.geometry_data, ps.pair_geoms, ps.labels,
            tolerance=self.tolerance, epa_tolerance=self.epa_tolerance,
        )  # fmt: skip
        self.motion = ObstacleMotion(self.scene, ps.obstacle_names, ps.pair_obstacle)
        # the obstacles' GeometryObject handles, fetched once: ``geometryObjects[i]`` through the
        # bindings costs more than the placement it sets (sync() moves obstacles every step)
        gos = ps.geometry_model.geometryObjects
        self._obstacle_objects = {name: gos[i] for name, i in ps.obstacle_ids.items()}
        self._scene_version = getattr(self.scene, "version", 0)
        self._scene_structure = getattr(self.scene, "structure_version", 0)
        self._robot_geometry = getattr(self.robot, "geometry_version", 0)  # attach/detach
        self._calls += 1  # records of the old pair set are stale
        self._last_values = self._last_rows = None

    def _use_kernel(self, kernel: PythonKernel) -> None:
        self.kernel = kernel

    def use_kernel(self, *, compiled: bool) -> None:
        """Switch the kernel strategy (``compiled=True`` raises when the compiled part is unavailable)."""
        self._compiled = compiled
        self.kernel = choose_kernel(
            self.geometry_model, self.geometry_data, compiled=compiled, on_swap=self._use_kernel
        )

    def _configure_requests(self) -> None:
        for req in self.geometry_data.distanceRequests:
            req.gjk_tolerance = self.tolerance
            req.epa_tolerance = self.epa_tolerance
            # Coal's default warm start (cached GJK guess) makes the computed distance
            # depend on the previous query by more than the tolerance (seen: 3e-4 m on
            # UR5 hulls), i.e. D(q) would not be a function of q. Start GJK afresh.
            req.gjk_initial_guess = coal.GJKInitialGuess.DefaultGuess
            # Pinocchio sets this deprecated flag to True and Coal still honours it; the
            # setter warns (a SystemError under -W error), hence the local filter.
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", DeprecationWarning)
                req.enable_cached_gjk_guess = False

    # ------------------------------------------------------------------ the pair set's data
    @property
    def labels(self) -> list[str]:
        """``"geometry 1 | geometry 2"`` per pair."""
        return self.pair_set.labels

    @property
    def geometry_model(self) -> pin.GeometryModel:
        """The geometry model: robot geometries, obstacles and the pairs."""
        return self.pair_set.geometry_model

    @property
    def excluded(self) -> list[ExcludedPair]:
        """Pairs left out of D (constant distance), with their distance at ``robot.q0``."""
        return self.pair_set.excluded

    @property
    def pair_scale(self) -> np.ndarray | None:
        """Per-pair factor on F (:mod:`.scaling`: always-close self pairs), ``None`` when every one is 1."""
        return self.pair_set.pair_scale

    @property
    def invariant_obstacles(self) -> set[str]:
        """Obstacles with pairs left out as invariant (re-tested when they move)."""
        return self.pair_set.invariant_obstacles

    @property
    def pair_geoms(self) -> np.ndarray:
        """(P, 2) geometry indices of the pairs."""
        return self.pair_set.pair_geoms

    @property
    def refined(self) -> np.ndarray:
        """Pairs whose witnesses are refined exactly (a cylinder and a refinable partner)."""
        return self.pair_set.refined

    @property
    def obstacle_names(self) -> list[str]:
        """Obstacle names in the order of :meth:`obstacle_twists`."""
        return self.pair_set.obstacle_names

    def obstacle_twists(self) -> tuple[np.ndarray, np.ndarray] | None:
        """World twists and frame origins of the obstacles, ``None`` when every one is at rest."""
        return self.motion.twists()

    # ------------------------------------------------------------------ scene sync
    def sync(self) -> bool:
        """Follow the scene and the robot: move moved obstacles, rebuild on replaced or attached ones.

        Rebuilds when obstacles were replaced, or objects were attached to / detached from the robot.

        Returns:
            True when the pairs were rebuilt (labels may have changed).
        """
        if getattr(self.robot, "geometry_version", 0) != self._robot_geometry:
            self.build()
            return True
        scene = self.scene
        if scene is None:
            return False
        if getattr(scene, "structure_version", 0) != self._scene_structure:
            self.build()
            return True
        if scene.version != self._scene_version:
            objects = self._obstacle_objects
            moved = scene.changed_since(self._scene_version) if hasattr(scene, "changed_since") else scene.names
            if self.pair_set.invariant_obstacles.intersection(moved):  # a constant distance may vary at the new pose
                self.build()
                return True
            if self._lifted_obstacles:  # a plateau found at the old pose, or while it stood still: F = d again
                gone = {n for n in self._lifted_obstacles if n in moved or np.any(scene[n].velocity)}
                if gone:
                    self._drop_lifts(gone)
            for name in moved:
                obj = objects.get(name)
                if obj is None:  # a point cloud (its own term)
                    continue
                pose = scene[name].pose
                if not isinstance(pose, pin.SE3):
                    pose = pin.SE3(pose)
                obj.placement = pose  # (the C++ member is assigned: a copy)
                self.bounds.place_obstacle(name, pose)
            self._scene_version = scene.version
        return False

    sync_scene = sync

    def _drop_lifts(self, names: set[str]) -> None:
        ps = self.pair_set
        for name in names:
            self.value_map = self.value_map.without_lifts_of(ps.pair_obstacle == ps.obstacle_names.index(name))
        self._lifted_obstacles -= names
        self._calls += 1  # values computed with the old lifts are stale
        self._last_values = self._last_rows = None

    @property
    def plateau_pairs(self) -> list[str]:
        """Labels of the pairs whose F is lifted near its peak (:mod:`.scaling`, plateau pairs)."""
        lift = self.value_map.lift
        return [] if lift is None else [lab for lab, a in zip(self.labels, lift, strict=True) if a > 0]

    # ------------------------------------------------------------------ distances
    def pair_distances(self, state: KinematicState) -> np.ndarray:
        """Signed Coal distances (metres) of every pair at ``state`` (no culling)."""
        pin.updateGeometryPlacements(state.model, state.data, self.geometry_model, self.geometry_data)
        return self._checked_query(None)

    def _checked_query(self, idx: np.ndarray | None) -> np.ndarray:
        """Coal distances of the pairs ``idx`` (``None``: all); failed queries climb rung 1 of the ladder."""
        d = self.kernel.query(idx)
        if not d.size or float(np.abs(d).max()) < COAL_FAILED:  # NaN fails the test too
            return d
        return self._repaired(d, idx)

    def _repaired(self, d: np.ndarray, idx: np.ndarray | None) -> np.ndarray:
        """The distances ``d`` of the pairs ``idx`` (``None``: all) with their failed queries re-run (ladder rung 1)."""
        idx = self.kernel.all_pairs if idx is None else idx
        bad = np.flatnonzero(~(np.abs(d) < COAL_FAILED))
        d = self.ladder.failed_distances(d, idx)
        self.kernel.refresh(idx[bad])
        return d

    def _to_values(self, d: np.ndarray, idx: np.ndarray | None = None) -> np.ndarray:
        """F = s·c_i·d or s·c_i·d|d| (increasing in d) of every pair, or of the pairs ``idx``."""
        return self.value_map(d, idx)

    def lower_bounds(self, state: KinematicState) -> np.ndarray:
        """Lower bounds d̲ ≤ d (metres) of every pair from the bounding capsules (needs ``data.oMi``)."""
        return self.kernel.lower_bounds(state, self.bounds)

    def lower_bounds_numpy(self, state: KinematicState) -> np.ndarray:
        """:meth:`lower_bounds` by the NumPy reference."""
        return self.bounds.numpy(state)

    # ------------------------------------------------------------------ the Term protocol
    def evaluate(self, state: KinematicState, *, bound: float = math.inf, slack: float = math.inf) -> TermValues:
        """F of every pair; with a finite ``slack`` (and culling on) far pairs report F(d̲).

        Args:
            state: The kinematic state.
            bound: An upper bound on the smallest F of the other terms (``inf``: none).
            slack: Pairs with F(d̲) ≥ min(bound, smallest computed F) + slack may be culled;
                ``inf`` (default) or ``culling=False``: every pair is queried.
        """
        pin.updateGeometryPlacements(state.model, state.data, self.geometry_model, self.geometry_data)
        culled = None
        if not (self.culling and math.isfinite(slack)) or self.kernel.n_pairs < self.cull_min_pairs:
            d, low, high = self.kernel.query_all()
            self._calls += 1
            if high < COAL_FAILED:  # no failed query (NaN fails the test too): F's minimum is F(min d)
                return TermValues(self.value_map(d), d, None, d.size, self._calls, self.value_map.of_scalar(low))
            d = self._repaired(d, None)
            n = d.size
        else:
            d, computed, n = self.kernel.culled_query(
                state, self.bounds, self.value_map, bound, slack, self._checked_query
            )
            culled = ~computed
            self._calls += 1
        return TermValues(self.value_map(d), d, culled, n, self._calls)

    def gradients(
        self, state: KinematicState, values: TermValues, idx: np.ndarray, *, exact_below: float = math.inf
    ) -> TermRows:
        """∇F rows, witness points and ∂F/∂t of the pairs ``idx`` (``values``: the latest :meth:`evaluate`).

        Cylinder rows with F ≤ ``exact_below`` get exact witnesses (:mod:`.refine`); ``-inf``
        keeps Coal's everywhere. A row whose result is non-finite or contradicts itself climbs
        the repair ladder; when that changes a distance, the record's ``revised`` holds the new
        values.
        """
        if values.token != self._calls:
            raise ValueError(
                "gradients() needs the values of this term's latest evaluate() (Coal keeps no older results)"
            )
        k = idx.size
        distances = values.distances
        assert distances is not None  # evaluate() always reports them
        if values.culled is not None and values.culled[idx].any():
            raise ValueError("gradients(idx): idx holds culled pairs (no Coal query was made for them)")
        if k == 0:
            return TermRows(np.zeros((0, state.model.nv)), np.zeros((0, 2, 3)))
        d = distances[idx]
        masks = self.pair_set.pair_masks
        if (exact_below == -math.inf or not self.pair_set.any_refined) and masks.shape[1] == state.model.nv:
            fast = self.kernel.pair_rows(state.data, idx, d, masks, self.coincident)
            if fast is not None:
                rows, n, pts, err, gap = fast
                check = self.ladder.check
                if err <= check.normal_tol and gap <= check.gap_tol:  # else: the ladder's general path
                    return self._record(idx, d, rows, n, pts, None)
        # n = (p2 - p1)/d holds for d > 0 and (signed distance) d < 0 alike; read Coal's
        # normal only where the witness points (nearly) coincide.
        derived = float(np.abs(d).min()) >= self.coincident
        pts, coal_normal = self.kernel.witnesses(idx, normals=not derived)
        n = (pts[k:] - pts[:k]) / d[:, None] if derived or coal_normal is None else coal_normal
        revised = None
        if self.ladder.suspect(d, n, pts, derived):
            d_before = d.copy()
            n, pts = self.ladder.repair(idx, d, n, pts)
            if not np.array_equal(d, d_before, equal_nan=True):
                dist = distances.copy()
                dist[idx] = d
                revised = TermValues(self.value_map(dist), dist, values.culled, values.n_queried, values.token)
        n, pts = self._refine(idx, d, n, pts, exact_below)
        # p₁ × n = p₂ × n (the witness points differ along n), so one moment serves both
        # bodies: ∇d = ([n; p₁ × n]ᵀ J) ⊙ (s_b − s_a).
        rows = (np.concatenate((n, _cross(pts[:k], n)), axis=1) @ state.data.J) * masks[idx]
        return self._record(idx, d, rows, n, pts, revised)

    def _record(
        self, idx: np.ndarray, d: np.ndarray, rows: np.ndarray, n: np.ndarray, pts: np.ndarray,
        revised: TermValues | None,
    ) -> TermRows:  # fmt: skip
        """∇d rows → ∇F rows (mimic columns folded, F = s·d or s·d|d|), witnesses and ∂F/∂t."""
        if self.mimic is not None:
            rows = rows @ self.mimic
        rows = self.value_map.scale_rows(rows, d, idx)
        witnesses = pts.reshape(2, idx.size, 3).transpose(1, 0, 2)  # (k, 2, 3) view: [p₁, p₂] per row
        dF_dt = self.motion.time_derivative(idx, d, n, witnesses, self.value_map)
        return TermRows(rows, witnesses, dF_dt, revised)

    def _refine(
        self, idx: np.ndarray, d: np.ndarray, n: np.ndarray, pts: np.ndarray, exact_below: float
    ) -> tuple[np.ndarray, np.ndarray]:
        """Exact witness points and normal of the separated cylinder rows with F ≤ ``exact_below``.

        Rows with d below ``coincident`` (nearly touching) or penetrating keep Coal's answer; d
        is not changed (docs/terms.md, "Exact witnesses of cylinder pairs").
        """
        if exact_below == -math.inf or not self.pair_set.any_refined:  # the controller's default path
            return n, pts
        sel = self.pair_set.refined[idx] & (d > self.coincident)
        if exact_below < math.inf:
            sel &= self.value_map(d, idx) <= exact_below
        sel = np.flatnonzero(sel)
        if sel.size == 0:
            return n, pts
        k = idx.size
        n, pts = n.copy(), pts.copy()
        gos, oMg = self.geometry_model.geometryObjects, self.geometry_data.oMg
        for j in sel:
            ga, gb = (int(x) for x in self.pair_set.pair_geoms[idx[j]])
            out = refine.refine_pair(
                (gos[ga].geometry, gos[gb].geometry), (oMg[ga], oMg[gb]), pts[j], pts[k + j], float(d[j]),
                tolerance=self.tolerance,
            )  # fmt: skip
            if out is not None:
                pts[j], pts[k + j], n[j] = out
        return n, pts
