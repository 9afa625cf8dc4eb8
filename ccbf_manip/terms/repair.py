"""The one repair ladder of collision-pair results: failed queries, non-finite and inconsistent results.

Every pair result that cannot be used as is climbs the same rungs (:class:`RepairLadder`); what
made each rung necessary, with the measurements, is in docs/terms.md, "Repair".
"""

from __future__ import annotations

import math
import warnings
from typing import Any

import coal
import numpy as np
import pinocchio as pin

from ._common import COAL_FAILED
from .checks import PairCheck, inconsistent, off_support

__all__ = ["LOOSE_TOLERANCES", "SHIFTS", "RepairLadder"]

#: Rung 1 (a failed query: Coal reports ∓DBL_MAX): the pair's own query at these GJK/EPA tolerances.
LOOSE_TOLERANCES = (1e-5, 1e-4)
#: Rung 4 (a degenerate contact): shifts (metres) of geometry 2 along a fixed generic direction.
SHIFTS = (1e-9, 1e-8, 1e-7, 1e-6)
_SHIFT_DIRECTION = np.array([0.5773502691896258, 0.5773502691896258, 0.5773502691896258])

Result = tuple[float, np.ndarray, np.ndarray, np.ndarray]


def _query(g1: Any, M1: pin.SE3, g2: Any, M2: pin.SE3, tol: float, epa_tol: float) -> Result:
    """One fresh Coal query (new solver: no support hint or guess carried over)."""
    req = coal.DistanceRequest()
    req.gjk_tolerance, req.epa_tolerance = tol, epa_tol
    res = coal.DistanceResult()
    coal.distance(
        g1, coal.Transform3s(M1.rotation, M1.translation), g2, coal.Transform3s(M2.rotation, M2.translation), req, res
    )
    return (
        res.min_distance,
        np.asarray(res.getNearestPoint1()),
        np.asarray(res.getNearestPoint2()),
        np.asarray(res.normal),
    )


def _consistent(c: Result, check: PairCheck) -> bool:
    return not inconsistent(np.array([c[0]]), c[1][None], c[2][None], c[3][None], check)[0]


class RepairLadder:
    """Re-query pair results that cannot be used as is; what stays broken becomes NaN, reported once.

    The rungs, in order (the first that gives a consistent, finite answer wins):

    1. a failed query (|d| ≥ 1e300, at the distance stage): the pair's own query again at the
       looser tolerances :data:`LOOSE_TOLERANCES` (the result stays in the geometry data, so d
       and the witnesses remain one result);
    2. at the witness stage, any non-finite or self-contradicting result: the query with the
       geometries swapped (mapped back: p₁ ↔ p₂, n → −n) and the original order, both with a
       fresh solver at the tolerance τ; among consistent answers the one whose witness points
       pass the support test best;
    3. the same at 100 τ;
    4. geometry 2 shifted by :data:`SHIFTS` (a degenerate contact), p₂ mapped back as p₁ + d n.

    A result no rung fixes is NaN (D and ∇D are then NaN, the controller returns its fallback)
    and a warning names the pair the first time.

    Args:
        geometry_model: The pairs' geometry model.
        geometry_data: Its data (placements of the current state).
        pair_geoms: (P, 2) geometry indices of the pairs.
        labels: Pair labels, for the report.
        tolerance: Coal's GJK tolerance τ.
        epa_tolerance: Coal's EPA tolerance.
    """

    def __init__(
        self,
        geometry_model: pin.GeometryModel,
        geometry_data: pin.GeometryData,
        pair_geoms: np.ndarray,
        labels: list[str],
        *,
        tolerance: float,
        epa_tolerance: float,
    ) -> None:
        self.geometry_model = geometry_model
        self.geometry_data = geometry_data
        self.pair_geoms = pair_geoms
        self.labels = labels
        self.tolerance = tolerance
        self.epa_tolerance = epa_tolerance
        #: tolerances of the consistency test, counters and the pairs already reported
        self.check = PairCheck.for_tolerance(tolerance)
        self._results = list(geometry_data.distanceResults)

    # ------------------------------------------------------------------ rung 1: failed queries
    def failed_distances(self, d: np.ndarray, idx: np.ndarray) -> np.ndarray:
        """``d`` (pairs ``idx``) with every failed query re-run at looser tolerances, else NaN (rung 1)."""
        reqs = self.geometry_data.distanceRequests
        for j in np.flatnonzero(~(np.abs(d) < COAL_FAILED)):
            k = int(idx[j])
            req = reqs[k]
            for tol in LOOSE_TOLERANCES:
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

    # ------------------------------------------------------------------ rungs 2-4: witness stage
    def suspect(self, d: np.ndarray, n: np.ndarray, pts: np.ndarray, derived: bool) -> bool:
        """Whether :meth:`repair` may change a row: some result non-finite or inconsistent.

        Where n = (p₂ − p₁)/d (``derived``), ‖p₂ − p₁‖ − |d| = (‖n‖ − 1)|d|, so the test reads
        ‖n‖ alone (one pass instead of two; 2e-16 rounding against tolerances ≥ 1e-9).
        """
        if not derived:
            k = d.size
            return bool(inconsistent(d, pts[:k], pts[k:], n, self.check).any())
        err = np.abs(np.sqrt((n * n).sum(axis=1)) - 1.0)
        check = self.check
        return not (float(err.max()) <= check.normal_tol and float((err * np.abs(d)).max()) <= check.gap_tol)

    def repair(self, idx: np.ndarray, d: np.ndarray, n: np.ndarray, pts: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Rows ``idx`` checked and the bad ones repaired: ``d`` in place, returns (n, pts = [p₁; p₂])."""
        k = idx.size
        bad = inconsistent(d, pts[:k], pts[k:], n, self.check)
        if not bad.any():
            return n, pts
        n, p1, p2 = n.copy(), pts[:k].copy(), pts[k:].copy()
        for j in np.flatnonzero(bad):
            best = self._climb(int(idx[j]))
            if best is not None:
                d[j], p1[j], p2[j], n[j] = best
                self.check.repaired += 1
                continue
            d[j] = math.nan
            p1[j] = p2[j] = n[j] = math.nan
            self.check.failed += 1
            label = self.labels[int(idx[j])]
            if label not in self.check.warned:
                self.check.warned.add(label)
                warnings.warn(
                    f"Coal returned a self-contradicting distance for pair '{label}' in both query orders; "
                    "the pair is NaN (the controller falls back) — check the configuration and the geometry",
                    RuntimeWarning,
                    stacklevel=4,
                )
        return n, np.concatenate((p1, p2))

    def _climb(self, pair: int) -> Result | None:
        """The first consistent answer of rungs 2-4 for one pair, or ``None``."""
        gos, oMg = self.geometry_model.geometryObjects, self.geometry_data.oMg
        ga, gb = (int(x) for x in self.pair_geoms[pair])
        G, M = (gos[ga].geometry, gos[gb].geometry), (oMg[ga], oMg[gb])
        check, epa = self.check, self.epa_tolerance
        for tol in (self.tolerance, 100.0 * self.tolerance):
            ds, q2, q1, ns = _query(G[1], M[1], G[0], M[0], tol, max(tol, epa))
            best: tuple[float, Result] | None = None
            for c in ((ds, q1, q2, -ns), _query(G[0], M[0], G[1], M[1], tol, max(tol, epa))):
                if not _consistent(c, check):
                    continue
                score = off_support(G, M, c[1], c[2], c[3], tol=tol)
                score = 0.0 if math.isnan(score) else score
                if best is None or score < best[0]:
                    best = (score, c)
            if best is not None:
                return best[1]
        for s in SHIFTS:
            M2 = pin.SE3(M[1].rotation, M[1].translation + s * _SHIFT_DIRECTION)
            ds, q1, _, ns = _query(G[0], M[0], G[1], M2, self.tolerance, max(self.tolerance, epa))
            c = (ds, q1, q1 + ds * ns, ns)
            if _consistent(c, check):
                return c
        return None
