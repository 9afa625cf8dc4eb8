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

__all__ = ["advance_check", "joint_reach", "pair_rates"]


def _geometry_radius(geom: pin.GeometryObject) -> float:
    """Radius about its parent joint's origin of a geometry object (its local AABB's bounding sphere)."""
    g = geom.geometry
    g.computeLocalAABB()
    M = geom.placement
    centre = M.translation + M.rotation @ np.asarray(g.aabb_center, dtype=float)
    return float(np.linalg.norm(centre) + g.aabb_radius)


def joint_reach(model: pin.Model, geometry: pin.GeometryModel) -> np.ndarray | None:
    """Per joint (nv,), a bound on how far any geometry point moves per unit of its velocity coordinate.

    For a revolute (or continuous) joint, the largest distance from the joint's origin to a
    geometry point of its subtree (an upper bound of the distance to its axis, for every
    configuration: the chain's joint-to-joint offsets plus the geometry's bounding sphere); for a
    prismatic joint, 1. ``None`` when the model has another joint type (free-flyer, planar,
    spherical, mimic): no certificate, the caller falls back to the discrete check.
    """
    nv = model.nv
    kinds = []
    for j in range(1, model.njoints):
        short = model.joints[j].shortname()
        if short.startswith("JointModelR") and model.nvs[j] == 1:
            kinds.append("R")
        elif short.startswith("JointModelP") and model.nvs[j] == 1:
            kinds.append("P")
        else:
            return None
    # reach[j]: radius about joint j's origin of everything carried by joint j
    reach = np.zeros(model.njoints)
    for geom in geometry.geometryObjects:
        reach[geom.parentJoint] = max(reach[geom.parentJoint], _geometry_radius(geom))
    for j in range(model.njoints - 1, 0, -1):  # children have larger indices than parents
        p = model.parents[j]
        if p > 0:
            offset = float(np.linalg.norm(model.jointPlacements[j].translation))
            reach[p] = max(reach[p], offset + reach[j])
    r = np.zeros(nv)
    for j in range(1, model.njoints):
        r[model.idx_vs[j]] = 1.0 if kinds[j - 1] == "P" else reach[j]
    return r


def pair_rates(field: Any, reach: np.ndarray) -> np.ndarray | None:
    """(P, nv): per collision pair of ``field``, r_i for the joints that move one body but not the other.

    A joint that moves both bodies of a self pair leaves their distance unchanged; a joint that
    moves neither does not change it either. The field's pair support masks (s_b − s_a per
    pair) name the others. ``None`` when the field has no such masks (the caller then uses
    ``reach`` for every pair).
    """
    pairs = getattr(field, "pairs", None)
    masks = getattr(getattr(pairs, "pair_set", None), "pair_masks", None)
    if masks is None or masks.ndim != 2 or masks.shape[1] != reach.size:
        return None
    return np.abs(masks) * reach[None, :]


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
