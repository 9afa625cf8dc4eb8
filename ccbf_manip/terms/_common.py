"""Constants and small helpers shared by the collision-pair modules of :mod:`ccbf_manip.terms`."""

from __future__ import annotations

from dataclasses import dataclass

import coal
import numpy as np
import pinocchio as pin

__all__ = ["COAL_FAILED", "CONTACT_DISTANCE", "EPA_MIN_TOLERANCE", "LIFT_POWER", "ExcludedPair", "ValueMap"]

#: |distance| at or above this means Coal's query failed (EPA reports -DBL_MAX).
COAL_FAILED = 1e300
#: Floor on Coal's EPA (penetration) tolerance. Below 1e-6, EPA on curved shapes fails
#: often (cylinder–cylinder at 1e-10: ~10 % of penetrating poses report -DBL_MAX, ~3 %
#: a finite but wrong depth, e.g. -0.18 instead of -0.009) — silently, in the second case.
EPA_MIN_TOLERANCE = 1e-6

#: An excluded pair at or below this signed distance (metres) is reported as in contact.
CONTACT_DISTANCE = 1e-4

#: p of a plateau pair's lift (ValueMap): the lift is 1.5e-5·a_i at half its peak, 0.19·a_i at 0.9 of it.
LIFT_POWER = 16

_I1, _I2 = [1, 2, 0], [2, 0, 1]
_FEW = 16
_LiftTerms = tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]


@dataclass(frozen=True)
class ExcludedPair:
    """A pair left out of D: its geometries cannot move relative to each other.

    Attributes:
        label:
            ``"geometry 1 | geometry 2"``.
        distance:
            The signed distance (metres) at ``robot.q0`` — the same at every q for ``"fixed"``
            and ``"invariant"`` pairs.
        reason:
            ``"fixed"`` (the geometries cannot move relative to each other), ``"invariant"``
            (they move, but no joint changes their distance: :mod:`.invariance`) or
            ``"always overlapping"`` (a robot–obstacle pair in penetration at every sampled q).
    """

    label: str
    distance: float
    reason: str = "fixed"

    @property
    def constant_overlap(self) -> bool:
        """A moving pair that overlaps and that no command can clear.

        The controller then reports ``constant_overlap``; a fixed pair overlapping (a base in
        its mounting plate) is not one.
        """
        return self.reason == "always overlapping" or (self.reason == "invariant" and self.distance < 0)

    @property
    def in_contact(self) -> bool:
        """Touching or penetrating (distance ≤ :data:`CONTACT_DISTANCE`)."""
        return self.distance <= CONTACT_DISTANCE

    @property
    def penetrating(self) -> bool:
        """Overlapping (distance < 0): normal for a base resting in its mounting plate."""
        return self.distance < 0


@dataclass(frozen=True)
class ValueMap:
    """F = s·c_i·g(d) or s·c_i·g(d)|g(d)| (``squared``), increasing in d, with its derivative.

    ``factor`` holds one c_i > 0 per pair (:mod:`.scaling`: always-close self pairs), or
    ``None`` when every c_i is 1. g(d) = d, except for a *plateau* pair (:mod:`.scaling`):
    g(d) = d + a_i·(max(d, 0)/m_i)^p with its ``lift`` a_i ≥ 0 and ``peak`` m_i > 0 (its
    largest sampled distance), p = :data:`LIFT_POWER`; g(0) = 0 and g' ≥ 1, so the sign
    of F is d's. ``lift`` is ``None`` when no pair has one. Calls on a subset of the pairs
    pass its indices ``idx``.
    """

    squared: bool = False
    scale: float = 1.0
    factor: np.ndarray | None = None
    lift: np.ndarray | None = None
    peak: np.ndarray | None = None

    @property
    def uniform(self) -> bool:
        """Whether F is the same function of d for every pair (no factor, no lift)."""
        return self.factor is None and self.lift is None

    def __post_init__(self) -> None:
        # only the lifted pairs (a few of many) pay for the power: the dense form cost the filter
        # 16-27 % per step with 2-119 lifted of 105-4822 pairs (bench scene, measured)
        if self.lift is None or self.peak is None:
            object.__setattr__(self, "_lifted", None)
            return
        mask = self.lift > 0
        li = np.flatnonzero(mask)
        object.__setattr__(self, "_lifted", (mask, li, self.lift[li], self.peak[li], self.lift, self.peak))
        # up to _FEW lifted pairs: a loop on Python floats (libm's pow, as the compiled culled query)
        # beats eight NumPy calls (measured 4.1 against 0.5 µs per call with 2 lifted of 105 pairs)
        few = [(int(k), float(self.lift[k]), float(self.peak[k])) for k in li] if li.size <= _FEW else None
        object.__setattr__(self, "_few", few)

    def _lift_terms(self, d: np.ndarray, idx: np.ndarray | None) -> _LiftTerms | None:
        """(positions in d of the lifted pairs, a, m, x^15, x there) with x = max(d, 0)/m, or None."""
        lifted = self.__dict__["_lifted"]
        if lifted is None:
            return None
        mask, li, a, m = lifted[:4]
        if idx is None:
            pos = li
        else:
            sel = mask[idx]
            if not sel.any():
                return None
            pos = np.flatnonzero(sel)
            a, m = lifted[4][idx[pos]], lifted[5][idx[pos]]
        if not pos.size:
            return None
        x = np.maximum(d[pos], 0.0) / m
        return pos, a, m, x ** (LIFT_POWER - 1), x

    def _g(self, d: np.ndarray, idx: np.ndarray | None) -> tuple[np.ndarray, np.ndarray | None]:
        """(g(d), g'(d) or None where it is 1 everywhere)."""
        terms = self._lift_terms(d, idx)
        if terms is None:
            return d, None
        pos, a, m, xp, x = terms
        g = d.copy()
        g[pos] = d[pos] + a * xp * x
        dg = np.ones(d.shape)
        dg[pos] = 1.0 + (LIFT_POWER * a / m) * xp
        return g, dg

    def without_lifts_of(self, pairs: np.ndarray) -> ValueMap:
        """The same map with the lifts of ``pairs`` (a mask or indices) removed."""
        if self.lift is None:
            return self
        lift = self.lift.copy()
        lift[pairs] = 0.0
        return ValueMap(self.squared, self.scale, self.factor, lift, self.peak)

    def __call__(self, d: np.ndarray, idx: np.ndarray | None = None) -> np.ndarray:
        """F of the distances ``d`` (of every pair, or of the pairs ``idx``)."""
        g = d
        few = self.__dict__.get("_few")
        if few is not None and idx is None:
            g = d.copy()
            for k, a, m in few:
                dk = float(d[k])
                if dk > 0.0:  # else g = d + a·0 = d
                    x = dk / m
                    g[k] = dk + a * x ** (LIFT_POWER - 1) * x
            terms = None
        else:
            terms = self._lift_terms(d, idx)
        if terms is not None:
            pos, a, _, xp, x = terms
            g = d.copy()
            g[pos] = d[pos] + a * xp * x
        f = g * np.abs(g) if self.squared else g
        if self.factor is not None:
            f = f * (self.factor if idx is None else self.factor[idx])
        return self.scale * f if self.scale != 1.0 else f

    def of_scalar(self, d: float) -> float | None:
        """F of one distance when F is the same for every pair (the same float operations as :meth:`__call__`), else None."""
        if not self.uniform:
            return None
        f = d * abs(d) if self.squared else d
        return self.scale * f if self.scale != 1.0 else f

    def scale_rows(self, rows: np.ndarray, d: np.ndarray, idx: np.ndarray | None = None) -> np.ndarray:
        """∇d rows (or ∂d/∂t values, 1-D) → the same of F, in place: ×s·c_i·g' or ×2s·c_i·|g|·g'."""
        g = d if self.__dict__["_lifted"] is None else self._scale_lifted(rows, d, idx)
        if self.factor is not None:
            c = self.factor if idx is None else self.factor[idx]
            rows *= c[:, None] if rows.ndim == 2 else c
        if self.squared:
            factor = (2.0 * self.scale) * np.abs(g)
            rows *= factor[:, None] if rows.ndim == 2 else factor
        elif self.scale != 1.0:
            rows *= self.scale
        return rows

    def _scale_lifted(self, rows: np.ndarray, d: np.ndarray, idx: np.ndarray | None) -> np.ndarray:
        """Multiply the lifted pairs' rows by g'(d) in place; g(d) (d itself unless squared needs it)."""
        mask, li = self.__dict__["_lifted"][:2]
        pos = li if idx is None else mask[idx].nonzero()[0]
        if not pos.size:
            return d
        if pos.size > _FEW:
            g, dg = self._g(d, idx)
            if dg is not None:
                rows *= dg[:, None] if rows.ndim == 2 else dg
            return g
        lift, peak = self.lift, self.peak
        assert lift is not None and peak is not None
        g = d.copy() if self.squared else d
        for p, k in zip(pos.tolist(), (pos if idx is None else idx[pos]).tolist(), strict=True):
            dk = float(d[p])
            if dk > 0.0:  # else g' = 1
                a, m = float(lift[k]), float(peak[k])
                x = dk / m
                xp = x ** (LIFT_POWER - 1)
                rows[p] *= 1.0 + (LIFT_POWER * a / m) * xp
                if self.squared:
                    g[p] = dk + a * xp * x
        return g


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Row-wise cross product of (k, 3) arrays (np.cross is slow for small k)."""
    return a[:, _I1] * b[:, _I2] - a[:, _I2] * b[:, _I1]


def placed_distance(gm: pin.GeometryModel, gd: pin.GeometryData, req: coal.DistanceRequest, i: int, j: int) -> float:
    """Coal's signed distance between geometries ``i`` and ``j`` at their placements ``gd.oMg``."""
    gos = gm.geometryObjects
    Mi, Mj = gd.oMg[i], gd.oMg[j]
    res = coal.DistanceResult()
    coal.distance(
        gos[i].geometry,
        coal.Transform3s(Mi.rotation, Mi.translation),
        gos[j].geometry,
        coal.Transform3s(Mj.rotation, Mj.translation),
        req,
        res,
    )
    return float(res.min_distance)
