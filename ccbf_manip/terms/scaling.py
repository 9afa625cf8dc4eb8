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

* A *plateau* pair keeps its largest distance m_i over an open set of configurations: the
  closest feature is round about every joint axis between the two (a shoulder hub above a
  table, turning about a horizontal axis under a vertical one), so ∇F_i = 0 there, and as the
  smallest term it flattens ∇D (README table scene: ‖∇D‖ < 1e-3 at 4–25 % of collision-free q
  on 7 corpus arms, the closest pair always such a hub). Detected by sampling: at least
  :data:`PLATEAU_FRACTION` of the samples within :data:`PLATEAU_TOLERANCE` of the sampled
  largest distance (measured over 25 corpus arms, 128 samples: plateau pairs 20–115 samples,
  the others 1–15). Its F is lifted near its peak, F = c_i·(d + a_i·(d⁺/m_i)^16), to
  :data:`PLATEAU_REFERENCE` at d = m_i (a_i = REFERENCE/c_i − m_i); below half the peak the
  lift is under 1.5e-5·a_i, so the term is unchanged near contact. Self pairs are tested on
  every pair, robot–obstacle pairs of static obstacles on geometries at most
  :data:`PLATEAU_MAX_JOINTS` joints from the world (every obstacle plateau measured had 2).
"""

from __future__ import annotations

from collections.abc import Sequence

import coal
import numpy as np
import pinocchio as pin

from ._common import placed_distance

__all__ = [
    "CLOSE",
    "MAX_SCALE",
    "PLATEAU_FRACTION",
    "PLATEAU_MAX_JOINTS",
    "PLATEAU_REFERENCE",
    "PLATEAU_TOLERANCE",
    "REFERENCE",
    "SAMPLES",
    "joint_limit_gains",
    "obstacle_plateaus",
    "plateau_lifts",
    "self_pair_plateaus",
    "self_pair_scales",
]

#: The value (m or rad) a lifted term reaches: twice the default band edge.
REFERENCE = 0.1
#: Terms that cannot exceed this (the default band edge, m or rad) are lifted to REFERENCE.
CLOSE = 0.05
#: The largest self-pair scale: a pair never farther than 5 mm apart keeps s = 20.
MAX_SCALE = 20.0
#: Random configurations per robot for the self pairs' largest distances.
SAMPLES = 128

#: A pair within this (metres) of its sampled largest distance is at its peak (tessellated hubs
#: vary by up to 1 mm as they turn: see invariance.INVARIANT_TOLERANCE).
PLATEAU_TOLERANCE = 1e-3
#: A pair at its peak on at least this fraction of the samples is a plateau pair.
PLATEAU_FRACTION = 1 / 8
#: F of a plateau pair at its peak (m): above the other terms of an arm in a 1.5 m workspace.
PLATEAU_REFERENCE = 2.0
#: Robot–obstacle pairs are tested for a plateau on geometries at most this many joints from the world.
PLATEAU_MAX_JOINTS = 2

_CACHE_ATTR = "_self_pair_max_distance"
_PLATEAU_ATTR = "_self_pair_plateau"


def _sampled_distances(robot, gm: pin.GeometryModel, pairs: Sequence[tuple[int, int]], qs: np.ndarray) -> np.ndarray:
    """(len(qs), len(pairs)) signed distances with the robot at each sampled q."""
    model, data, gd = robot.model, robot.model.createData(), pin.GeometryData(gm)
    req = coal.DistanceRequest()
    out = np.empty((len(qs), len(pairs)))
    for s, q in enumerate(qs):
        pin.framesForwardKinematics(model, data, q)
        pin.updateGeometryPlacements(model, data, gm, gd)
        for k, (i, j) in enumerate(pairs):
            out[s, k] = placed_distance(gm, gd, req, i, j)
    return out


def _peaks(d: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(largest sampled distance, whether it is a plateau) per column of ``d``."""
    top = d.max(axis=0)
    at_peak = (d >= top - PLATEAU_TOLERANCE).sum(axis=0)
    return top, (at_peak >= PLATEAU_FRACTION * d.shape[0]) & (top > 0)


def _self_peaks(robot, gm: pin.GeometryModel, pairs: Sequence[tuple[int, int]]) -> None:
    """Fill the robot's caches of the self pairs' largest distances and plateaus."""
    from ..collision_matrix import sample_configurations

    cache: dict[tuple[int, int], float] = robot.__dict__.setdefault(_CACHE_ATTR, {})
    plateau: dict[tuple[int, int], bool] = robot.__dict__.setdefault(_PLATEAU_ATTR, {})
    todo = [p for p in pairs if p not in cache or p not in plateau]
    if todo:
        qs = sample_configurations(robot.model, SAMPLES, np.random.default_rng(0))
        top, flat = _peaks(_sampled_distances(robot, gm, todo, qs))
        cache.update(zip(todo, top.tolist(), strict=True))
        plateau.update(zip(todo, flat.tolist(), strict=True))


def self_pair_scales(robot, gm: pin.GeometryModel, pairs: Sequence[tuple[int, int]]) -> np.ndarray:
    """s_i of the self pairs ``pairs`` (robot geometry indices, the first ones of ``gm``)."""
    if not pairs:
        return np.ones(0)
    _self_peaks(robot, gm, pairs)
    dmax = np.array([robot.__dict__[_CACHE_ATTR][p] for p in pairs])
    s = np.where(dmax > 0, REFERENCE / np.where(dmax > 0, dmax, 1.0), MAX_SCALE)
    return np.where(dmax < CLOSE, np.minimum(s, MAX_SCALE), 1.0)


def self_pair_plateaus(robot, gm: pin.GeometryModel, pairs: Sequence[tuple[int, int]]) -> tuple[np.ndarray, np.ndarray]:
    """(plateau, m_i) of the self pairs ``pairs``: whether each is a plateau pair, its largest sampled distance."""
    if not pairs:
        return np.zeros(0, dtype=bool), np.zeros(0)
    _self_peaks(robot, gm, pairs)
    cache, plateau = robot.__dict__[_CACHE_ATTR], robot.__dict__[_PLATEAU_ATTR]
    return np.array([plateau[p] for p in pairs], dtype=bool), np.array([cache[p] for p in pairs])


def obstacle_plateaus(robot, gm: pin.GeometryModel, pairs: Sequence[tuple[int, int]]) -> tuple[np.ndarray, np.ndarray]:
    """(plateau, m_i) of robot–obstacle pairs (obstacles static at their pose in ``gm``); not cached."""
    from .invariance import sample_configurations_with_base

    if not pairs:
        return np.zeros(0, dtype=bool), np.zeros(0)
    qs = sample_configurations_with_base(robot.model, SAMPLES, np.random.default_rng(0))
    top, flat = _peaks(_sampled_distances(robot, gm, pairs, qs))
    return flat, top


def plateau_lifts(plateau: np.ndarray, peak: np.ndarray, factor: np.ndarray) -> np.ndarray:
    """a_i of :class:`~._common.ValueMap` per pair: F reaches PLATEAU_REFERENCE at its peak (0: no lift)."""
    return np.where(plateau & (peak > 0), np.maximum(PLATEAU_REFERENCE / factor - peak, 0.0), 0.0)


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
