"""Hardening of :class:`~ccbf_manip.terms.collision.CollisionPairs` results (issues 5 and 9):
failed Coal queries retried, NaN witnesses repaired, self-contradicting results checked
(:mod:`.checks`), cylinder witnesses refined (:mod:`.refine`), and the report of fixed pairs."""

from __future__ import annotations

import math
from typing import Any

import coal
import numpy as np
import pinocchio as pin

from . import checks, refine
from ._common import COAL_FAILED, ExcludedPair

__all__ = ["RepairMixin"]


class RepairMixin:
    """Retry, repair, check and refine pair results (a part of :class:`CollisionPairs`)."""

    # attributes and methods of CollisionPairs used here (declared for the type checker)
    robot: Any
    geometry_model: pin.GeometryModel
    geometry_data: pin.GeometryData
    tolerance: float
    epa_tolerance: float
    coincident: float
    pair_check: checks.PairCheck
    pair_geoms: np.ndarray
    refined: np.ndarray
    refine_limit: float
    _any_refined: bool
    _results: list[Any]
    last_values: Any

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
