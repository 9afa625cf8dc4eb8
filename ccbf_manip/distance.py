r"""The configuration-space distance D(q) of the paper (§IV-A, "The function D").

The constraints are m scalar functions F_i(q) ≥ 0 (paper §IV-A):

* **pair terms**: the signed Coal distance d_k(q) between a robot collision geometry
  and an obstacle, or between two robot geometries (self-collision), optionally
  signed-squared (F = d·|d|, as in the paper's arm example), times ``distance_scale``;
* **joint-limit terms**: g·(q_i − q_min,i) and g·(q_max,i − q_i) for every 1-DoF joint
  with finite limits;
* **user terms**: any callable giving values and Jacobian rows (e.g. the drones'
  vertical-cylinder inter-robot distance).

They are folded into one function by the averaged, shift-stabilised softmin

.. math::

    \min{}^h_i F_i = F_{\min} - h \ln\Big(\frac1m \sum_i e^{-(F_i - F_{\min})/h}\Big),
    \qquad D(q) = \min{}^h_i F_i(q) - \delta,

with :math:`\min_i F_i \le \min^h_i F_i \le \min_i F_i + h\ln m`, so that δ ≥ h ln m
makes D > 0 imply F_i > 0 for every i. Its gradient is the softmax-weighted sum
:math:`\nabla D = \sum_i w_i \nabla F_i`, :math:`w_i \propto e^{-(F_i - F_{\min})/h}`.

Gradient of a pair term. Coal returns the witness points p₁ (on geometry 1, attached
to joint a) and p₂ (on geometry 2, joint b), and the normal n pointing from geometry 1
to geometry 2 (also when penetrating, with d < 0). With Pinocchio's WORLD-frame joint
Jacobian J_j = [J_v; J_ω] (velocity of the point at the world origin), the velocity of a
point p is J_v q̇ + J_ω q̇ × p, hence

.. math::

    \nabla d = \big(n^T J_v + (p \times n)^T J_\omega\big)\odot (s_b - s_a),

where p is either witness point (p₁ × n = p₂ × n since p₂ − p₁ = d·n) and s_j masks
the columns that move joint j. All rows are computed at once with NumPy; when only ∇D
is needed, rows whose softmax weight is below e^{-cutoff} times the largest (default
e^{-30} ≈ 1e-13) are skipped.
"""

from __future__ import annotations

import math
import operator
import warnings
from dataclasses import dataclass
from typing import Callable, Sequence

import coal
import numpy as np
import pinocchio as pin

from .robot import Robot
from .terms import checks as _checks

__all__ = ["DistanceField", "Evaluation", "CustomTerm", "softmin"]

_get_distance = operator.attrgetter("min_distance")
#: |distance| at or above this means Coal's query failed (EPA reports -DBL_MAX).
_COAL_FAILED = 1e300
#: Floor on Coal's EPA (penetration) tolerance. Below 1e-6, EPA on curved shapes fails
#: often (cylinder–cylinder at 1e-10: ~10 % of penetrating poses report -DBL_MAX, ~3 %
#: a finite but wrong depth, e.g. -0.18 instead of -0.009) — silently, in the second case.
_EPA_MIN_TOLERANCE = 1e-6


def softmin(values: np.ndarray, h: float) -> tuple[float, np.ndarray]:
    r"""Averaged, shift-stabilised softmin and its gradient (the softmax weights).

    .. math:: \min{}^h(g) = g_{\min} - h\ln\Big(\frac1m\sum_k e^{-(g_k-g_{\min})/h}\Big)

    Every exponent is ≤ 0 and at least one is 0, so neither overflow nor log(0) occurs
    (paper §IV-A).

    Returns
    -------
    (value, weights):
        The softmin and ∂softmin/∂g_k (non-negative, summing to 1).
    """
    g = np.asarray(values, dtype=float)
    gmin = g.min()
    e = np.exp(-(g - gmin) / h)
    s = e.sum()
    return float(gmin - h * math.log(s / g.size)), e / s


@dataclass(frozen=True)
class CustomTerm:
    """User constraint functions F(q) ≥ 0 with their Jacobian.

    Attributes
    ----------
    labels:
        One label per row.
    fn:
        ``fn(q) -> (values, jacobian)`` with shapes (k,) and (k, nv).
    geometric:
        Whether the values are geometric distances in metres (then they count in the
        reported true minimum distance).
    """

    labels: tuple[str, ...]
    fn: Callable[[np.ndarray], tuple[np.ndarray, np.ndarray]]
    geometric: bool = False


@dataclass
class Evaluation:
    """D, ∇D and every F_i at one configuration.

    Attributes
    ----------
    D, gradient:
        D(q) = softmin_h(F) − δ and ∇D (size nv).
    softmin:
        softmin_h(F) (without the margin).
    values, weights:
        F_i (size m) and the softmax weights w_i = ∂D/∂F_i.
    jacobian:
        ∇F_i as rows (m × nv). With ``full_jacobian=False`` the rows of pair terms whose
        weight is negligible are zero; ``computed`` marks the rows that were filled.
    labels:
        What each row is, e.g. ``"panda_link3_0 | wall"`` or ``"joint2 lower"``.
    min_distance, min_label:
        The true minimum geometric distance (metres) over pair terms (and geometric user
        terms) and its label; ``inf`` if there is none.
    """

    D: float
    gradient: np.ndarray
    softmin: float
    values: np.ndarray
    weights: np.ndarray
    jacobian: np.ndarray
    computed: np.ndarray
    labels: list[str]
    min_distance: float
    min_label: str | None

    @property
    def closest(self) -> str:
        """Label of the smallest F_i."""
        return self.labels[int(np.argmin(self.values))]


class DistanceField:
    """The configuration-space distance D(q) of a robot in a scene (paper §IV-A).

    Parameters
    ----------
    robot:
        The robot (its collision model is copied; the robot is not modified).
    scene:
        Obstacles; each robot geometry is paired with each obstacle. ``None``: none.
    smoothing:
        Softmin temperature h (in the units of F).
    margin:
        δ. ``None`` picks δ = h ln m, the smallest value for which D > 0 ⇒ every F_i > 0.
        A smaller explicit δ triggers a warning.
    self_collision:
        Add robot–robot pairs (all pairs minus adjacent links and SRDF-disabled pairs).
    joint_limits:
        Add the joint-limit terms.
    joint_limit_gain:
        g in g·(q − q_min); scalar or one value per 1-DoF joint with limits.
    squared:
        Use signed squared distances F = d·|d| (the paper's arm example, in m²).
    distance_scale:
        Multiplies every pair term.
    terms:
        Extra :class:`CustomTerm` objects.
    robot_geometries:
        Indices (or names) of robot collision geometries to use (default: all).
    cutoff:
        Pair rows with (F_i − F_min)/h > cutoff (weight < e^-cutoff relative to the
        largest, 1e-13 by default) are skipped when only ∇D is needed.
    tolerance:
        Coal's GJK/EPA tolerance (metres). Distances, and so finite-difference checks of
        the gradients, are only as accurate as this. EPA (penetration depth) never uses
        less than 1e-6: tighter EPA tolerances make Coal return wrong depths.
    """

    def __init__(
        self,
        robot: Robot,
        scene=None,
        *,
        smoothing: float = 0.01,
        margin: float | None = None,
        self_collision: bool = False,
        joint_limits: bool = True,
        joint_limit_gain: float | Sequence[float] = 1.0,
        squared: bool = False,
        distance_scale: float = 1.0,
        terms: Sequence[CustomTerm] = (),
        robot_geometries: Sequence[int | str] | None = None,
        cutoff: float = 30.0,
        tolerance: float = 1e-10,
    ) -> None:
        if not (np.isfinite(smoothing) and smoothing > 0):
            raise ValueError(f"smoothing h must be a finite number > 0, got {smoothing}")
        if not (np.isfinite(distance_scale) and distance_scale > 0):
            raise ValueError(f"distance_scale must be > 0, got {distance_scale}")
        self.robot = robot
        self.scene = scene
        self.h = float(smoothing)
        self.squared = bool(squared)
        self.distance_scale = float(distance_scale)
        self.self_collision = bool(self_collision)
        self.terms = tuple(terms)
        self.cutoff = float(cutoff)
        self._geom_sel = robot_geometries
        self.tolerance = float(tolerance)
        self._epa_tolerance = max(self.tolerance, _EPA_MIN_TOLERANCE)
        # below this |d| the witness points (nearly) coincide: read Coal's normal instead
        self._coincident = 1e3 * self.tolerance
        self._pair_check = _checks.PairCheck.for_tolerance(self.tolerance)  # issue 9: checked Coal results
        self._manifold = _checks.manifold_blocks(robot.model)
        self._build_geometry()
        self._build_limits(joint_limits, joint_limit_gain)
        self.labels = self._pair_labels + self._limit_labels + [lab for t in self.terms for lab in t.labels]
        self.m = len(self.labels)
        self._lim_rows = len(self._pair_labels) + np.arange(self._lim_q.size)
        if self.m == 0:
            raise ValueError("the distance field has no terms: add obstacles, joint limits or custom terms")
        bound = self.h * math.log(self.m)
        if margin is None:
            self.margin = bound
        else:
            if not np.isfinite(margin):
                raise ValueError(f"margin must be finite, got {margin}")
            self.margin = float(margin)
            if self.margin < bound:
                warnings.warn(
                    f"margin δ = {self.margin:g} < h·ln m = {bound:g} (h = {self.h:g}, m = {self.m}): "
                    "D > 0 no longer implies that every F_i > 0",
                    stacklevel=2,
                )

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

    def _build_geometry(self) -> None:
        robot = self.robot
        gm = robot.collision_model.copy()
        robot_ids = self._select_geometries()
        self._obstacle_ids: dict[str, int] = {}
        pairs: list[tuple[int, int]] = []
        obstacles = list(self.scene) if self.scene is not None else []
        for obs in obstacles:
            go = pin.GeometryObject(obs.name, 0, 0, pin.SE3(obs.pose), obs.geometry())
            self._obstacle_ids[obs.name] = gm.addGeometryObject(go)
        for i in robot_ids:
            for oid in self._obstacle_ids.values():
                pairs.append((i, oid))
        if self.self_collision:
            sel = set(robot_ids)
            pairs += [(i, j) for i, j in robot.self_collision_pairs() if i in sel and j in sel]
        for i, j in pairs:
            gm.addCollisionPair(pin.CollisionPair(i, j))
        self.geometry_model = gm
        self.data = robot.model.createData()
        self.geometry_data = pin.GeometryData(gm)
        for req in self.geometry_data.distanceRequests:
            req.gjk_tolerance = self.tolerance
            req.epa_tolerance = self._epa_tolerance
            # Coal's default warm start (cached GJK guess) makes the computed distance
            # depend on the previous query by more than the tolerance (seen: 3e-4 m on
            # UR5 hulls), i.e. D(q) would not be a function of q. Start GJK afresh.
            req.gjk_initial_guess = coal.GJKInitialGuess.DefaultGuess
            # Pinocchio sets this deprecated flag to True and Coal still honours it; the
            # setter warns (a SystemError under -W error), hence the local filter.
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", DeprecationWarning)
                req.enable_cached_gjk_guess = False
        self._results = list(self.geometry_data.distanceResults)
        gos = gm.geometryObjects
        self._pair_geoms = np.array(pairs, dtype=int).reshape(-1, 2)
        self._pair_joints = np.array([[gos[i].parentJoint, gos[j].parentJoint] for i, j in pairs], dtype=int).reshape(-1, 2)
        self._pair_labels = [f"{gos[i].name} | {gos[j].name}" for i, j in pairs]
        self._all_pairs = np.arange(len(pairs))
        self._masks = _support_masks(robot.model)
        self._pair_masks = self._masks[self._pair_joints[:, 1]] - self._masks[self._pair_joints[:, 0]]
        self._scene_version = getattr(self.scene, "version", 0)
        self._scene_structure = getattr(self.scene, "structure_version", 0)

    def _build_limits(self, enabled: bool, gain) -> None:
        model = self.robot.model
        rows_q, rows_v, signs, labels = [], [], [], []
        if enabled:
            for j in range(1, model.njoints):
                if model.nqs[j] != 1 or model.nvs[j] != 1:
                    continue
                iq, iv = model.idx_qs[j], model.idx_vs[j]
                lo, hi = model.lowerPositionLimit[iq], model.upperPositionLimit[iq]
                if not (np.isfinite(lo) and np.isfinite(hi)) or hi - lo > 1e9:
                    continue
                for sign, which in ((1.0, "lower"), (-1.0, "upper")):
                    rows_q.append(iq)
                    rows_v.append(iv)
                    signs.append(sign)
                    labels.append(f"{model.names[j]} {which}")
        self._lim_q = np.array(rows_q, dtype=int)
        self._lim_v = np.array(rows_v, dtype=int)
        self._lim_sign = np.array(signs)
        lo = np.asarray(model.lowerPositionLimit)[self._lim_q]
        hi = np.asarray(model.upperPositionLimit)[self._lim_q]
        self._lim_ref = np.where(self._lim_sign > 0, lo, hi)
        g = np.broadcast_to(np.asarray(gain, dtype=float), (len(rows_q) // 2,)) if rows_q else np.zeros(0)
        if np.any(~np.isfinite(g)) or np.any(g <= 0):
            raise ValueError(f"joint_limit_gain must be > 0 and finite, got {gain}")
        self._lim_gain = np.repeat(g, 2)
        self._lim_coef = self._lim_gain * self._lim_sign  # dF/dq of each limit row
        self._limit_labels = labels

    # ------------------------------------------------------------------ scene sync
    def _sync_scene(self) -> None:
        scene = self.scene
        if scene is None:
            return
        if getattr(scene, "structure_version", 0) != self._scene_structure:
            self._build_geometry()
            self.labels = self._pair_labels + self._limit_labels + [lab for t in self.terms for lab in t.labels]
            if len(self.labels) != self.m:
                raise RuntimeError("the scene's obstacles changed count: build a new DistanceField")
            return
        if scene.version != self._scene_version:
            gos = self.geometry_model.geometryObjects
            moved = scene.changed_since(self._scene_version) if hasattr(scene, "changed_since") else scene.names
            for name in moved:
                gos[self._obstacle_ids[name]].placement = pin.SE3(scene[name].pose)
            self._scene_version = scene.version

    # ------------------------------------------------------------------ evaluation
    def pair_distances(self, q: np.ndarray) -> np.ndarray:
        """Signed Coal distances (metres) of every pair at q (updates kinematics)."""
        self._sync_scene()
        model, data = self.robot.model, self.data
        _checks.check_manifold(np.asarray(q, dtype=float), self._manifold)  # issue 9: off-manifold q → contradictory Coal results
        pin.computeJointJacobians(model, data, q)
        pin.updateGeometryPlacements(model, data, self.geometry_model, self.geometry_data)
        if self._results:
            pin.computeDistances(self.geometry_model, self.geometry_data)
        d = np.fromiter(map(_get_distance, self._results), float, len(self._results))
        return d if np.all(np.abs(d) < _COAL_FAILED) else self._retry_failed_pairs(d)

    def _retry_failed_pairs(self, d: np.ndarray) -> np.ndarray:
        """Re-run pairs whose Coal query failed (hardening, issue 5).

        EPA can fail in penetration (seen: cylinder–cylinder, mostly at tolerances below
        1e-6) and then reports ∓DBL_MAX with witness points at ±1e307. Such pairs are
        recomputed with looser GJK/EPA tolerances (1e-5, 1e-4); a pair that still fails
        becomes NaN, so that D is NaN and the controller returns its fallback.
        """
        reqs = self.geometry_data.distanceRequests
        for k in np.flatnonzero(~(np.abs(d) < _COAL_FAILED)):
            req = reqs[int(k)]
            for tol in (1e-5, 1e-4):
                if tol <= self._epa_tolerance:
                    continue
                req.gjk_tolerance = req.epa_tolerance = tol
                try:
                    pin.computeDistance(self.geometry_model, self.geometry_data, int(k))
                finally:
                    req.gjk_tolerance = self.tolerance
                    req.epa_tolerance = self._epa_tolerance
                d[k] = self._results[int(k)].min_distance
                if abs(d[k]) < _COAL_FAILED:
                    break
            if not abs(d[k]) < _COAL_FAILED:
                d[k] = math.nan
        return d

    def evaluate(self, q: np.ndarray, *, full_jacobian: bool = True) -> Evaluation:
        """Evaluate D, ∇D and every F_i at q (see the module docstring for the math).

        Parameters
        ----------
        full_jacobian:
            Compute every row of ∇F. ``False`` (what the controller uses) skips pair rows
            whose softmax weight is below e^-cutoff; their rows are left at zero and
            ``Evaluation.computed`` is False for them.
        """
        q = np.asarray(q, dtype=float)
        d = self.pair_distances(q)
        npair, nlim = d.size, self._lim_q.size
        f_pair = d * np.abs(d) if self.squared else d
        if self.distance_scale != 1.0:
            f_pair = self.distance_scale * f_pair
        parts = [f_pair, self._lim_coef * (q[self._lim_q] - self._lim_ref)]
        user = [self._call_term(t, q) for t in self.terms]
        values = np.concatenate(parts + [u[0] for u in user])
        smin, w = softmin(values, self.h)
        jac = np.zeros((self.m, self.robot.nv))
        computed = np.ones(self.m, dtype=bool)
        if npair:
            if full_jacobian:
                idx = self._all_pairs
            else:
                active = f_pair <= values.min() + self.cutoff * self.h
                computed[:npair] = active
                idx = np.flatnonzero(active)
            dk = d[idx]
            jac[idx] = self._pair_rows(idx, dk)  # repairs dk in place (issue 9)
            if not np.array_equal(dk, d[idx], equal_nan=True):  # a re-queried pair changed F_i: softmin again
                d[idx] = dk
                values[idx] = dk * np.abs(dk) * self.distance_scale if self.squared else dk * self.distance_scale
                smin, w = softmin(values, self.h)
        if nlim:
            jac[self._lim_rows, self._lim_v] = self._lim_coef
        row = npair + nlim
        for vals, J in user:
            jac[row : row + vals.size] = J
            row += vals.size
        grad = w @ jac
        dmin, dlabel = self._min_distance(d, user)
        return Evaluation(smin - self.margin, grad, smin, values, w, jac, computed, self.labels, dmin, dlabel)

    __call__ = evaluate

    def _min_distance(self, d: np.ndarray, user) -> tuple[float, str | None]:
        """The true minimum geometric distance and its label."""
        best, label = math.inf, None
        if d.size:
            k = int(d.argmin())
            best, label = float(d[k]), self._pair_labels[k]
        for t, (vals, _) in zip(self.terms, user):
            if t.geometric and vals.size:
                k = int(vals.argmin())
                if vals[k] < best:
                    best, label = float(vals[k]), t.labels[k]
        return best, label

    def _pair_rows(self, idx: np.ndarray, d: np.ndarray) -> np.ndarray:
        """∇F rows of the pair terms ``idx`` (vectorised chain rule, see module doc).

        One (2K, 3) array of witness points [p₁; p₂] gives the normals, and one matrix
        product gives all K rows at once.
        """
        k = idx.size
        if k == 0:
            return np.zeros((0, self.robot.nv))
        res = self._results
        sel = [res[i] for i in idx]
        pts = np.array([r.getNearestPoint1() for r in sel] + [r.getNearestPoint2() for r in sel])
        # n = (p2 - p1)/d holds for d > 0 and (signed distance) d < 0 alike; read Coal's
        # normal only where the witness points (nearly) coincide.
        if float(np.abs(d).min()) >= self._coincident:
            n = (pts[k:] - pts[:k]) / d[:, None]
        else:
            n = np.array([r.normal for r in sel])
        if not math.isfinite(float(n.sum() + pts.sum())):  # Coal returned NaN witnesses
            n, pts = self._repair_witnesses(idx, d, n, pts)
        n, pts = _checks.checked(self, idx, d, n, pts)  # issue 9: contradictory results re-queried or NaN
        # p₁ × n = p₂ × n (the witness points differ along n), so one moment serves both
        # bodies: ∇d = ([n; p₁ × n]ᵀ J) ⊙ (s_b − s_a).
        p1 = pts[:k]
        rows = (np.concatenate((n, _cross(p1, n)), axis=1) @ self.data.J) * self._pair_masks[idx]
        if self.squared:
            rows *= (2.0 * self.distance_scale) * np.abs(d)[:, None]
        elif self.distance_scale != 1.0:
            rows *= self.distance_scale
        return rows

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
        req.epa_tolerance = self._epa_tolerance
        bad = ~np.isfinite(n).all(axis=1) | ~np.isfinite(pts[:k]).all(axis=1) | ~np.isfinite(pts[k:]).all(axis=1)
        for j in np.flatnonzero(bad):
            ga, gb = (int(x) for x in self._pair_geoms[idx[j]])
            Ma, Mb = oMg[ga], oMg[gb]
            for shift in (0.0, 1e-9):
                res = coal.DistanceResult()
                Tb = coal.Transform3s(Mb.rotation, Mb.translation + shift)
                coal.distance(gos[gb].geometry, Tb, gos[ga].geometry, coal.Transform3s(Ma.rotation, Ma.translation), req, res)
                p1, p2 = np.asarray(res.getNearestPoint2()), np.asarray(res.getNearestPoint1()) - shift
                nn = (p2 - p1) / d[j] if abs(d[j]) >= self._coincident else -np.asarray(res.normal)
                if np.all(np.isfinite(nn)) and np.all(np.isfinite(p1)) and np.all(np.isfinite(p2)):
                    n[j], pts[j], pts[k + j] = nn, p1, p2
                    break
        return n, pts

    def _call_term(self, term: CustomTerm, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        vals, jac = term.fn(q)
        vals = np.atleast_1d(np.asarray(vals, dtype=float))
        jac = np.atleast_2d(np.asarray(jac, dtype=float))
        k = len(term.labels)
        if vals.shape != (k,) or jac.shape != (k, self.robot.nv):
            raise ValueError(
                f"custom term {term.labels[:1]}... returned shapes {vals.shape}, {jac.shape}; "
                f"expected ({k},), ({k}, {self.robot.nv})"
            )
        return vals, jac

    def pair_index(self, label: str) -> int:
        """Row index of a term label."""
        return self.labels.index(label)


_I1, _I2 = [1, 2, 0], [2, 0, 1]


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Row-wise cross product of (k, 3) arrays (np.cross is slow for small k)."""
    return a[:, _I1] * b[:, _I2] - a[:, _I2] * b[:, _I1]


def _support_masks(model: pin.Model) -> np.ndarray:
    """masks[j, k] = 1 when velocity k moves joint j (k is in j's support); row 0 = universe."""
    masks = np.zeros((model.njoints, model.nv))
    for j in range(1, model.njoints):
        for s in model.supports[j][1:]:
            masks[j, model.idx_vs[s] : model.idx_vs[s] + model.nvs[s]] = 1.0
    return masks
