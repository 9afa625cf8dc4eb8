"""Collision-pair terms: signed Coal distances between robot geometries and obstacles, and
between two robot geometries (self-collision).

F = s·d (or the signed square s·d|d|, as in the paper's arm example), d being the signed
distance Coal computes (negative in penetration) and s = ``distance_scale``.

Gradient of a pair. Coal returns the witness points p₁ (on geometry 1, attached to joint a)
and p₂ (on geometry 2, joint b), and the normal n pointing from geometry 1 to geometry 2
(also when penetrating, with d < 0). With Pinocchio's WORLD-frame joint Jacobian
J_j = [J_v; J_ω] (velocity of the point at the world origin), the velocity of a point p is
J_v q̇ + J_ω q̇ × p, hence

::

    ∇d = (nᵀ J_v + (p × n)ᵀ J_ω) ⊙ (s_b − s_a),

where p is either witness point (p₁ × n = p₂ × n since p₂ − p₁ = d·n) and s_j masks the
columns that move joint j. All rows are computed at once with NumPy. With mimic joints
Pinocchio's ``data.J`` has ``nvExtended`` columns (one per joint, mimic joints included);
the rows are then mapped to the nv independent velocities by J = J_ext E (see
:func:`mimic_map`).

Exact witnesses of cylinder pairs. ∇d needs n and p to ~1e-6; GJK's stopping test bounds only
the distance by the tolerance τ, and on a curved support (a coal.Cylinder: URDF ``<cylinder>``
links, Cylinder obstacles) the witness points and normal are then off by ~√(2ρτ) (∇F errors
1e-4…6e-3 at τ = 1e-10; tightening Coal's criteria saturates at ~1e-6 and breaks below 1e-13).
:meth:`CollisionPairs.rows` therefore re-solves the separated cylinder rows exactly
(:mod:`ccbf_manip.terms.refine`: Newton over the cylinder's half-plane sections, each an exact
polytope query), keeping Coal's d (F is unchanged).

Fixed pairs are not terms (issue 9.2). A pair whose two geometries cannot move relative to
each other under any q̇ — a robot geometry attached to the world (directly or through
fixed or locked joints) against a static obstacle, two geometries on one body — has a
constant distance and ∇F_i = 0: as the smallest F_i it would make ∇D vanish (measured:
panda/xarm7/kinova on a table, ‖∇D‖ ≈ 1e-13…1e-8 and 38–73 % of random configurations
``degenerate_gradient``). Such pairs are exactly those whose support mask s_b − s_a is
zero, and they are left out of D at construction and listed in
:attr:`CollisionPairs.excluded` with their (constant) signed distance at ``robot.q0``.
Exclusion is by relative mobility with respect to q only, so it also holds for an obstacle
that moves in time: ∇_q F = 0 still, no command can act on such a pair (a ball thrown at the
base), and as a term it would only corrupt N (:meth:`CollisionPairs.keeps_fixed_pairs` is the
hook to keep them).

Culling (exact, issue 10). Every geometry gets, once at construction, a bounding capsule
(segment [a, b] and radius r in its own frame, inflation/rounding included; a sphere when
a = b): from the vertices of a Convex/BVH, analytically for primitives, from the local AABB
otherwise; infinite for half-spaces and planes. Each step the robot capsules are placed from
the joint placements ``data.oMi`` and every pair gets the lower bound

::

    d̲ = ‖c_b − π_[a,b](c_b)‖ − r_a − R_b ≤ d,

the distance from the centre c_b of geometry b's bounding sphere (radius R_b) to the capsule
segment of geometry a (one vectorised NumPy pass over all pairs). ``F = s·d|d|`` and
``F = s·d`` are increasing in d, so F(d̲) ≤ F(d). Called as ``values(state, bound=b,
slack=s)`` (see :mod:`ccbf_manip.terms.term`), the term queries Coal for the pairs of the
smallest bounds first, takes F̄ = min(b, their F) ≥ min_i F_i, then queries every pair with
F(d̲) < F̄ + s; the others are *culled*: they report F(d̲) (never a distance Coal did not
compute), are flagged in :attr:`CollisionPairs.culled` and have F ≥ F(d̲) ≥ min_i F_i + s.
Finally every culled pair whose d̲ is below the smallest computed distance is queried too,
so that the smallest distance reported is always a true one.

Time derivative (moving obstacles, issue 11). In a robot–obstacle pair the robot geometry
is geometry 1 and the obstacle geometry 2, so n points from the robot to the obstacle. An
obstacle with world twist [v; ω] (v: velocity of its frame origin c) moves its witness point
p₂ at v + ω × (p₂ − c); at fixed q the distance changes by that velocity's component along n:

::

    ∂d/∂t = nᵀ(v + ω × (p₂ − c)),

negative when the obstacle approaches (v against n). It is the same formula as the gradient
with the obstacle as the moving body b (p₂ − p₁ ∥ n, so any point of the segment serves).
F = s·d gives ∂F/∂t = s·∂d/∂t, F = s·d|d| gives s·2|d|·∂d/∂t. Self pairs: 0.

Compiled kernels (issue 10). Coal is asked through :mod:`.coal_results`: by default the
compiled reader ``ccbf_manip_native`` (built at install), which queries the chosen
pairs and writes [d, p₁, p₂, n] into one table, computes the culling bounds and the staged
culled query in one call, and the gradient rows above in one pass; the NumPy code here is the
reference and the path without it. Each kernel is checked against the Python path on first use
(and in tests/test_terms_coal_results.py); rows that need more than the plain formula
(touching pairs, non-finite or inconsistent results, refined cylinder witnesses) always take
the Python path.

The class is assembled from parts, one concern each: :class:`~.culling.CullingMixin`
(bounding capsules, lower bounds, staged queries), :class:`~.repair.RepairMixin` (retries,
NaN repair, consistency checks, cylinder refinement, the fixed-pair report) and
:class:`~.motion.MotionMixin` (obstacle twists, ∂F/∂t).
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Sequence
from typing import TYPE_CHECKING, Any

import coal
import numpy as np
import pinocchio as pin

from . import checks, coal_results, invariance, refine, scaling
from ._common import COAL_FAILED, CONTACT_DISTANCE, EPA_MIN_TOLERANCE, ExcludedPair, _cross
from .coal_results import make_results
from .culling import BOUND_SLACK, CullingMixin, bounding_capsule
from .motion import MotionMixin
from .repair import RepairMixin
from .term import KinematicState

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


def support_masks(model: pin.Model) -> np.ndarray:
    """masks[j, k] = 1 when velocity k moves joint j (k is in j's support); row 0 = universe.

    The columns are Pinocchio's *extended* velocities (``model.nvExtended``, one block per
    joint including mimic joints; equal to nv without mimic joints), the columns of
    ``data.J``.
    """
    masks = np.zeros((model.njoints, model.nvExtended))
    for j in range(1, model.njoints):
        for s in model.supports[j][1:]:
            masks[j, model.idx_vExtendeds[s] : model.idx_vExtendeds[s] + model.nvExtendeds[s]] = 1.0
    return masks


def mimic_map(model: pin.Model) -> np.ndarray | None:
    """E (nvExtended × nv, 0/1) with J = J_ext E, or ``None`` when the model has no mimic joint.

    A mimic joint's extended column of ``data.J`` already carries its multiplier (measured:
    the finite-difference test in tests/test_collision.py); E adds it to the column of the
    mimicked joint's velocity (``model.idx_vs`` of a mimic joint is its mimicked joint's).
    """
    if model.nvExtended == model.nv and not len(model.mimicking_joints):
        return None
    E = np.zeros((model.nvExtended, model.nv))
    for j in range(1, model.njoints):
        for c in range(model.nvExtendeds[j]):
            E[model.idx_vExtendeds[j] + c, model.idx_vs[j] + c] = 1.0
    return E


class CollisionPairs(CullingMixin, RepairMixin, MotionMixin):
    """Robot–obstacle and self-collision pairs, evaluated with Coal (see module doc).

    Parameters
    ----------
    robot:
        The robot (its collision model is copied; the robot is not modified).
    scene:
        Obstacles; each selected robot geometry is paired with each obstacle. ``None``: none.
    self_collision:
        Add robot–robot pairs (all pairs minus adjacent links and SRDF-disabled pairs).
    squared, distance_scale:
        F = s·d|d| (``squared``) or F = s·d.
    robot_geometries:
        Indices (or names) of robot collision geometries to use (default: all).
    tolerance:
        Coal's GJK tolerance (metres); EPA uses max(tolerance, 1e-6).
    culling:
        Skip the Coal queries that the bounding capsules prove negligible when
        :meth:`values` is given a finite ``slack`` and there are at least
        :attr:`cull_min_pairs` pairs (see module doc). ``False``: every pair is always queried.
    self_pair_scale:
        Scale each self pair so that an always-close pair does not cap D
        (:mod:`.scaling`: F_i = s_i·d_i, s_i ≥ 1); ``False``: s_i = 1.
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
        self_pair_scale: bool = True,
    ) -> None:
        self.robot = robot
        self.self_pair_scale = bool(self_pair_scale)
        self.culling = bool(culling)
        self.scene = scene
        self.self_collision = bool(self_collision)
        self.squared = bool(squared)
        self.distance_scale = float(distance_scale)
        self.tolerance = float(tolerance)
        self.epa_tolerance = max(self.tolerance, EPA_MIN_TOLERANCE)
        # below this |d| the witness points (nearly) coincide: read Coal's normal instead
        self.coincident = 1e3 * self.tolerance
        # issue 9: every computed pair is checked for self-consistency (checks.py)
        self.pair_check = checks.PairCheck.for_tolerance(self.tolerance)
        #: set by :meth:`rows` when a re-queried pair changed its distance (the field then
        #: re-folds the softmin with :meth:`last_values`)
        self.revised = False
        #: rows with F above this get no cylinder refinement (set per evaluation by the field from
        #: the softmin weights, see ``field.REFINE_CUTOFF``; ∞: every computed row)
        self.refine_limit = math.inf
        self._geom_sel = robot_geometries
        self.masks = support_masks(robot.model)
        self.mimic = mimic_map(robot.model)
        self.build()
        self._d = np.zeros(len(self.labels))
        self._witness = np.zeros((0, 2, 3))
        self._normal = np.zeros((0, 3))
        #: rows of the last :meth:`values` call reported at their lower bound
        self.culled = np.zeros(len(self.labels), dtype=bool)
        #: number of pairs Coal was asked for in the last :meth:`values` call
        self.n_computed = 0

    # ------------------------------------------------------------------ building
    def _select_geometries(self) -> list[int]:
        gos = self.robot.collision_model.geometryObjects
        if self._geom_sel is None:
            return list(range(len(gos)))
        names = [g.name for g in gos]
        out = []
        for s in self._geom_sel:
            if isinstance(s, str):
                if s not in names:
                    raise ValueError(f"robot_geometries: unknown geometry '{s}'; known: {names}")
                out.append(names.index(s))
            else:
                out.append(int(s))
        return out

    def keeps_fixed_pairs(self, obstacle: Any) -> bool:
        """Whether an obstacle keeps its pairs with robot geometries fixed to the world.

        Exclusion is by relative mobility with respect to q: ∇_q F = 0 for such a pair, so no
        joint velocity can change it. That stays true when the obstacle moves (issue 11): a
        ball thrown at the robot's base makes ∂F/∂t < 0 that no command can compensate, and
        as a term of D it would only corrupt N (and make the time-varying barrier row
        infeasible). Such pairs are never terms of D; :attr:`excluded` lists them. Override
        this hook to keep them.
        """
        return False

    def build(self) -> None:
        """(Re)build the geometry model: robot geometries + obstacles, and the pairs.

        Pairs whose geometries cannot move relative to each other are left out (see the
        module doc) and listed in :attr:`excluded` with their distance at ``robot.q0``.
        """
        robot = self.robot
        gm = robot.collision_model.copy()
        robot_ids = self._select_geometries()
        self.obstacle_ids: dict[str, int] = {}
        candidates: list[tuple[int, int]] = []
        keep_all: set[int] = set()
        obstacles = list(self.scene) if self.scene is not None else []
        for obs in obstacles:
            go = pin.GeometryObject(obs.name, 0, 0, pin.SE3(obs.pose), obs.geometry())
            self.obstacle_ids[obs.name] = oid = gm.addGeometryObject(go)
            if self.keeps_fixed_pairs(obs):
                keep_all.add(oid)
        #: obstacle names in the order of :attr:`pair_obstacle`'s indices
        self.obstacle_names = list(self.obstacle_ids)
        for i in robot_ids:
            for oid in self.obstacle_ids.values():
                candidates.append((i, oid))
        if self.self_collision:
            sel = set(robot_ids)
            candidates += [(i, j) for i, j in robot.self_collision_pairs() if i in sel and j in sel]
        gos = gm.geometryObjects
        joints = np.array([[gos[i].parentJoint, gos[j].parentJoint] for i, j in candidates], dtype=int).reshape(-1, 2)
        masks = self.masks[joints[:, 1]] - self.masks[joints[:, 0]]
        kept = np.array([j in keep_all for _, j in candidates], dtype=bool)
        movable = np.any(masks != 0, axis=1) | kept
        fixed = [p for p, keep in zip(candidates, movable, strict=True) if not keep]
        # moving pairs whose distance no joint can change (invariance.py): out of D too
        moving = {oid for oid, obs in zip(self.obstacle_ids.values(), obstacles, strict=True) if np.any(obs.velocity)}
        test = movable & ~kept & np.array([j not in moving for _, j in candidates], dtype=bool)
        constant, constant_report = invariance.constant_pairs(
            robot, gm, candidates, test, set(self.obstacle_ids.values()), tolerance=self.tolerance
        )
        movable &= ~constant
        #: obstacles with pairs left out as invariant: re-tested when they move (sync_scene)
        self.invariant_obstacles = {gos[j].name for (_, j), c in zip(candidates, constant, strict=True) if c} & set(
            self.obstacle_ids
        )
        pairs = [p for p, keep in zip(candidates, movable, strict=True) if keep]
        #: pairs left out of D (constant distance), with their distance at robot.q0
        self.excluded: list[ExcludedPair] = self._fixed_pair_report(gm, fixed) + constant_report
        for i, j in pairs:
            gm.addCollisionPair(pin.CollisionPair(i, j))
        self.geometry_model = gm
        self.geometry_data = pin.GeometryData(gm)
        self._configure_requests()
        #: the Coal reader (compiled or Python, :mod:`.coal_results`)
        self.results = make_results(gm, self.geometry_data)
        self._results = self.results.results  # the pairs' coal.DistanceResult objects
        self.pair_geoms = np.array(pairs, dtype=int).reshape(-1, 2)
        self.pair_joints = joints[movable]
        self.labels = [f"{gos[i].name} | {gos[j].name}" for i, j in pairs]
        self.pair_masks = np.ascontiguousarray(masks[movable], dtype=float)
        #: per-pair factor on F (scaling.py; self pairs only), or None when every factor is 1
        self.pair_scale = self._self_pair_scales(gm, pairs)
        #: pairs whose witnesses are refined exactly in :meth:`rows` (a cylinder: see refine.py)
        self.refined = np.array([refine.refinable(gos[i].geometry, gos[j].geometry) for i, j in pairs], dtype=bool)
        self._any_refined = bool(self.refined.any())
        #: per pair: index of its obstacle (geometry 2) in :attr:`obstacle_names`, −1 for self pairs
        obstacle_index = {gid: k for k, gid in enumerate(self.obstacle_ids.values())}
        self.pair_obstacle = np.array([obstacle_index.get(j, -1) for _, j in pairs], dtype=int)
        self._scene_version = getattr(self.scene, "version", 0)
        self._scene_structure = getattr(self.scene, "structure_version", 0)
        self._build_bounds(robot_ids, pairs)
        self.culled = np.zeros(len(pairs), dtype=bool)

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

    # ------------------------------------------------------------------ scene sync
    def sync_scene(self) -> bool:
        """Follow the scene: move obstacles that moved; rebuild when obstacles were
        replaced. Returns True when the pairs were rebuilt (labels may have changed)."""
        scene = self.scene
        if scene is None:
            return False
        if getattr(scene, "structure_version", 0) != self._scene_structure:
            self.build()
            return True
        if scene.version != self._scene_version:
            gos = self.geometry_model.geometryObjects
            moved = scene.changed_since(self._scene_version) if hasattr(scene, "changed_since") else scene.names
            if self.invariant_obstacles.intersection(moved):  # a constant distance may vary at the new pose
                self.build()
                return True
            for name in moved:
                gos[self.obstacle_ids[name]].placement = pin.SE3(scene[name].pose)
                self._place_obstacle_bound(name)
            self._refresh_obstacle_cache()
            self._scene_version = scene.version
        return False

    # ------------------------------------------------------------------ evaluation
    def pair_distances(self, state: KinematicState) -> np.ndarray:
        """Signed Coal distances (metres) of every pair at ``state`` (no culling)."""
        pin.updateGeometryPlacements(state.model, state.data, self.geometry_model, self.geometry_data)
        return self._checked_query(None)

    def _checked_query(self, idx: np.ndarray | None) -> np.ndarray:
        """Coal distances of the pairs ``idx`` (``None``: all); failed queries are retried."""
        d = self.results.query(idx)
        if not d.size or float(np.abs(d).max()) < COAL_FAILED:  # NaN fails the test too
            return d
        idx = self.results.all_pairs if idx is None else idx
        bad = np.flatnonzero(~(np.abs(d) < COAL_FAILED))
        d = self._retry_failed_pairs(d, idx)
        self.results.refresh(idx[bad])
        return d

    def _self_pair_scales(self, gm: pin.GeometryModel, pairs: list[tuple[int, int]]) -> np.ndarray | None:
        obstacles = set(self.obstacle_ids.values())
        own = [k for k, (_, j) in enumerate(pairs) if j not in obstacles]
        if not (self.self_pair_scale and own):
            return None
        scale = np.ones(len(pairs))
        scale[own] = scaling.self_pair_scales(self.robot, gm, [pairs[k] for k in own])
        return scale if np.any(scale != 1.0) else None

    def _to_values(self, d: np.ndarray, idx: np.ndarray | None = None) -> np.ndarray:
        """F = s·d or s·d|d| (increasing in d) of every pair, or of the pairs ``idx``."""
        f = d * np.abs(d) if self.squared else d
        if self.pair_scale is not None:
            f = f * (self.pair_scale if idx is None else self.pair_scale[idx])
        return self.distance_scale * f if self.distance_scale != 1.0 else f

    def values(self, state: KinematicState, *, bound: float = math.inf, slack: float = math.inf) -> np.ndarray:
        """F = s·d or s·d|d| for every pair; culled pairs report F(d̲) (module doc).

        Parameters
        ----------
        bound:
            An upper bound on the smallest F of the other terms (``inf``: none).
        slack:
            Pairs with F(d̲) ≥ min(bound, smallest computed F) + slack may be culled; ``inf``
            (default) or ``culling=False``: every pair is queried.
        """
        if not (self.culling and math.isfinite(slack)) or len(self._results) < self.cull_min_pairs:
            d = self.pair_distances(state)
            self.culled = np.zeros(d.size, dtype=bool)
            self.n_computed = d.size
        else:
            d = self._culled_distances(state, bound, slack)
        self._d = d
        return self._to_values(d)

    def last_values(self) -> np.ndarray:
        """F of the last distances (after any repair by :meth:`rows`; F(d̲) for culled pairs)."""
        return self._to_values(self._d)

    def distances(self) -> np.ndarray:
        """Signed distances (metres) of the last :meth:`values` call (lower bounds d̲ for
        the :attr:`culled` pairs)."""
        return self._d

    def rows(self, state: KinematicState, idx: np.ndarray) -> np.ndarray:
        """∇F rows of the pairs ``idx`` (vectorised chain rule, see module doc).

        One (2K, 3) array of witness points [p₁; p₂] gives the normals, and one matrix
        product gives all K rows at once.
        """
        k = idx.size
        nv = state.model.nv
        if self.culled[idx].any():
            raise ValueError("rows(idx): idx holds culled pairs (no Coal query was made for them)")
        if k == 0:
            self._witness = np.zeros((0, 2, 3))
            self._normal = np.zeros((0, 3))
            return np.zeros((0, nv))
        d = self._d[idx]
        fast = self._kernel_rows(state, idx, d)
        if fast is not None:
            return fast
        # n = (p2 - p1)/d holds for d > 0 and (signed distance) d < 0 alike; read Coal's
        # normal only where the witness points (nearly) coincide.
        derived = float(np.abs(d).min()) >= self.coincident
        pts, coal_normal = self.results.witnesses(idx, normals=not derived)
        if derived or coal_normal is None:
            n = (pts[k:] - pts[:k]) / d[:, None]
        else:
            n = coal_normal
        if not math.isfinite(float(n.sum() + pts.sum())):  # Coal returned NaN witnesses
            n, pts = self._repair_witnesses(idx, d, n, pts)
            derived = False
        if self._suspect(d, n, pts, derived):  # issue 9: contradictory results re-queried or NaN
            d_before = d.copy()
            n, pts = checks.checked(self, idx, d, n, pts)
            if not np.array_equal(d, d_before, equal_nan=True):
                self._d[idx] = d
                self.revised = True
        n, pts = self._refine_witnesses(idx, d, n, pts)
        self._witness = pts.reshape(2, k, 3).transpose(1, 0, 2)  # (k, 2, 3) view: [p₁, p₂] per row
        self._normal = n
        # p₁ × n = p₂ × n (the witness points differ along n), so one moment serves both
        # bodies: ∇d = ([n; p₁ × n]ᵀ J) ⊙ (s_b − s_a).
        p1 = pts[:k]
        rows = (np.concatenate((n, _cross(p1, n)), axis=1) @ state.data.J) * self.pair_masks[idx]
        return self._scaled_rows(rows, d, idx)

    def _scaled_rows(self, rows: np.ndarray, d: np.ndarray, idx: np.ndarray) -> np.ndarray:
        """∇d rows → ∇F rows: mimic columns folded (J = J_ext E), then F = s·d or s·d|d|."""
        if self.mimic is not None:
            rows = rows @ self.mimic
        if self.pair_scale is not None:
            rows = rows * self.pair_scale[idx][:, None]
        if self.squared:
            rows *= (2.0 * self.distance_scale) * np.abs(d)[:, None]
        elif self.distance_scale != 1.0:
            rows *= self.distance_scale
        return rows

    def _kernel_rows(self, state: KinematicState, idx: np.ndarray, d: np.ndarray) -> np.ndarray | None:
        """:meth:`rows` by the compiled kernel (:func:`.coal_results.pair_rows`), or ``None``
        when the general path must run: no kernel, witnesses refined, a (nearly) touching row
        (Coal's normal needed), a non-finite value, or a row that fails the consistency test
        of :meth:`_suspect` (same test, same tolerances)."""
        results = self.results
        if not results.compiled or results.fallback or (self.refine_limit != -math.inf and self._any_refined):
            return None
        if self.pair_masks.shape[1] != state.data.J.shape[1]:
            return None
        k = idx.size
        rows = np.empty((k, self.pair_masks.shape[1]))
        n, pts = np.empty((k, 3)), np.empty((2 * k, 3))
        status, err, gap = coal_results.pair_rows(
            state.data, results.table, idx, d, self.pair_masks, self.coincident, rows, n, pts
        )
        check = self.pair_check
        if status != 0 or not (err <= check.normal_tol and gap <= check.gap_tol):
            return None
        self._witness = pts.reshape(2, k, 3).transpose(1, 0, 2)
        self._normal = n
        return self._scaled_rows(rows, d, idx)

    def witnesses(self, idx: np.ndarray) -> np.ndarray:
        """World witness points [p₁, p₂] of the rows of the last :meth:`rows` call,
        in the order of that call's ``idx`` (``idx`` must be those rows)."""
        if idx.size != self._witness.shape[0]:
            raise ValueError("witnesses(idx) must be called with the rows of the last rows() call")
        return self._witness
