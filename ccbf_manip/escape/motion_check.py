r"""Clearance-certified edge checks for the OMPL oracle (conservative advancement in joint space).

OMPL's default motion validator checks an edge at every ``resolution`` step. Far from obstacles
most of those checks are wasted: a configuration whose smallest pair distance is d certifies
every configuration within a joint-space ball around it. For a chain of revolute and prismatic
joints, a point of the geometry moved by joint i travels at most r_i per radian (metre), r_i
bounding its distance to the joint's axis (:func:`joint_reach`). A robot–obstacle distance then
changes by at most Σ_i r_i |Δq_i| along a straight segment in joint space; so does a
self-collision distance (a joint that moves both bodies moves them rigidly together, which
leaves their distance unchanged, and every other joint moves only one of them). So, with slack
s = d(q) − clearance > 0, the whole segment part with Σ_i r_i |Δq_i| < s is valid, and the
check jumps there in one step.

:func:`advance_check` walks an edge from both ends with steps of max(certified, resolution):
never coarser than the discrete check, and, where the certificate is longer, with no gap at
all. Measured on MBM panda problems 1–3 (docs/mbm.md): the same 50 k distance evaluations
explore several times more edge length.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np
import pinocchio as pin

__all__ = ["advance_check", "geometry_reach", "joint_reach", "pair_rates"]


def _geometry_radius(geom: pin.GeometryObject) -> float:
    """Radius about its parent joint's origin of a geometry object (its local AABB's bounding sphere)."""
    g = geom.geometry
    g.computeLocalAABB()
    M = geom.placement
    centre = M.translation + M.rotation @ np.asarray(g.aabb_center, dtype=float)
    return float(np.linalg.norm(centre) + g.aabb_radius)


def _joint_kinds(model: pin.Model) -> list[str] | None:
    """Joint kinds ("R" / "P") of joints 1..njoints−1; ``None`` if another type or an unbounded prismatic joint."""
    kinds = []
    for j in range(1, model.njoints):
        short = model.joints[j].shortname()
        if short.startswith("JointModelR") and model.nvs[j] == 1:
            kinds.append("R")
        elif short.startswith("JointModelP") and model.nvs[j] == 1:
            iq = model.idx_qs[j]
            if not (np.isfinite(model.lowerPositionLimit[iq]) and np.isfinite(model.upperPositionLimit[iq])):
                return None
            kinds.append("P")
        else:
            return None
    return kinds


def _offset(model: pin.Model, kinds: list[str], j: int) -> float:
    """Largest distance of joint j's origin from its parent's origin (a prismatic joint adds its travel)."""
    d = float(np.linalg.norm(model.jointPlacements[j].translation))
    if kinds[j - 1] == "P":
        iq = model.idx_qs[j]
        d += float(max(abs(model.lowerPositionLimit[iq]), abs(model.upperPositionLimit[iq])))
    return d


def geometry_reach(model: pin.Model, geometry: pin.GeometryModel, index: int) -> np.ndarray | None:
    """(nv,): for each joint, a bound on how fast geometry object ``index`` moves per unit of that joint.

    For a revolute (or continuous) ancestor joint, the largest distance from its origin to the
    object (an upper bound of the distance to its axis, for every configuration: the
    joint-to-joint offsets down the chain, prismatic travel included, plus the object's bounding
    sphere); for a prismatic ancestor, 1; 0 for the other joints. ``None`` when the model has
    another joint type (free-flyer, planar, spherical, mimic) or an unbounded prismatic joint:
    no certificate, the caller falls back to the discrete check.
    """
    kinds = _joint_kinds(model)
    if kinds is None:
        return None
    geom = geometry.geometryObjects[index]
    r = np.zeros(model.nv)
    j = int(geom.parentJoint)
    dist = _geometry_radius(geom) if j > 0 else 0.0
    while j > 0:  # up the chain: dist is the bound about joint j's origin
        r[model.idx_vs[j]] = 1.0 if kinds[j - 1] == "P" else dist
        dist += _offset(model, kinds, j)
        j = int(model.parents[j])
    return r


def joint_reach(model: pin.Model, geometry: pin.GeometryModel) -> np.ndarray | None:
    """Per joint (nv,), the largest :func:`geometry_reach` over all geometry objects (``None``: see there)."""
    if _joint_kinds(model) is None:
        return None
    r = np.zeros(model.nv)
    for k in range(len(geometry.geometryObjects)):
        rk = geometry_reach(model, geometry, k)
        if rk is not None:
            r = np.maximum(r, rk)
    return r


def pair_rates(field: Any, model: pin.Model) -> np.ndarray | None:
    """(P, nv): per collision pair of ``field``, the rate bound of each joint on the pair's distance.

    A joint that moves both bodies of a self pair leaves their distance unchanged, one that
    moves neither does not change it either; one that moves only body a (or b) changes it by at
    most a's (b's) :func:`geometry_reach` for that joint. Obstacles do not move with the joints.
    ``None`` when the field has no pair geometry to read or the joints have no bound.
    """
    pair_set = getattr(getattr(field, "pairs", None), "pair_set", None)
    geoms = getattr(pair_set, "pair_geoms", None)
    gm = getattr(pair_set, "geometry_model", None)
    if geoms is None or gm is None or _joint_kinds(model) is None:
        return None
    cache: dict[int, tuple[np.ndarray, np.ndarray]] = {}

    def reach(g: int) -> tuple[np.ndarray, np.ndarray]:
        """(rate bound, moved-by mask) of geometry g."""
        if g not in cache:
            moved = np.zeros(model.nv, dtype=bool)
            for j in model.supports[int(gm.geometryObjects[g].parentJoint)]:
                if j > 0:
                    moved[model.idx_vs[j]] = True
            cache[g] = (geometry_reach(model, gm, g), moved)  # type: ignore[assignment]
        return cache[g]

    rates = np.zeros((len(geoms), model.nv))
    for p, (ga, gb) in enumerate(np.asarray(geoms, dtype=int)):
        (ra, ma), (rb, mb) = reach(int(ga)), reach(int(gb))
        rates[p] = np.where(ma & mb, 0.0, np.where(ma, ra, 0.0) + np.where(mb, rb, 0.0))
    return rates


def advance_check(
    slack: Callable[[np.ndarray], np.ndarray | None],
    a: np.ndarray,
    b: np.ndarray,
    rates: np.ndarray,
    resolution: float,
) -> bool:
    """Whether the segment a → b (joint-velocity coordinates, straight) keeps every pair's slack > 0.

    ``slack(v)`` is the (P,) vector d_p(v) − clearance (``None``: v is invalid, e.g. outside
    the joint limits); ``rates`` (P, nv) bounds how fast each pair's distance changes per unit
    of each coordinate (:func:`pair_rates`; a (nv,) vector applies to every pair). The segment
    is walked from both ends; each valid point certifies the next min_p s_p / (rates_p · |b − a|)
    of the segment, and the step is at least ``resolution`` (joint-space norm) — the discrete
    check's own step.
    """
    delta = np.asarray(b, dtype=float) - np.asarray(a, dtype=float)
    length = float(np.linalg.norm(delta))
    rate = np.atleast_2d(rates) @ np.abs(delta)  # metres of distance change per unit of the parameter
    if rate.size == 1:  # one rate for every pair
        rate = np.full(1, float(rate[0]))
    moving = rate > 0
    min_step = 1.0 if length <= 0 else min(1.0, resolution / length)
    lo, hi, side = 0.0, 1.0, 0
    while lo <= hi:
        t = lo if side == 0 else hi
        s = slack(a + t * delta)
        if s is None or not np.all(s > 0):
            return False
        if rate.size == 1:
            certified = float(np.min(s)) / float(rate[0]) if moving[0] else 1.0
        else:
            certified = float(np.min(s[moving] / rate[moving])) if np.any(moving) else 1.0
        step = max(min_step, certified)
        if side == 0:
            lo = t + step
        else:
            hi = t - step
        side ^= 1
    return True
