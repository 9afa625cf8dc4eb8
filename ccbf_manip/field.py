"""The configuration-space distance D(q) of the paper (§IV-A): terms folded by a softmin with margin.

:class:`DistanceField` evaluates every term (:mod:`ccbf_manip.terms`) on one kinematic state and
folds their F_i into D = softmin_h(F) − δ, with ∇D, ∂D/∂t and the witnesses in one
:class:`Evaluation`. The softmin, the culling bound and the time derivative are derived in
docs/terms.md.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from functools import cached_property
from typing import Any

import numpy as np

from .fold import NumpyFold, choose_fold, softmin_at
from .robot import Robot
from .terms import scaling
from .terms.callable import CallableTerm, CustomTerm
from .terms.cloud import CloudPairs
from .terms.collision import CollisionPairs
from .terms.joint_limits import JointLimits
from .terms.term import KinematicState, Term, TermValues, as_term

#: Recommended ``refine_cutoff`` when the controller's rows should get exact cylinder witnesses
#: too: rows within weight e^-7 (9e-4) of the largest get terms/refine.py's witnesses (3–4 slab
#: queries, 20–45 µs a row); lighter rows keep Coal's. Measured against refining every row, max
#: ‖Δ∇D‖/‖∇D‖ over 30 random scenes each of panda_collision, z1, talos_left_arm, panda, ur5,
#: anymal: 2.4e-7 at 7, 1.3e-8 at 9.2, 8.5e-6 at 5. Its cost (interleaved A/B in one process,
#: ``python -m ccbf_manip.bench`` set-up, 1500 steps, 2 shared cores): filter median panda
#: 294 → 383 µs, z1 328 → 784 µs (cylinder links). That is why the default is −∞ (Coal's
#: witnesses in the controller's path: N of a cylinder pair accurate to ~1e-4, harmless for the
#: barrier), while ``evaluate(q)`` (``full_jacobian=True``) always refines every computed row.
REFINE_CUTOFF = 7.0

__all__ = ["DistanceField", "Evaluation", "softmin"]

_NO_ROWS = np.zeros(0, dtype=int)
_NO_WITNESS = np.zeros((0, 2, 3))
_EMPTY = TermValues(np.zeros(0))  # the record of a term without rows (never evaluated)


def softmin(values: np.ndarray, h: float) -> tuple[float, np.ndarray]:
    """Averaged, shift-stabilised softmin and its gradient (the softmax weights).

    softmin_h(g) = g_min − h ln( (1/m) Σₖ exp(−(gₖ − g_min)/h) )

    Every exponent is ≤ 0 and at least one is 0, so neither overflow nor log(0) occurs
    (paper §IV-A).

    Returns:
        (value, weights) The softmin and ∂softmin/∂g_k (non-negative, summing to 1).
    """
    g = np.asarray(values, dtype=float)
    return softmin_at(g, h, float(g.min()))


def _zeros(k: int) -> np.ndarray:
    """A shared read-only array of k zeros (∂F/∂t of a static scene's rows, every step)."""
    z = _ZEROS.get(k)
    if z is None:
        z = np.zeros(k)
        z.flags.writeable = False
        if len(_ZEROS) < 4096:
            _ZEROS[k] = z
    return z


_ZEROS: dict[int, np.ndarray] = {}


@dataclass
class Evaluation:
    """D, ∇D and every F_i at one configuration.

    Attributes:
        D, gradient: D(q) = softmin_h(F) − δ and ∇D (size nv).
        softmin: softmin_h(F) (without the margin).
        values, weights: F_i (size m) and the softmax weights w_i = ∂D/∂F_i. A *culled* row holds its lower
            bound F_i(d̲) ≤ F_i (no distance was computed for it), see ``culled``.
        computed: Rows whose gradient ∇F_i was computed (all of them with ``full_jacobian=True``).
        culled: Rows reported at a lower bound (pairs whose Coal query was skipped); never with
            ``full_jacobian=True``.
        row_index, rows: The computed rows: their indices (k,) and ∇F_i (k × nv).
        labels: What each row is, e.g. ``"panda_link3_0 | wall"`` or ``"joint2 lower"``.
        min_distance, min_label: The true minimum geometric distance (metres) over pair terms (and geometric
            user terms) and its label (always a computed pair); ``inf`` if there is none.
        jacobian: ∇F_i as rows (m × nv), built on first access from ``rows``; rows not computed are zero.
        witnesses: World witness points [p₁, p₂] of every row (m × 2 × 3), built on first access: on geometry
            1 and 2 of a collision pair; NaN for rows that are not pairs or were not computed (the pair of
            the smallest F_i is always computed).
        dD_dt: ∂D/∂t = Σ w_i ∂F_i/∂t at fixed q (moving obstacles; 0 in a static scene).
        row_time_derivatives: ∂F_i/∂t of the computed rows (aligned with ``row_index``); ``dF_dt`` gives all
            m (0 for rows not computed, see the module docstring).
    """

    D: float
    gradient: np.ndarray
    softmin: float
    values: np.ndarray
    weights: np.ndarray
    culled: np.ndarray
    row_index: np.ndarray
    rows: np.ndarray
    labels: list[str]
    min_distance: float
    min_label: str | None
    witness_index: np.ndarray
    witness_points: np.ndarray
    dD_dt: float = 0.0
    row_time_derivatives: np.ndarray | None = None

    @property
    def closest(self) -> str:
        """Label of the smallest F_i (always a computed row)."""
        return self.labels[int(np.argmin(self.values))]

    @cached_property
    def computed(self) -> np.ndarray:
        """Rows whose gradient ∇F_i was computed (bool, size m), built on first access from ``row_index``."""
        out = np.zeros(self.values.size, dtype=bool)
        out[self.row_index] = True
        return out

    @cached_property
    def jacobian(self) -> np.ndarray:
        """∇F_i as rows (m × nv); rows not computed are zero."""
        jac = np.zeros((self.values.size, self.gradient.size))
        jac[self.row_index] = self.rows
        return jac

    @cached_property
    def dF_dt(self) -> np.ndarray:
        """∂F_i/∂t of every row (size m); 0 where not computed."""
        out = np.zeros(self.values.size)
        if self.row_time_derivatives is not None:
            out[self.row_index] = self.row_time_derivatives
        return out

    @cached_property
    def witnesses(self) -> np.ndarray:
        """World witness points (m × 2 × 3); NaN where none was computed."""
        out = np.full((self.values.size, 2, 3), np.nan)
        out[self.witness_index] = self.witness_points
        return out


class DistanceField:
    """The configuration-space distance D(q) of a robot in a scene (paper §IV-A).

    Args:
        robot: The robot (its collision model is copied; the robot is not modified).
        scene: Obstacles; each robot geometry is paired with each obstacle. ``None``: none.
        smoothing: Softmin temperature h (in the units of F).
        margin: δ. ``None`` picks δ = h ln m, the smallest value for which D > 0 ⇒ every F_i > 0. A smaller
            explicit δ triggers a warning.
        self_collision: Add robot–robot pairs (all pairs minus adjacent links and SRDF-disabled pairs).
        joint_limits: Add the joint-limit terms.
        joint_limit_gain: g in g·(q − q_min); scalar or one value per 1-DoF joint with limits. ``"auto"``
            (default): g = max(1, 0.1 / half the joint's range), so that a short range (a finger's 4 cm) does
            not cap D (:mod:`~ccbf_manip.terms.scaling`); 1 for the usual arm joint.
        squared: Use signed squared distances F = d·|d| (the paper's arm example, in m²).
        distance_scale: Multiplies every pair term.
        self_pair_scale: Scale each self pair by s_i = clip(0.1 / its largest sampled distance, 1, 20), so that an
            always-close pair does not cap D (:mod:`~ccbf_manip.terms.scaling`; the sign of F is d's). ``False``:
            s_i = 1.
        plateau_lift: Lift the F of each *plateau* pair (one that keeps its largest distance over an open set
            of q, where ∇F = 0: a shoulder hub above a table) to 2 m at its peak, so that its flat top does not
            flatten ∇D; unchanged below half its peak, sign kept (:mod:`~ccbf_manip.terms.scaling`;
            ``pairs.plateau_pairs`` lists them). ``False``: no lift.
        terms: Extra terms: :class:`~ccbf_manip.terms.callable.CustomTerm` objects or any
            :class:`~ccbf_manip.terms.term.Term`.
        robot_geometries: Indices (or names) of robot collision geometries to use (default: all).
        cutoff: Pair rows with (F_i − F_min)/h > cutoff (weight < e^-cutoff relative to the largest, 1e-13 by
            default) are skipped when only ∇D is needed.
        culling: When only ∇D is needed (``evaluate(q, full_jacobian=False)``, what the controller does),
            skip the Coal query of every pair whose bounding-capsule lower bound proves F_i ≥ min_j F_j +
            cutoff·h (module doc); ``False``: query every pair.
        tolerance: Coal's GJK/EPA tolerance (metres). GJK's stopping test bounds the distance error by the
            tolerance but the witness points (so ∇F) only by ~√tolerance: at 1e-6 the worst relative ∇F error
            of non-cylinder pairs was 1e-3–2.8e-2 on 9 of 13 registry robots, at 1e-10 ≤ 2.2e-6 (pr2; so101
            1.9e-6, panda 5.4e-7; FD contract of tests/terms/test_checks.py), at no measurable cost on the
            panda bench (filter median 335 µs at 1e-6, 318 µs at 1e-10). Cylinder pairs (Coal's curved
            support: 1e-5–6e-3 at 1e-10, no Coal tolerance or GJK variant brings them below ~1e-6) get exact
            witnesses from terms/refine.py: ≤ 9.1e-7 on every registry robot and on tiago, anymal, baxter,
            solo12, pr2, in every full evaluation (``evaluate(q)``). EPA (penetration depth) never uses less
            than 1e-6: tighter EPA tolerances make Coal return wrong depths.
        refine_cutoff: In the controller's path (``full_jacobian=False``), refine the cylinder rows within
            weight e^-refine_cutoff of the largest (:data:`REFINE_CUTOFF` = 7 is the measured choice); the
            default −∞ keeps Coal's witnesses there (cost and accuracy: see :data:`REFINE_CUTOFF`).
        compiled_fold: The softmin and ∇D assembly (:mod:`~ccbf_manip.fold`): ``None`` (default) compiled when
            available, ``True`` compiled (raises when it is not available), ``False`` NumPy.
    """

    def __init__(
        self,
        robot: Robot,
        scene: Any = None,
        *,
        smoothing: float = 0.01,
        margin: float | None = None,
        self_collision: bool = False,
        joint_limits: bool = True,
        joint_limit_gain: float | Sequence[float] | str = "auto",
        squared: bool = False,
        distance_scale: float = 1.0,
        terms: Sequence[CustomTerm | Term] = (),
        robot_geometries: Sequence[int | str] | None = None,
        cutoff: float = 30.0,
        tolerance: float = 1e-10,
        culling: bool = True,
        refine_cutoff: float = -math.inf,
        self_pair_scale: bool = True,
        plateau_lift: bool = True,
        compiled_fold: bool | None = None,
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
        self.tolerance = float(tolerance)
        #: see the ``refine_cutoff`` parameter; may be changed between evaluations
        self.refine_cutoff = float(refine_cutoff)
        self.culling = bool(culling)
        #: the fold strategy (compiled when available; a compiled one that fails a check hands over to NumPy)
        self.fold: NumpyFold = choose_fold(compiled=compiled_fold)
        self.data = robot.model.createData()
        self.pairs = CollisionPairs(
            robot,
            scene,
            self_collision=self_collision,
            squared=squared,
            distance_scale=distance_scale,
            robot_geometries=robot_geometries,
            tolerance=tolerance,
            culling=culling,
            self_pair_scale=self_pair_scale,
            plateau_lift=plateau_lift,
        )
        #: the scene's point clouds (terms/cloud.py; no rows without clouds)
        self.clouds = CloudPairs(
            robot,
            scene,
            squared=squared,
            distance_scale=distance_scale,
            robot_geometries=robot_geometries,
            tolerance=tolerance,
            culling=culling,
        )
        self._overlaps_of: list | None = None
        self._overlaps: list = []
        gain: float | Sequence[float]
        if isinstance(joint_limit_gain, str):
            if joint_limit_gain != "auto":
                raise ValueError(f"joint_limit_gain must be a number, a sequence or 'auto', got {joint_limit_gain!r}")
            auto = scaling.joint_limit_gains(robot.model)
            gain = auto.tolist() if auto.size else 1.0
        else:
            gain = joint_limit_gain
        self.limits = JointLimits(robot.model, gain=gain, enabled=joint_limits)
        user = [CallableTerm(t, robot.nv) if isinstance(t, CustomTerm) else t for t in self.terms]
        #: every term as given, in row order: collision pairs, joint limits, user terms, point clouds
        self.term_list: list[Any] = [self.pairs, self.limits, *user, self.clouds]
        #: the same through the :class:`~ccbf_manip.terms.term.Term` protocol (older terms adapted)
        self._terms: list[Term] = [as_term(t) for t in self.term_list]
        self._syncs = [t.sync for t in self.term_list if callable(getattr(t, "sync", None))]
        self._n_queried = 0
        self._relabel()
        self.m = len(self.labels)
        if self.m == 0:
            raise ValueError("the distance field has no terms: add obstacles, joint limits or custom terms")
        self._margin_option = margin
        self.margin = self._margin(margin)

    @property
    def excluded_pairs(self):
        """Pairs left out of D (constant distance), as :class:`~ccbf_manip.terms.collision.ExcludedPair`.

        Each has its label, distance at ``robot.q0``, ``in_contact`` and ``penetrating``. Contact and
        penetration there are reported, not errors: a robot bolted onto its table touches it.
        Nothing is warned.
        """
        return self.pairs.excluded

    @property
    def constant_overlaps(self) -> list:
        """Excluded pairs that overlap and that no joint motion can clear.

        An obstacle through a link that only spins, or overlapping it at every q: the
        controller stops and reports ``constant_overlap`` while there is one.
        """
        excluded = self.pairs.excluded
        if self._overlaps_of is not excluded:
            self._overlaps = [e for e in excluded if e.constant_overlap]
            self._overlaps_of = excluded
        return self._overlaps

    @property
    def released_joint_limits(self) -> frozenset[str]:
        """Joints whose limit terms are left out of D (:meth:`release_joint_limits`)."""
        return self.limits.excluded

    def release_joint_limits(self, joints: Iterable[str]) -> None:
        """Leave the limit terms of ``joints`` out of D, for a controller that bounds them by rows.

        The margin follows m (h·ln m plus the same clearance). Raises ``ValueError`` for a name
        that is not a 1-DoF joint with finite limits.
        """
        excluded = self.limits.excluded | set(joints)
        if excluded == self.limits.excluded:
            return
        gains = list(self.limits.gains.values())
        limits = JointLimits(self.robot.model, gain=gains or 1.0, exclude=excluded)
        if self.m - len(self.limits.labels) + len(limits.labels) == 0:
            raise ValueError("the distance field would have no terms left after releasing these joint limits")
        k = self.term_list.index(self.limits)
        self.limits = limits
        self.term_list[k] = limits
        self._terms[k] = as_term(limits)
        clearance = self.margin - self.h * math.log(self.m)
        self._relabel()
        self.m = len(self.labels)
        self.margin = self.h * math.log(self.m) + clearance

    def _relabel(self) -> None:
        self.labels = [lab for t in self._terms for lab in t.labels]
        sizes = [len(t.labels) for t in self._terms]
        self._offsets = [int(x) for x in np.cumsum([0, *sizes])]
        self._all_rows = [_frozen(np.arange(k)) for k in sizes]
        self._all_at = [_frozen(np.arange(a, a + k)) for a, k in zip(self._offsets, sizes, strict=False)]
        cull = [bool(getattr(t, "cullable", False)) for t in self._terms]
        # cheap terms first: their smallest F bounds min F for the culled ones; a term without rows
        # (no point clouds, no joint limits) is not called at all (a record of no rows stands in)
        self._order = [i for i, c in enumerate(cull) if not c and sizes[i]] + [
            i for i, c in enumerate(cull) if c and sizes[i]
        ]
        self._order_rows = [i for i, k in enumerate(sizes) if k]  # the terms with rows, in row order
        self._geometric_rows = [i for i in self._order_rows if self._terms[i].geometric]
        self._no_culled = np.zeros(sum(sizes), dtype=bool)
        self._no_culled.flags.writeable = False  # shared by the evaluations where nothing was culled

    def _margin(self, margin: float | None) -> float:
        bound = self.h * math.log(self.m)
        if margin is None:
            return bound
        if not np.isfinite(margin):
            raise ValueError(f"margin must be finite, got {margin}")
        if margin < bound:
            warnings.warn(
                f"margin δ = {float(margin):g} < h·ln m = {bound:g} (h = {self.h:g}, m = {self.m}): "
                "D > 0 no longer implies that every F_i > 0",
                stacklevel=3,
            )
        return float(margin)

    # ------------------------------------------------------------------ compatibility
    @property
    def geometry_model(self):
        """The Pinocchio geometry model of the collision pairs (robot + obstacles)."""
        return self.pairs.geometry_model

    @property
    def geometry_data(self):
        """Its geometry data (placements and Coal results of the last evaluation)."""
        return self.pairs.geometry_data

    def _sync_scene(self) -> None:
        """Let every term that follows the scene (a ``sync()`` method) catch up; relabel if one rebuilt."""
        rebuilt = False
        for sync in self._syncs:
            rebuilt |= bool(sync())
        if rebuilt:
            self._relabel()
            if len(self.labels) != self.m:  # obstacles replaced, or a moved one made a pair (in)variant
                self.m = len(self.labels)
                self.margin = self._margin(self._margin_option)

    # ------------------------------------------------------------------ evaluation
    def pair_distances(self, q: np.ndarray) -> np.ndarray:
        """Signed Coal distances (metres) of every pair at q (updates kinematics)."""
        q = self.robot.check_manifold(self.robot.check_configuration(q))
        self._sync_scene()
        state = KinematicState.compute(self.robot.model, self.data, q)
        return self.pairs.pair_distances(state)

    def evaluate(self, q: np.ndarray, *, full_jacobian: bool = True, checked: bool = False) -> Evaluation:
        """Evaluate D, ∇D and every F_i at q (the math, and the bound on what culling changes: docs/terms.md).

        Args:
            q: The configuration (size ``robot.nq``, on the configuration manifold).
            full_jacobian: Compute every F_i exactly and every row of ∇F (no culling). ``False`` (what the
                controller uses) computes only the rows of sparse terms (collision pairs) with F_i ≤ min F +
                cutoff·h, and, with ``culling`` on, queries Coal only for pairs whose lower bound does not
                prove F_i ≥ min F + cutoff·h: those *culled* rows enter the softmin at their lower bound
                F_i(d̲) ≤ F_i (``Evaluation.culled``); D then moves by at most h·n_c·e^(−cutoff), downwards.
            checked: ``q`` is already what ``robot.check_configuration`` returns (a finite float vector of size
                ``robot.nq``): skip that test (the controller checks q once per step). The manifold test stays.

        Raises:
            ConfigurationError: (a ValueError) when q is not a finite vector of size ``robot.nq``.
        """
        q = self.robot.check_manifold(q if checked else self.robot.check_configuration(q))
        self._sync_scene()
        state = KinematicState.compute(self.robot.model, self.data, q)
        return self._evaluate(state, full_jacobian, math.inf if full_jacobian else self.cutoff * self.h)

    __call__ = evaluate

    def _evaluate(self, state: KinematicState, full_jacobian: bool, slack: float) -> Evaluation:
        # Scalar bookkeeping where the arrays are tiny and one NumPy call per term otherwise: no
        # call for a term without rows, the smallest F from the terms' own minima, the culling mask
        # and the time derivatives only when a term has them (measured in docs/performance.md).
        records, vmin, n_queried = self._values(state, slack)
        order = self._order
        values = records[order[0]].values if len(order) == 1 else np.concatenate([r.values for r in records])
        fold = self.fold
        smin, w = fold.softmin(values, self.h, vmin)
        threshold = vmin + self.cutoff * self.h
        exact_below = math.inf if full_jacobian else vmin + self.refine_cutoff * self.h
        culled: np.ndarray | None = None
        index: list[np.ndarray] = []
        rows: list[np.ndarray] = []
        times: list[np.ndarray | None] = []  # ∂F/∂t of each term's rows (None: the term has none)
        witness_index: list[np.ndarray] = []
        witness_points: list[np.ndarray] = []
        revised = False
        terms, offsets = self._terms, self._offsets
        for i in self._order_rows:
            term, rec, start = terms[i], records[i], offsets[i]
            vals = rec.values
            if term.sparse and not full_jacobian:
                active = vals <= threshold
                rc = rec.culled
                if rc is not None and rc.any():
                    if culled is None:
                        culled = np.zeros(self.m, dtype=bool)
                    culled[start : start + vals.size] = rc
                    active &= ~rc  # (culled rows are above the threshold anyway)
                idx = active.nonzero()[0]
                at = idx if start == 0 else idx + start  # a fresh array: may be kept as is
            else:
                idx, at = self._all_rows[i], self._all_at[i]  # read-only: the Evaluation may hold them
            out = term.gradients(state, rec, idx, exact_below=exact_below)
            index.append(at)
            rows.append(out.rows)
            times.append(out.dF_dt)
            if out.witnesses is not None:
                witness_index.append(at)
                witness_points.append(out.witnesses)
            if out.revised is not None:  # a re-queried row changed its F_i
                records[i] = out.revised
                revised = True
        if revised:
            if culled is not None:  # the culling used the old F_i: query every row
                return self._evaluate(state, full_jacobian, math.inf)
            values = np.concatenate([r.values for r in records])
            smin, w = softmin(values, self.h)
        row_index = np.concatenate(index) if len(index) > 1 else index[0]
        jac_rows = np.concatenate(rows) if len(rows) > 1 else rows[0]
        if any(t is not None for t in times):  # the rows of a term without ∂F/∂t are 0
            parts = [_zeros(a.size) if t is None else t for t, a in zip(times, index, strict=True)]
            time_rows = np.concatenate(parts) if len(parts) > 1 else parts[0]
            grad, dD_dt = fold.gradient(w, row_index, jac_rows, time_rows)
        else:
            time_rows = _zeros(row_index.size)
            grad, dD_dt = fold.gradient(w, row_index, jac_rows, None)
        dmin, dlabel = self._min_distance(records)
        self._n_queried = n_queried
        return Evaluation(
            smin - self.margin,
            grad,
            smin,
            values,
            w,
            self._no_culled if culled is None else culled,
            row_index,
            jac_rows,
            self.labels,
            dmin,
            dlabel,
            _join(witness_index, _NO_ROWS),
            _join(witness_points, _NO_WITNESS),
            dD_dt,
            time_rows,
        )

    def _values(self, state: KinematicState, slack: float) -> tuple[list[TermValues], float, int]:
        """The values record of every term (row order), the smallest F (NaN if any is) and the queries made.

        The cheap terms go first so that their smallest F bounds min F for the culling terms
        (``slack`` = cutoff·h, or ``inf``: no culling).
        """
        records: list[TermValues] = [_EMPTY] * len(self._terms)
        bound = vmin = math.inf
        n_queried = 0
        terms = self._terms
        for i in self._order:
            rec = terms[i].evaluate(state, bound=bound, slack=slack)
            records[i] = rec
            n_queried += rec.n_queried
            vals = rec.values
            if vals.size:
                low = rec.minimum  # a term that has its minimum at hand saves the reduction (~4 µs)
                if low is None:
                    low = float(vals.min())
                if low < bound:  # NaN never lowers the bound
                    bound = low
                if not math.isnan(vmin) and not low >= vmin:  # lower, or NaN (kept from then on)
                    vmin = low
        return records, vmin, n_queried

    @property
    def n_computed(self) -> int:
        """Number of distance queries (collision pairs) made in the last evaluation."""
        return int(self._n_queried)

    def _min_distance(self, records: list[TermValues]) -> tuple[float, str | None]:
        """The true minimum geometric distance and its label (in row order; ties keep the earlier row)."""
        best, label = math.inf, None
        for i in self._geometric_rows:
            d = records[i].distances
            if d is None or not d.size:
                continue
            k = int(d.argmin())
            if label is None or d[k] < best:
                best, label = float(d[k]), self._terms[i].labels[k]
        return best, label

    def pair_index(self, label: str) -> int:
        """Row index of a term label."""
        return self.labels.index(label)


def _frozen(a: np.ndarray) -> np.ndarray:
    """``a``, made read-only (shared by every evaluation)."""
    a.flags.writeable = False
    return a


def _join(parts: list[np.ndarray], empty: np.ndarray) -> np.ndarray:
    """Concatenate the parts (``empty`` when there are none)."""
    if not parts:
        return empty
    return parts[0] if len(parts) == 1 else np.concatenate(parts)
