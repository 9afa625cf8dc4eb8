"""The reference posture q0 of a loaded robot: neutral, inside the joint limits, clear of self-contact.

Without a posture in the SRDF, q0 is Pinocchio's neutral configuration moved a margin inside
every joint's limits (:func:`neutral_in_limits`): neutral clipped onto a limit made
D(q0) = 0 − h ln k < 0 on four of nine outside URDFs. With an SRDF (its enabled self pairs),
:func:`clear_of_self_contact` then moves it away from self-contact: D is an averaged softmin,
D ≤ min F − h ln k with k terms near the minimum, so a neutral posture with two pairs 2 mm
apart (baxter's forearm–elbow, both arms) gave D(q0) = −0.006, an allegro hand's fingers 2 cm
apart −0.005. The move is a seeded local random search over the joints (the best of
:data:`SEARCH_SAMPLES` perturbations per round, shrinking steps), kept inside the limit margin;
it stops as soon as every enabled self pair is :data:`CLEARANCE` apart, and q0 stays
neutral when that already holds (the registry robots: unchanged) or when a pair is in
collision there (the SRDF then most likely misses a pair: the load warns).
"""

from __future__ import annotations

from collections.abc import Sequence

import coal
import numpy as np
import pinocchio as pin

__all__ = ["CLEARANCE", "LIMIT_MARGIN_FRACTION", "LIMIT_MARGIN_MAX", "clear_of_self_contact", "neutral_in_limits"]

#: q0 keeps this fraction of each joint's range (at most LIMIT_MARGIN_MAX) from its limits.
LIMIT_MARGIN_FRACTION = 0.1
LIMIT_MARGIN_MAX = 0.1
#: Self pairs closer than this (m) at q0 move q0 (three times the default smoothing h = 0.01:
#: D(q0) > 0 then holds for up to k = e³ ≈ 20 pairs at the minimum).
CLEARANCE = 0.03
#: Perturbations per round, rounds, and the first round's step (rad or m, halved per round).
SEARCH_SAMPLES = 32
SEARCH_ROUNDS = 4
SEARCH_STEP = 0.4


def _margins(model: pin.Model) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(lower, upper, mask) of the 1-DoF joints with finite limits, moved in by the margin."""
    lo = np.array(model.lowerPositionLimit, dtype=float)
    hi = np.array(model.upperPositionLimit, dtype=float)
    mask = np.zeros(model.nq, dtype=bool)
    for j in range(1, model.njoints):
        if model.nqs[j] == 1:
            i = model.idx_qs[j]
            if np.isfinite(lo[i]) and np.isfinite(hi[i]) and lo[i] <= hi[i] and hi[i] - lo[i] < 1e9:
                m = min(LIMIT_MARGIN_FRACTION * (hi[i] - lo[i]), LIMIT_MARGIN_MAX)
                lo[i], hi[i], mask[i] = lo[i] + m, hi[i] - m, True
    return lo, hi, mask


def neutral_in_limits(model: pin.Model) -> np.ndarray:
    """Neutral, with every 1-DoF joint moved at least a margin inside its limits.

    The margin is 10 % of the joint's range, at most 0.1 rad or m.
    """
    q = pin.neutral(model).copy()
    lo, hi, mask = _margins(model)
    q[mask] = np.minimum(np.maximum(q[mask], lo[mask]), hi[mask])
    return q


def _min_distance(model, data, gm, gd, req, pairs, q) -> float:
    pin.framesForwardKinematics(model, data, q)
    pin.updateGeometryPlacements(model, data, gm, gd)
    best = np.inf
    for i, j in pairs:
        res = coal.DistanceResult()
        d = coal.distance(
            gm.geometryObjects[i].geometry, gd.oMg[i], gm.geometryObjects[j].geometry, gd.oMg[j], req, res
        )
        best = min(best, d)
    return float(best)


def clear_of_self_contact(
    model: pin.Model, geometry_model: pin.GeometryModel, pairs: Sequence[tuple[int, int]], q0: np.ndarray
) -> np.ndarray:
    """q0 moved until the self pairs ``pairs`` (geometry indices) are :data:`CLEARANCE` apart.

    Returns q0 itself when they already are or when a pair is in collision at q0 (then the
    SRDF most likely misses a pair, and :func:`~ccbf_manip.robot.load_robot` warns with the
    fix), else the best configuration found (largest smallest distance) when the search cannot
    reach the clearance (e.g. a pair that is always closer). Deterministic (fixed seed). Only 1-DoF joints with finite limits move.
    """
    if not pairs:
        return q0
    data, gd, req = model.createData(), pin.GeometryData(geometry_model), coal.DistanceRequest()
    best_q, best = q0, _min_distance(model, data, geometry_model, gd, req, pairs, q0)
    if best >= CLEARANCE or best < 0.0:  # in collision: left as is, load_robot warns (an SRDF gap)
        return q0
    lo, hi, mask = _margins(model)
    if not mask.any():
        return q0
    rng = np.random.default_rng(0)
    step = SEARCH_STEP
    for _ in range(SEARCH_ROUNDS):
        for _k in range(SEARCH_SAMPLES):
            q = best_q.copy()
            q[mask] = np.clip(q[mask] + rng.normal(0.0, step, mask.sum()) * np.minimum(1.0, hi[mask] - lo[mask]),
                              lo[mask], hi[mask])  # fmt: skip
            d = _min_distance(model, data, geometry_model, gd, req, pairs, q)
            if d > best:
                best_q, best = q, d
                if best >= CLEARANCE:
                    return best_q
        step *= 0.5
    return best_q
