r"""Collision-pair terms: signed Coal distances between robot geometries and obstacles, and
between two robot geometries (self-collision).

F = s·d (or the signed square s·d|d|, as in the paper's arm example), d being the signed
distance Coal computes (negative in penetration) and s = ``distance_scale``.

Gradient of a pair. Coal returns the witness points p₁ (on geometry 1, attached to joint a)
and p₂ (on geometry 2, joint b), and the normal n pointing from geometry 1 to geometry 2
(also when penetrating, with d < 0). With Pinocchio's WORLD-frame joint Jacobian
J_j = [J_v; J_ω] (velocity of the point at the world origin), the velocity of a point p is
J_v q̇ + J_ω q̇ × p, hence

.. math::

    \nabla d = \big(n^T J_v + (p \times n)^T J_\omega\big)\odot (s_b - s_a),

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
Exclusion is by relative mobility with respect to q only: an obstacle that moves in time
keeps its pairs (:meth:`CollisionPairs.keeps_fixed_pairs` is the hook).

Culling (exact, issue 10). Every geometry gets, once at construction, a bounding capsule
(segment [a, b] and radius r in its own frame, inflation/rounding included; a sphere when
a = b): from the vertices of a Convex/BVH, analytically for primitives, from the local AABB
otherwise; infinite for half-spaces and planes. Each step the robot capsules are placed from
the joint placements ``data.oMi`` and every pair gets the lower bound

.. math:: \underline d = \lVert c_b - \pi_{[a,b]}(c_b)\rVert - r_a - R_b \le d,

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

.. math::

    \frac{\partial d}{\partial t} = n^T\big(v + \omega \times (p_2 - c)\big),

negative when the obstacle approaches (v against n). It is the same formula as the gradient
with the obstacle as the moving body b (p₂ − p₁ ∥ n, so any point of the segment serves).
F = s·d gives ∂F/∂t = s·∂d/∂t, F = s·d|d| gives s·2|d|·∂d/∂t. Self pairs: 0.
"""

from __future__ import annotations

import math
import operator
import warnings
from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import coal
import numpy as np
import pinocchio as pin

from . import checks, refine
from .term import KinematicState

if TYPE_CHECKING:
    from ..robot import Robot

__all__ = ["CONTACT_DISTANCE", "CollisionPairs", "ExcludedPair", "mimic_map", "support_masks"]

_get_distance = operator.attrgetter("min_distance")
#: |distance| at or above this means Coal's query failed (EPA reports -DBL_MAX).
COAL_FAILED = 1e300
#: Floor on Coal's EPA (penetration) tolerance. Below 1e-6, EPA on curved shapes fails
#: often (cylinder–cylinder at 1e-10: ~10 % of penetrating poses report -DBL_MAX, ~3 %
#: a finite but wrong depth, e.g. -0.18 instead of -0.009) — silently, in the second case.
EPA_MIN_TOLERANCE = 1e-6
#: Coal queries of the smallest lower bounds made first to bound min F from above.
_SEED = 4
#: Subtracted from every lower bound (metres): covers the rounding of the bound's arithmetic.
BOUND_SLACK = 1e-9

#: An excluded pair at or below this signed distance (metres) is reported as in contact.
CONTACT_DISTANCE = 1e-4

_I1, _I2 = [1, 2, 0], [2, 0, 1]


@dataclass(frozen=True)
class ExcludedPair:
    """A pair left out of D: its geometries cannot move relative to each other.

    Attributes
    ----------
    label:
        ``"geometry 1 | geometry 2"``.
    distance:
        The signed distance (metres) at ``robot.q0`` — the same at every q.
    """

    label: str
    distance: float

    @property
    def in_contact(self) -> bool:
        """Touching or penetrating (distance ≤ :data:`CONTACT_DISTANCE`)."""
        return self.distance <= CONTACT_DISTANCE

    @property
    def penetrating(self) -> bool:
        """Overlapping (distance < 0): normal for a base resting in its mounting plate."""
        return self.distance < 0


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Row-wise cross product of (k, 3) arrays (np.cross is slow for small k)."""
    return a[:, _I1] * b[:, _I2] - a[:, _I2] * b[:, _I1]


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


class CollisionPairs:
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
    ) -> None:
        self.robot = robot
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
        movable = np.any(masks != 0, axis=1) | np.array([j in keep_all for _, j in candidates], dtype=bool)
        pairs = [p for p, keep in zip(candidates, movable, strict=True) if keep]
        fixed = [p for p, keep in zip(candidates, movable, strict=True) if not keep]
        #: pairs left out of D (constant distance), with their distance at robot.q0
        self.excluded: list[ExcludedPair] = self._fixed_pair_report(gm, fixed)
        for i, j in pairs:
            gm.addCollisionPair(pin.CollisionPair(i, j))
        self.geometry_model = gm
        self.geometry_data = pin.GeometryData(gm)
        self._configure_requests()
        self._results = list(self.geometry_data.distanceResults)
        self.pair_geoms = np.array(pairs, dtype=int).reshape(-1, 2)
        self.pair_joints = joints[movable]
        self.labels = [f"{gos[i].name} | {gos[j].name}" for i, j in pairs]
        self.pair_masks = masks[movable]
        #: pairs whose witnesses are refined exactly in :meth:`rows` (a cylinder: see refine.py)
        self.refined = np.array([refine.refinable(gos[i].geometry, gos[j].geometry) for i, j in pairs], dtype=bool)
        self._any_refined = bool(self.refined.any())
        #: per pair: index of its obstacle (geometry 2) in :attr:`obstacle_names`, −1 for self pairs
        obstacle_index = {gid: k for k, gid in enumerate(self.obstacle_ids.values())}
        self.pair_obstacle = np.array([obstacle_index.get(j, -1) for _, j in pairs], dtype=int)
        self._scene_version = getattr(self.scene, "version", 0)
        self._scene_structure = getattr(self.scene, "structure_version", 0)
        self._build_bounds(robot_ids, pairs)
        self._all_active = True
        self.culled = np.zeros(len(pairs), dtype=bool)

    def _build_bounds(self, robot_ids: list[int], pairs: list[tuple[int, int]]) -> None:
        """Bounding capsules of the robot geometries (in their joint frames) and bounding
        spheres of the obstacles (in the world), once per build (see module doc)."""
        gos = self.geometry_model.geometryObjects
        caps = {g: bounding_capsule(gos[g].geometry) for g in {g for pair in pairs for g in pair}}
        # every robot geometry of a pair, in pair order (robot-obstacle block first)
        geoms = list(
            dict.fromkeys([i for i, _ in pairs] + [j for i, j in pairs if j not in self.obstacle_ids.values()])
        )
        slot = {g: k for k, g in enumerate(geoms)}
        joints = sorted({int(gos[g].parentJoint) for g in geoms})
        self._bound_joints = joints
        self._geom_joint = np.array([joints.index(int(gos[g].parentJoint)) for g in geoms], dtype=int)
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
        self._obs_radius = np.zeros(len(names))
        for name in names:
            self._place_obstacle_bound(name)
        # the robot–obstacle pairs come first (build order): a dense (G × K) block of bounds,
        # gathered when some of its pairs are excluded (fixed pairs)
        obstacle_slot = {oid: self._obstacle_slot[n] for n, oid in self.obstacle_ids.items()}
        self._n_robot_obs = sum(1 for _, j in pairs if j in obstacle_slot)
        n_obs = len(names)
        G = len({i for i, _ in pairs[: self._n_robot_obs]}) if n_obs else 0
        self._block_shape = (G, n_obs)
        flat = np.array([slot[i] * n_obs + obstacle_slot[j] for i, j in pairs[: self._n_robot_obs]], dtype=int)
        if not np.all(flat < G * n_obs):
            raise RuntimeError("robot–obstacle pairs must come before the self pairs (culling bounds)")
        self._block_index = None if np.array_equal(flat, np.arange(G * n_obs)) else flat
        self._self_a = np.array([slot[i] for i, _ in pairs[self._n_robot_obs :]], dtype=int)
        self._self_b = np.array([slot[j] for _, j in pairs[self._n_robot_obs :]], dtype=int)
        # r_a + r_b (the capsule half-length of b is added per step) and the rounding slack
        self._self_reach = self._radius[self._self_a] + self._radius[self._self_b] + BOUND_SLACK
        self._refresh_obstacle_cache()

    def _refresh_obstacle_cache(self) -> None:
        """q-independent parts of the robot × obstacle bounds (after obstacles moved)."""
        self._obs_centre_t = np.ascontiguousarray(self._obs_centre.T)
        self._obs_norm2 = (self._obs_centre * self._obs_centre).sum(axis=1)[None, :]
        G = self._block_shape[0] if hasattr(self, "_block_shape") else 0
        self._obs_reach = self._radius[:G, None] + self._obs_radius[None, :] + BOUND_SLACK

    def _place_obstacle_bound(self, name: str) -> None:
        """World bounding sphere of an obstacle (centre of its capsule, radius r + half-length)."""
        a, b, r = self._obs_local[self._obstacle_slot[name]]
        M = self.geometry_model.geometryObjects[self.obstacle_ids[name]].placement
        k = self._obstacle_slot[name]
        self._obs_centre[k] = M.act(0.5 * (a + b))
        self._obs_radius[k] = r + 0.5 * float(np.linalg.norm(b - a))

    def _fixed_pair_report(self, gm: pin.GeometryModel, fixed: list[tuple[int, int]]) -> list[ExcludedPair]:
        """Signed distances at ``robot.q0`` of the pairs ``fixed`` (constant in q)."""
        if not fixed:
            return []
        model = self.robot.model
        data = model.createData()
        pin.framesForwardKinematics(model, data, self.robot.q0)
        gdata = pin.GeometryData(gm)
        pin.updateGeometryPlacements(model, data, gm, gdata)
        req = coal.DistanceRequest()
        req.gjk_tolerance = self.tolerance
        req.epa_tolerance = self.epa_tolerance
        gos, out = gm.geometryObjects, []
        for i, j in fixed:
            res = coal.DistanceResult()
            Mi, Mj = gdata.oMg[i], gdata.oMg[j]
            coal.distance(
                gos[i].geometry,
                coal.Transform3s(Mi.rotation, Mi.translation),
                gos[j].geometry,
                coal.Transform3s(Mj.rotation, Mj.translation),
                req,
                res,
            )
            out.append(ExcludedPair(f"{gos[i].name} | {gos[j].name}", float(res.min_distance)))
        return out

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
        if not self._all_active:
            for k in range(len(self._results)):
                self.geometry_data.activateCollisionPair(k)
            self._all_active = True
        if self._results:
            pin.computeDistances(self.geometry_model, self.geometry_data)
        d = np.fromiter(map(_get_distance, self._results), float, len(self._results))
        return d if np.all(np.abs(d) < COAL_FAILED) else self._retry_failed_pairs(d, np.arange(d.size))

    def lower_bounds(self, state: KinematicState) -> np.ndarray:
        """Lower bounds d̲ ≤ d (metres) of every pair from the bounding capsules (module doc).

        Needs ``data.oMi`` at ``state`` (forward kinematics); no Coal query. The squared
        point–segment distances of the (robot geometry × obstacle) block come from one matrix
        product, ‖c − a − t e‖² = ‖c‖² − 2cᵀa + ‖a‖² − 2t(cᵀe − aᵀe) + t²‖e‖², which loses up
        to ~1e-15·‖c‖² to rounding; ``BOUND_SLACK`` (1e-9 m) is subtracted to keep d̲ ≤ d.
        """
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

    def _to_values(self, d: np.ndarray) -> np.ndarray:
        """F = s·d or s·d|d| (increasing in d)."""
        f = d * np.abs(d) if self.squared else d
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

    def _culled_distances(self, state: KinematicState, bound: float, slack: float) -> np.ndarray:
        pin.updateGeometryPlacements(state.model, state.data, self.geometry_model, self.geometry_data)
        lower = self.lower_bounds(state)
        lower_f = self._to_values(lower)
        d = lower.copy()
        computed = np.zeros(d.size, dtype=bool)
        # the pairs of the smallest bounds first: they give an upper bound on min F
        seed = np.argpartition(lower_f, _SEED - 1)[:_SEED] if d.size > _SEED else np.arange(d.size)
        self._query(seed, d, computed)
        upper = float(self._to_values(d[seed]).min())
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
        """Coal distances of the pairs ``idx`` only (one ``computeDistances`` on them)."""
        if not idx.size:
            return
        gd = self.geometry_data
        gd.deactivateAllCollisionPairs()
        self._all_active = False
        activate = gd.activateCollisionPair
        sel = idx.tolist()
        # (de)activating pairs and one computeDistances beat one pinocchio.computeDistance call
        # per pair (A/B in one process: K = 100 obstacles 712 vs 743 µs, K = 300 1454 vs 1558 µs)
        for k in sel:
            activate(k)
        pin.computeDistances(self.geometry_model, gd)
        res = self._results
        dk = np.fromiter((res[k].min_distance for k in sel), float, len(sel))
        if not np.all(np.abs(dk) < COAL_FAILED):
            dk = self._retry_failed_pairs(dk, idx)
        d[idx] = dk
        computed[idx] = True

    def distances(self) -> np.ndarray:
        """Signed distances (metres) of the last :meth:`values` call (lower bounds d̲ for
        the :attr:`culled` pairs)."""
        return self._d

    def _retry_failed_pairs(self, d: np.ndarray, idx: np.ndarray) -> np.ndarray:
        """Re-run pairs whose Coal query failed (hardening, issue 5); ``d[j]`` is pair ``idx[j]``.

        EPA can fail in penetration (seen: cylinder–cylinder, mostly at tolerances below
        1e-6) and then reports ∓DBL_MAX with witness points at ±1e307. Such pairs are
        recomputed with looser GJK/EPA tolerances (1e-5, 1e-4); a pair that still fails
        becomes NaN, so that D is NaN and the controller returns its fallback.
        """
        reqs = self.geometry_data.distanceRequests
        for j in np.flatnonzero(~(np.abs(d) < COAL_FAILED)):
            k = int(idx[j])
            req = reqs[k]
            for tol in (1e-5, 1e-4):
                if tol <= self.epa_tolerance:
                    continue
                req.gjk_tolerance = req.epa_tolerance = tol
                try:
                    pin.computeDistance(self.geometry_model, self.geometry_data, k)
                finally:
                    req.gjk_tolerance = self.tolerance
                    req.epa_tolerance = self.epa_tolerance
                d[j] = self._results[k].min_distance
                if abs(d[j]) < COAL_FAILED:
                    break
            if not abs(d[j]) < COAL_FAILED:
                d[j] = math.nan
        return d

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
        sel = operator.itemgetter(*idx.tolist())(self._results) if k > 1 else (self._results[int(idx[0])],)
        pts = np.array([r.getNearestPoint1() for r in sel] + [r.getNearestPoint2() for r in sel])
        # n = (p2 - p1)/d holds for d > 0 and (signed distance) d < 0 alike; read Coal's
        # normal only where the witness points (nearly) coincide.
        derived = float(np.abs(d).min()) >= self.coincident
        if derived:
            n = (pts[k:] - pts[:k]) / d[:, None]
        else:
            n = np.array([r.normal for r in sel])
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
        if self.mimic is not None:
            rows = rows @ self.mimic
        if self.squared:
            rows *= (2.0 * self.distance_scale) * np.abs(d)[:, None]
        elif self.distance_scale != 1.0:
            rows *= self.distance_scale
        return rows

    def _refine_witnesses(self, idx: np.ndarray, d: np.ndarray, n: np.ndarray, pts: np.ndarray):
        """Exact witness points and normal of the separated cylinder rows (:mod:`.refine`).

        GJK's normal on a cylinder is accurate only to ~√(2ρτ)/d (∇F errors 1e-4…4e-3 at τ = 1e-10);
        Newton on the cylinder's slab angle makes it exact (≤ 1e-7 measured). Rows with d below
        ``self.coincident`` (nearly touching) or penetrating, or with F above :attr:`refine_limit`,
        keep Coal's answer; d is not changed.
        """
        if self.refine_limit == -math.inf or not self._any_refined:  # the controller's default path
            return n, pts
        sel = self.refined[idx] & (d > self.coincident)
        if self.refine_limit < math.inf:
            sel &= self.last_values()[idx] <= self.refine_limit
        sel = np.flatnonzero(sel)
        if sel.size == 0:
            return n, pts
        k = idx.size
        n, pts = n.copy(), pts.copy()
        gos, oMg = self.geometry_model.geometryObjects, self.geometry_data.oMg
        for j in sel:
            ga, gb = (int(x) for x in self.pair_geoms[idx[j]])
            out = refine.refine_pair(
                (gos[ga].geometry, gos[gb].geometry),
                (oMg[ga], oMg[gb]),
                pts[j],
                pts[k + j],
                float(d[j]),
                tolerance=self.tolerance,
            )
            if out is not None:
                pts[j], pts[k + j], n[j] = out
        return n, pts

    def _suspect(self, d: np.ndarray, n: np.ndarray, pts: np.ndarray, derived: bool) -> bool:
        """Whether :func:`checks.inconsistent` may flag a row (then :func:`checks.checked` runs).

        Where n = (p₂ − p₁)/d, ‖p₂ − p₁‖ − |d| = (‖n‖ − 1)|d|, so both of its tests read
        ‖n‖ alone (one pass instead of two; 2e-16 rounding against tolerances ≥ 1e-9).
        """
        if not derived:  # n was read from Coal (or repaired): the full test
            k = d.size
            return bool(checks.inconsistent(d, pts[:k], pts[k:], n, self.pair_check).any())
        err = np.abs(np.sqrt((n * n).sum(axis=1)) - 1.0)
        check = self.pair_check
        return not (float(err.max()) <= check.normal_tol and float((err * np.abs(d)).max()) <= check.gap_tol)

    def witnesses(self, idx: np.ndarray) -> np.ndarray:
        """World witness points [p₁, p₂] of the rows of the last :meth:`rows` call,
        in the order of that call's ``idx`` (``idx`` must be those rows)."""
        if idx.size != self._witness.shape[0]:
            raise ValueError("witnesses(idx) must be called with the rows of the last rows() call")
        return self._witness

    def obstacle_twists(self) -> tuple[np.ndarray, np.ndarray] | None:
        """World twists [v; ω] (n_obstacles × 6) and frame origins c (n_obstacles × 3) of the
        obstacles, in :attr:`obstacle_names` order; ``None`` when every obstacle is at rest."""
        if self.scene is None or not self.obstacle_names:
            return None
        version = getattr(self.scene, "version", None)
        cached = getattr(self, "_twist_cache", None)
        # rebuilt only when the scene changed (A/B in one process, filter median: K = 100 obstacles
        # 810 → 761 µs, K = 300 1378 → 1261 µs)
        if cached is not None and version is not None and cached[0] == version:
            return cached[1]
        obstacles = [self.scene[name] for name in self.obstacle_names]
        twists = np.array([o.velocity for o in obstacles], dtype=float)
        out = (twists, np.array([o.pose.translation for o in obstacles], dtype=float)) if twists.any() else None
        self._twist_cache = (version, out)
        return out

    def time_derivative(self, idx: np.ndarray) -> np.ndarray:
        """∂F/∂t of the pairs ``idx`` of the last :meth:`rows` call (module doc; 0 for self
        pairs and when every obstacle is at rest)."""
        out = np.zeros(idx.size)
        if idx.size != self._witness.shape[0]:
            raise ValueError("time_derivative(idx) must be called with the rows of the last rows() call")
        moving = self.obstacle_twists()
        if moving is None or idx.size == 0:
            return out
        twists, origins = moving
        obs = self.pair_obstacle[idx]
        sel = np.flatnonzero(obs >= 0)
        if not sel.size:
            return out
        o = obs[sel]
        p2 = self._witness[sel, 1]
        point_velocity = twists[o, :3] + _cross(twists[o, 3:], p2 - origins[o])
        dd = (self._normal[sel] * point_velocity).sum(axis=1)
        if self.squared:
            dd *= (2.0 * self.distance_scale) * np.abs(self._d[idx[sel]])
        elif self.distance_scale != 1.0:
            dd *= self.distance_scale
        out[sel] = dd
        return out

    def _repair_witnesses(self, idx: np.ndarray, d: np.ndarray, n: np.ndarray, pts: np.ndarray):
        """Recompute pairs whose witness points / normal came back non-finite (hardening).

        Seen with Coal 3: a box (geometry 1) and a sphere whose centre lies exactly on a
        box face give a finite penetration depth but NaN witness points and normal. The
        pair is queried again with the geometries swapped (sphere–box works), then with
        the second body shifted by 1e-9 m; a pair that still fails keeps NaN rows, so ∇D
        is NaN and the controller returns its fallback.
        """
        k = idx.size
        n, pts = n.copy(), pts.copy()
        gos, oMg = self.geometry_model.geometryObjects, self.geometry_data.oMg
        req = coal.DistanceRequest()
        req.gjk_tolerance = self.tolerance
        req.epa_tolerance = self.epa_tolerance
        bad = ~np.isfinite(n).all(axis=1) | ~np.isfinite(pts[:k]).all(axis=1) | ~np.isfinite(pts[k:]).all(axis=1)
        for j in np.flatnonzero(bad):
            ga, gb = (int(x) for x in self.pair_geoms[idx[j]])
            Ma, Mb = oMg[ga], oMg[gb]
            for shift in (0.0, 1e-9):
                res = coal.DistanceResult()
                Tb = coal.Transform3s(Mb.rotation, Mb.translation + shift)
                coal.distance(
                    gos[gb].geometry, Tb, gos[ga].geometry, coal.Transform3s(Ma.rotation, Ma.translation), req, res
                )
                p1, p2 = np.asarray(res.getNearestPoint2()), np.asarray(res.getNearestPoint1()) - shift
                nn = (p2 - p1) / d[j] if abs(d[j]) >= self.coincident else -np.asarray(res.normal)
                if np.all(np.isfinite(nn)) and np.all(np.isfinite(p1)) and np.all(np.isfinite(p2)):
                    n[j], pts[j], pts[k + j] = nn, p1, p2
                    break
        return n, pts
