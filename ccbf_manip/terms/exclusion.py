"""Which candidate pairs are not terms of D: pairs whose distance cannot change with q.

The one place that decides it (docs/terms.md, "Excluded pairs"): :func:`split_pairs` keeps a
candidate pair only when some joint velocity moves its two geometries relative to each other
(:func:`relative_support` non-zero), or when its obstacle asks to keep it; :func:`report`
measures the excluded ones once, at ``robot.q0``. A new exclusion rule is one more test in
:func:`split_pairs`.
"""

from __future__ import annotations

from typing import Any

import coal
import numpy as np
import pinocchio as pin

from ._common import ExcludedPair, placed_distance

__all__ = ["relative_support", "report", "split_pairs"]


def relative_support(masks: np.ndarray, joints: np.ndarray) -> np.ndarray:
    """s_b − s_a per pair: the velocity columns that move geometry 2 relative to geometry 1.

    ``masks`` are the support masks (njoints × nvExtended), ``joints`` the (P, 2) parent joints.
    """
    return masks[joints[:, 1]] - masks[joints[:, 0]]


def split_pairs(
    candidates: list[tuple[int, int]], support: np.ndarray, keep: set[int]
) -> tuple[np.ndarray, list[tuple[int, int]], list[tuple[int, int]]]:
    """(mask of kept candidates, kept pairs, excluded pairs).

    A pair is kept when its relative support is not zero, or when geometry 2 is in ``keep``
    (obstacles whose hook keeps their fixed pairs).
    """
    movable = np.any(support != 0, axis=1) | np.array([j in keep for _, j in candidates], dtype=bool)
    kept = [p for p, k in zip(candidates, movable, strict=True) if k]
    fixed = [p for p, k in zip(candidates, movable, strict=True) if not k]
    return movable, kept, fixed


def report(
    robot: Any, gm: pin.GeometryModel, fixed: list[tuple[int, int]], *, tolerance: float, epa_tolerance: float
) -> list[ExcludedPair]:
    """Signed distances at ``robot.q0`` of the excluded pairs ``fixed`` (constant in q)."""
    if not fixed:
        return []
    model = robot.model
    data = model.createData()
    pin.framesForwardKinematics(model, data, robot.q0)
    gdata = pin.GeometryData(gm)
    pin.updateGeometryPlacements(model, data, gm, gdata)
    req = coal.DistanceRequest()
    req.gjk_tolerance = tolerance
    req.epa_tolerance = epa_tolerance
    gos = gm.geometryObjects
    return [ExcludedPair(f"{gos[i].name} | {gos[j].name}", placed_distance(gm, gdata, req, i, j)) for i, j in fixed]
