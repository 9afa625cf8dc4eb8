"""Pairs whose distance no joint motion can change: detected by sampling, left out of D.

Fixed pairs (two geometries that cannot move relative to each other) are found from the
kinematic tree (:mod:`.collision`). Others move but keep their distance: a link that only
spins about its own axis, or any link turning about a vertical joint axis above a table
(a rotation about z does not change heights), keeps a constant distance to it. As terms of D
they are constant with ∇F = 0 and, as the smallest F, flatten ∇D (measured: robots on the
README's table scene had ‖∇D‖ < 1e-3 at 41–68 % of random collision-free configurations,
the closest pair always link1–table).

A pair is tested on the configurations :func:`sample_configurations` draws (joint limits,
random rotations, and ±1 m of base translation for floating bases), after placing its
geometries with the robot's kinematics:

* *invariant* — the signed distance varies by less than :data:`INVARIANT_TOLERANCE` (1 mm:
  tessellated axisymmetric links) over every sample, q0 included;
* *always overlapping* (robot–obstacle pairs only) — negative at every sample: no command
  can clear it (a box placed through the shoulder). Such a pair would keep D < 0 at every q
  and the filter would chase it forever; it is left out of D and the controller reports
  ``constant_overlap`` with a zero command instead.

Most pairs leave after two samples (q0 and one random q differ); the rest are evaluated on
all :data:`SAMPLES` samples. Obstacles that move (non-zero twist) are not tested: a pose
that keeps a distance constant now may not later.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import coal
import numpy as np
import pinocchio as pin

from ..collision_matrix import sample_configurations
from ._common import ExcludedPair, placed_distance

__all__ = [
    "INVARIANT_TOLERANCE",
    "SAMPLES",
    "PairClass",
    "classify_pairs",
    "constant_pairs",
    "sample_configurations_with_base",
]

#: Samples per tested pair (q0 and 31 random configurations, fixed seed).
SAMPLES = 32
#: A pair whose signed distance spans less than this (metres) over the samples is invariant.
#: Not 1e-9 (Coal's repeatability): a tessellated cylinder spinning on its axis varies by
#: r·(1 − cos(π/k)) — 0.2 mm for r = 5 cm and k = 32 facets, 1 mm for k = 16 — and kinova's
#: link 2 kept 0.23925–0.23926 m to the README's table with ‖∇D‖ < 1e-3 on most samples.
#: The reported distance is the smallest sampled one.
INVARIANT_TOLERANCE = 1e-3
_BASE_SPAN = 1.0  # ± metres of base translation sampled for free and planar bases


@dataclass(frozen=True)
class PairClass:
    """Result of :func:`classify_pairs` for the tested pairs (aligned with its input)."""

    invariant: np.ndarray
    overlapping: np.ndarray
    #: the smallest sampled distance of the invariant and overlapping pairs (0 for the others)
    distance: np.ndarray


def sample_configurations_with_base(model: pin.Model, count: int, rng: np.random.Generator) -> np.ndarray:
    """:func:`~ccbf_manip.collision_matrix.sample_configurations` plus base translations.

    Free-flyer and planar root joints also get a translation uniform in ±1 m: a distance that
    only a base translation changes must not look constant.
    """
    q = sample_configurations(model, count, rng)
    for j in range(1, model.njoints):
        kind, i = model.joints[j].shortname(), model.idx_qs[j]
        if kind == "JointModelFreeFlyer":
            q[:, i : i + 3] += rng.uniform(-_BASE_SPAN, _BASE_SPAN, (count, 3))
        elif kind == "JointModelPlanar":
            q[:, i : i + 2] += rng.uniform(-_BASE_SPAN, _BASE_SPAN, (count, 2))
    return q


def classify_pairs(
    model: pin.Model,
    q0: np.ndarray,
    gm: pin.GeometryModel,
    pairs: Sequence[tuple[int, int]],
    obstacle_pair: Sequence[bool],
    *,
    tolerance: float = 1e-10,
    samples: int = SAMPLES,
    seed: int = 0,
) -> PairClass:
    """Classify ``pairs`` (geometry indices in ``gm``) as invariant and/or always overlapping.

    ``obstacle_pair[k]`` says whether pair k is robot–obstacle (only those can be "always
    overlapping"; a self pair in collision everywhere is an SRDF matter).
    """
    n = len(pairs)
    invariant = np.zeros(n, dtype=bool)
    overlapping = np.zeros(n, dtype=bool)
    d0 = np.zeros(n)
    if n == 0:
        return PairClass(invariant, overlapping, d0)
    req = coal.DistanceRequest()
    req.gjk_tolerance = tolerance
    req.epa_tolerance = max(tolerance, 1e-6)
    data, gd = model.createData(), pin.GeometryData(gm)
    qs = np.vstack([q0[None, :], sample_configurations_with_base(model, samples - 1, np.random.default_rng(seed))])
    lo = np.full(n, np.inf)
    hi = np.full(n, -np.inf)
    alive = np.arange(n)
    for s, q in enumerate(qs):
        pin.framesForwardKinematics(model, data, q)
        pin.updateGeometryPlacements(model, data, gm, gd)
        for k in alive:
            d = placed_distance(gm, gd, req, *pairs[int(k)])
            lo[k], hi[k] = min(lo[k], d), max(hi[k], d)
        if s >= 1:  # keep only the pairs that could still be invariant or always overlapping
            still = (hi[alive] - lo[alive] < INVARIANT_TOLERANCE) | (np.asarray(obstacle_pair)[alive] & (hi[alive] < 0))
            alive = alive[still]
            if not alive.size:
                break
    for k in alive:
        d0[k] = lo[k]
        invariant[k] = hi[k] - lo[k] < INVARIANT_TOLERANCE
        overlapping[k] = bool(obstacle_pair[int(k)]) and hi[k] < 0
    return PairClass(invariant, overlapping, d0)


def constant_pairs(
    robot,
    gm: pin.GeometryModel,
    candidates: Sequence[tuple[int, int]],
    test: np.ndarray,
    obstacle_ids: set[int],
    *,
    tolerance: float,
) -> tuple[np.ndarray, list[ExcludedPair]]:
    """Which ``candidates`` (those with ``test`` set) are invariant or always overlapping.

    Returns the mask and their :class:`ExcludedPair` records (``reason`` ``"invariant"`` or
    ``"always overlapping"``, the smallest sampled distance). Called by the pair set.
    """
    idx = np.flatnonzero(test)
    mask = np.zeros(len(candidates), dtype=bool)
    if not idx.size:
        return mask, []
    tested = [candidates[int(k)] for k in idx]
    cls = classify_pairs(robot.model, robot.q0, gm, tested, [j in obstacle_ids for _, j in tested], tolerance=tolerance)
    gos, out = gm.geometryObjects, []
    for k, (i, j) in enumerate(tested):
        if cls.invariant[k] or cls.overlapping[k]:
            mask[idx[k]] = True
            reason = "invariant" if cls.invariant[k] else "always overlapping"
            out.append(ExcludedPair(f"{gos[i].name} | {gos[j].name}", float(cls.distance[k]), reason))
    return mask, out
