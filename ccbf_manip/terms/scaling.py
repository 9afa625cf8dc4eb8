"""Per-term scales so that no always-close pair or short joint range caps D.

D is a softmin of every F_i, so it can never exceed the smallest F_i's largest value. Two
kinds of term kept D below the circulation band on robots outside the registry (with the
generated SRDF, 2000 random q): self pairs that are always close but sometimes collide
(an iiwa-type arm's link5–link7 in [−0.011, 0.031] m, a 6-DoF arm's link4–link6 ≤ 0.042, a
quadruped's trunk–upper leg ≤ 0.031, the MotionBenchMaker ur5's base–upper arm ≤ 0.009) and
short joint ranges (a panda's free fingers, 0–0.04 m: D ≤ 0.013 with no obstacle).

* A self pair whose largest distance d_max,i over :data:`SAMPLES` random configurations
  (fixed seed, cached on the robot) is below :data:`CLOSE` (the default band edge) gets
  F_i = s_i·d_i with s_i = min(:data:`REFERENCE` / d_max,i, :data:`MAX_SCALE`). s_i > 0 keeps
  the sign, so D > 0 still implies every pair clear.
* A joint-limit row of a joint whose half range is below :data:`CLOSE` gets the gain
  g_j = :data:`REFERENCE` / (half its range): at mid-range both rows are then 0.1.

Every other term keeps s = g = 1: the registry robots' terms are unchanged (their closest
always-near pair, ur5's wrist 1–ee link, reaches 0.052 m).
"""

from __future__ import annotations

from collections.abc import Sequence

import coal
import numpy as np
import pinocchio as pin

from ._common import placed_distance

__all__ = ["CLOSE", "MAX_SCALE", "REFERENCE", "SAMPLES", "joint_limit_gains", "self_pair_scales"]

#: The value (m or rad) a lifted term reaches: twice the default band edge.
REFERENCE = 0.1
#: Terms that cannot exceed this (the default band edge, m or rad) are lifted to REFERENCE.
CLOSE = 0.05
#: The largest self-pair scale: a pair never farther than 5 mm apart keeps s = 20.
MAX_SCALE = 20.0
#: Random configurations per robot for the self pairs' largest distances.
SAMPLES = 128

_CACHE_ATTR = "_self_pair_max_distance"


def _max_distances(robot, gm: pin.GeometryModel, pairs: Sequence[tuple[int, int]]) -> np.ndarray:
    from ..collision_matrix import sample_configurations

    model, data, gd = robot.model, robot.model.createData(), pin.GeometryData(gm)
    req = coal.DistanceRequest()
    qs = sample_configurations(model, SAMPLES, np.random.default_rng(0))
    best = np.full(len(pairs), -np.inf)
    for q in qs:
        pin.framesForwardKinematics(model, data, q)
        pin.updateGeometryPlacements(model, data, gm, gd)
        for k, (i, j) in enumerate(pairs):
            best[k] = max(best[k], placed_distance(gm, gd, req, i, j))
    return best


def self_pair_scales(robot, gm: pin.GeometryModel, pairs: Sequence[tuple[int, int]]) -> np.ndarray:
    """s_i of the self pairs ``pairs`` (robot geometry indices, the first ones of ``gm``)."""
    if not pairs:
        return np.ones(0)
    cache: dict[tuple[int, int], float] = robot.__dict__.setdefault(_CACHE_ATTR, {})
    todo = [p for p in pairs if p not in cache]
    if todo:
        cache.update(zip(todo, _max_distances(robot, gm, todo).tolist(), strict=True))
    dmax = np.array([cache[p] for p in pairs])
    s = np.where(dmax > 0, REFERENCE / np.where(dmax > 0, dmax, 1.0), MAX_SCALE)
    return np.where(dmax < CLOSE, np.minimum(s, MAX_SCALE), 1.0)


def joint_limit_gains(model: pin.Model) -> np.ndarray:
    """g_j per 1-DoF joint with finite limits, in :class:`~.joint_limits.JointLimits` order."""
    out = []
    for j in range(1, model.njoints):
        if model.nqs[j] != 1 or model.nvs[j] != 1:
            continue
        iq = model.idx_qs[j]
        lo, hi = model.lowerPositionLimit[iq], model.upperPositionLimit[iq]
        if not (np.isfinite(lo) and np.isfinite(hi)) or hi - lo > 1e9:
            continue
        half = 0.5 * (hi - lo)
        out.append(REFERENCE / half if 0 < half < CLOSE else 1.0)
    return np.array(out)
