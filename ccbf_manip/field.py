r"""The configuration-space distance D(q) of the paper (§IV-A, "The function D").

The constraints are m scalar functions F_i(q) ≥ 0 supplied by *terms*
(:mod:`ccbf_manip.terms`):

* **collision pairs** (:class:`~ccbf_manip.terms.collision.CollisionPairs`): the signed Coal
  distance between a robot collision geometry and an obstacle, or between two robot
  geometries (self-collision), optionally signed-squared, times ``distance_scale``;
* **joint limits** (:class:`~ccbf_manip.terms.joint_limits.JointLimits`):
  g·(q_i − q_min,i) and g·(q_max,i − q_i) for every 1-DoF joint with finite limits;
* **user terms** (:class:`~ccbf_manip.terms.callable.CustomTerm`, or any object following
  the :class:`~ccbf_manip.terms.term.Term` protocol).

They are folded into one function by the averaged, shift-stabilised softmin

.. math::

    \min{}^h_i F_i = F_{\min} - h \ln\Big(\frac1m \sum_i e^{-(F_i - F_{\min})/h}\Big),
    \qquad D(q) = \min{}^h_i F_i(q) - \delta,

with :math:`\min_i F_i \le \min^h_i F_i \le \min_i F_i + h\ln m`, so that δ ≥ h ln m
makes D > 0 imply F_i > 0 for every i. Its gradient is the softmax-weighted sum
:math:`\nabla D = \sum_i w_i \nabla F_i`, :math:`w_i \propto e^{-(F_i - F_{\min})/h}`.
When only ∇D is needed, rows of sparse terms (collision pairs) whose softmax weight is
below e^{-cutoff} times the largest (default e^{-30} ≈ 1e-13) are skipped.

Pairs whose geometries cannot move relative to each other (the robot's base against a
static obstacle, e.g. the table it stands on) are not terms: they would be constant with
∇F_i = 0 and, as the smallest F_i, flatten ∇D. They do not count in m and are listed in
:attr:`DistanceField.excluded_pairs` (see :mod:`ccbf_manip.terms.collision`).

Moving obstacles (issue 11). At fixed q, D changes with time because obstacles move; by the
chain rule through the softmin (δ is constant)

.. math:: \frac{\partial D}{\partial t} = \sum_i w_i \frac{\partial F_i}{\partial t},

each term giving ∂F_i/∂t (``Term.time_derivative``; a collision pair from its obstacle's
twist at the witness point, :mod:`ccbf_manip.terms.collision`). Skipped rows contribute 0:
their weight is below e^{-cutoff}·w_max ≈ 1e-13·w_max, so with |∂F_i/∂t| ≤ s·(‖v‖ + ‖ω‖ρ)
(ρ: distance of the witness point from the obstacle origin) their share of ∂D/∂t is below
1e-13 times that speed per skipped row — far below any solver tolerance.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from .robot import Robot
from .terms import checks
from .terms.callable import CallableTerm, CustomTerm
from .terms.collision import CollisionPairs
from .terms.joint_limits import JointLimits
from .terms.term import KinematicState, Term

__all__ = ["DistanceField", "Evaluation", "softmin"]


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
    witnesses:
        World witness points [p₁, p₂] of every row (m × 2 × 3): on geometry 1 and 2 of a
        collision pair; NaN for rows that are not pairs or were not computed (the pair of
        the smallest F_i is always computed).
    dD_dt, dF_dt:
        ∂D/∂t = Σ w_i ∂F_i/∂t at fixed q (moving obstacles; 0 in a static scene) and the
        ∂F_i/∂t of every row (size m; 0 for rows not computed, see the module docstring).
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
    witnesses: np.ndarray | None = None
    dD_dt: float = 0.0
    dF_dt: np.ndarray | None = None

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
        Extra terms: :class:`~ccbf_manip.terms.callable.CustomTerm` objects or any
        :class:`~ccbf_manip.terms.term.Term`.
    robot_geometries:
        Indices (or names) of robot collision geometries to use (default: all).
    cutoff:
        Pair rows with (F_i − F_min)/h > cutoff (weight < e^-cutoff relative to the
        largest, 1e-13 by default) are skipped when only ∇D is needed.
    tolerance:
        Coal's GJK/EPA tolerance (metres). GJK's stopping test bounds the distance error by
        the tolerance but the witness points (so ∇F) only by ~√tolerance: at 1e-6 the worst
        relative ∇F error of non-cylinder pairs was 1e-3–2.8e-2 on 9 of 13 registry robots,
        at 1e-10 ≤ 1.9e-5 (so101 2.7e-6, panda 2.3e-7), at no measurable cost on the panda
        bench (filter median 335 µs at 1e-6, 318 µs at 1e-10). Cylinder pairs stay at
        1e-4–4e-3 (Coal's curved support). EPA (penetration depth) never uses less than
        1e-6: tighter EPA tolerances make Coal return wrong depths.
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
        joint_limit_gain: float | Sequence[float] = 1.0,
        squared: bool = False,
        distance_scale: float = 1.0,
        terms: Sequence[CustomTerm | Term] = (),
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
        self.tolerance = float(tolerance)
        self.data = robot.model.createData()
        self.pairs = CollisionPairs(
            robot,
            scene,
            self_collision=self_collision,
            squared=squared,
            distance_scale=distance_scale,
            robot_geometries=robot_geometries,
            tolerance=tolerance,
        )
        self._manifold = checks.manifold_blocks(robot.model)
        self.limits = JointLimits(robot.model, gain=joint_limit_gain, enabled=joint_limits)
        user = [CallableTerm(t, robot.nv) if isinstance(t, CustomTerm) else t for t in self.terms]
        #: every term, in row order: collision pairs, joint limits, user terms
        self.term_list: list[Any] = [self.pairs, self.limits, *user]
        self._relabel()
        self.m = len(self.labels)
        if self.m == 0:
            raise ValueError("the distance field has no terms: add obstacles, joint limits or custom terms")
        self.margin = self._margin(margin)

    @property
    def excluded_pairs(self):
        """Pairs left out of D (constant distance): a list of
        :class:`~ccbf_manip.terms.collision.ExcludedPair` (label, distance at ``robot.q0``,
        ``in_contact``, ``penetrating``). Contact and penetration there are reported, not
        errors: a robot bolted onto its table touches it. Nothing is warned."""
        return self.pairs.excluded

    def _relabel(self) -> None:
        self.labels = [lab for t in self.term_list for lab in t.labels]
        sizes = [len(t.labels) for t in self.term_list]
        self._offsets = np.concatenate(([0], np.cumsum(sizes))).astype(int)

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
        if self.pairs.sync_scene():
            self._relabel()
            if len(self.labels) != self.m:
                raise RuntimeError("the scene's obstacles changed count: build a new DistanceField")

    # ------------------------------------------------------------------ evaluation
    def pair_distances(self, q: np.ndarray) -> np.ndarray:
        """Signed Coal distances (metres) of every pair at q (updates kinematics)."""
        q = self.robot.check_configuration(q)
        self._sync_scene()
        checks.check_manifold(q, self._manifold)  # issue 9: off-manifold q → contradictory Coal results
        state = KinematicState.compute(self.robot.model, self.data, q)
        return self.pairs.pair_distances(state)

    def evaluate(self, q: np.ndarray, *, full_jacobian: bool = True) -> Evaluation:
        """Evaluate D, ∇D and every F_i at q (see the module docstring for the math).

        Parameters
        ----------
        full_jacobian:
            Compute every row of ∇F. ``False`` (what the controller uses) skips rows of
            sparse terms (collision pairs) whose softmax weight is below e^-cutoff; their
            rows are left at zero and ``Evaluation.computed`` is False for them.

        Raises
        ------
        ConfigurationError
            (a ValueError) when q is not a finite vector of size ``robot.nq``.
        """
        q = self.robot.check_configuration(q)
        self._sync_scene()
        checks.check_manifold(q, self._manifold)  # issue 9: off-manifold q → contradictory Coal results
        state = KinematicState.compute(self.robot.model, self.data, q)
        blocks = [t.values(state) for t in self.term_list]
        values = np.concatenate(blocks)
        smin, w = softmin(values, self.h)
        jac = np.zeros((self.m, self.robot.nv))
        computed = np.ones(self.m, dtype=bool)
        witnesses = np.full((self.m, 2, 3), np.nan)
        dF_dt = np.zeros(self.m)
        threshold = values.min() + self.cutoff * self.h
        for term, vals, start in zip(self.term_list, blocks, self._offsets, strict=False):
            if not vals.size:
                continue
            if term.sparse and not full_jacobian:
                active = vals <= threshold
                computed[start : start + vals.size] = active
                idx = np.flatnonzero(active)
            else:
                idx = np.arange(vals.size)
            jac[start + idx] = term.rows(state, idx)
            time_derivative = getattr(term, "time_derivative", None)  # optional (Term protocol)
            if time_derivative is not None:
                dF_dt[start + idx] = time_derivative(idx)
            if term is self.pairs:
                witnesses[start + idx] = term.witnesses(idx)
                if term.revised:  # a re-queried pair changed its F_i (issue 9): fold again
                    term.revised = False
                    values[start : start + vals.size] = term.last_values()
                    smin, w = softmin(values, self.h)
        grad = w @ jac
        dmin, dlabel = self._min_distance()
        return Evaluation(
            smin - self.margin, grad, smin, values, w, jac, computed, self.labels, dmin, dlabel, witnesses,
            float(w @ dF_dt), dF_dt,
        )  # fmt: skip

    __call__ = evaluate

    def _min_distance(self) -> tuple[float, str | None]:
        """The true minimum geometric distance and its label (pairs first, then
        geometric user terms; ties keep the earlier row)."""
        best, label = math.inf, None
        for term in self.term_list:
            d = term.distances() if term.geometric else None
            if d is None or not d.size:
                continue
            k = int(d.argmin())
            if label is None or d[k] < best:
                best, label = float(d[k]), term.labels[k]
        return best, label

    def pair_index(self, label: str) -> int:
        """Row index of a term label."""
        return self.labels.index(label)
