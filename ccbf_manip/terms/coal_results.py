"""The compiled Coal kernels (``ccbf_manip_native``): thin typed wrappers.

Which kernel strategy a pairs term uses, and the first-use checks against the Python
references, live in :mod:`.kernels`; loading the module (and when it is not used) in
:mod:`ccbf_manip.compiled`, whose names are re-exported here. The measurements behind the
design are in docs/terms.md.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import pinocchio as pin

from ..compiled import _COMPILED, KERNEL_ABI, compiled_attribute, compiled_status, has_kernel
from ._common import COAL_FAILED

__all__ = [
    "COLUMNS",
    "KERNEL_ABI",
    "bindings_table",
    "compiled_attribute",
    "compiled_status",
    "culled_query",
    "has_kernel",
    "lower_bounds",
    "pair_rows",
    "query",
    "read",
]

#: table columns: d, p₁ (3), p₂ (3), n (3)
COLUMNS = 10


def query(
    geometry_model: pin.GeometryModel, geometry_data: pin.GeometryData, idx: np.ndarray, table: np.ndarray
) -> None:
    """Run Coal on the pairs ``idx`` (int64) and write their rows [d, p₁, p₂, n] of ``table``."""
    _COMPILED.query(geometry_model, geometry_data, idx, table)


def read(geometry_data: pin.GeometryData, idx: np.ndarray, table: np.ndarray) -> None:
    """Copy the stored Coal results of the pairs ``idx`` (int64) into their rows of ``table``."""
    _COMPILED.read(geometry_data, idx, table)


def lower_bounds(data: pin.Data, bounds: tuple, out: np.ndarray) -> None:
    """The culling lower bounds of every pair, compiled (``ccbf_manip_native.lower_bounds``).

    Geometry g is the capsule [A_g, B_g] of radius r_g (its local ends placed by ``data.oMi``
    of its joint). A robot–obstacle pair k gets ‖c − π_[A,B](c)‖ − reach_k (c: the obstacle's
    bounding-sphere centre, reach_k = r_g + R_o + slack); a self pair (a, b) the distance from
    the centre of b's segment to a's segment minus r_a + r_b + slack + ‖B_b − A_b‖/2. The
    ``bounds`` is :attr:`.culling.CapsuleBounds.pack`; ``out`` is filled.
    """
    _COMPILED.lower_bounds(data, bounds, out)


def pair_rows(
    data: pin.Data,
    table: np.ndarray,
    idx: np.ndarray,
    d: np.ndarray,
    masks: np.ndarray,
    coincident: float,
    rows: np.ndarray,
    n: np.ndarray,
    pts: np.ndarray,
) -> tuple[int, float, float]:
    """∇d rows of the pairs ``idx`` from the table's witnesses (``ccbf_manip_native.pair_rows``).

    n = (p₂ − p₁)/d and row = ([n; p₁ × n]ᵀ J) ⊙ (s_b − s_a), J = ``data.J``; fills ``rows``
    (k × nv), ``n`` (k × 3) and ``pts`` (2k × 3: p₁ rows then p₂ rows). Returns (status,
    max |‖n‖ − 1|, max |‖n‖ − 1|·|d|), status 1 when some |d| < ``coincident`` (nothing filled),
    2 when a value is not finite, 0 otherwise.
    """
    status, err, gap = _COMPILED.pair_rows(data, table, idx, d, masks, coincident, rows, n, pts)
    return int(status), float(err), float(gap)


def culled_query(
    geometry_model: pin.GeometryModel,
    geometry_data: pin.GeometryData,
    data: pin.Data,
    bounds: tuple,
    squared: bool,
    scale: float,
    factor: np.ndarray | None,
    lift: np.ndarray | None,
    peak: np.ndarray | None,
    lift_power: float,
    bound: float,
    slack: float,
    seeds: int,
    d: np.ndarray,
    computed: np.ndarray,
    table: np.ndarray,
) -> tuple[int, bool]:
    """The staged culled query of :func:`.culling.staged_query` in one call (``ccbf_manip_native.culled_query``).

    F is the pair set's :class:`~._common.ValueMap` (``squared``, ``scale``, per-pair ``factor``,
    plateau ``lift`` and ``peak``, each ``None`` when absent; ``lift_power`` must be the one
    compiled in). Lower bounds d̲ of every pair (:func:`lower_bounds`); Coal for the ``seeds`` pairs of smallest
    F(d̲), whose smallest F, or ``bound`` if lower, is an upper bound F̄ ≥ min F; then for every
    pair with F(d̲) < F̄ + ``slack``; then for every pair with d̲ below the smallest computed
    distance. Fills ``d`` (distances, d̲ where not queried), ``computed`` and the queried rows of
    ``table``. Returns (pairs queried, whether a query failed: then stop and retry elsewhere).
    """
    n, failed = _COMPILED.culled_query(
        geometry_model, geometry_data, data, bounds, (squared, scale, factor, lift, peak, lift_power), bound, slack,
        seeds, COAL_FAILED, table, d, computed,
    )  # fmt: skip
    return int(n), bool(failed)


def bindings_table(results: list[Any], idx: np.ndarray) -> np.ndarray:
    """Rows [d, p₁, p₂, n] of the pairs ``idx``, read from ``coal.DistanceResult`` objects.

    Read through the Python bindings: the reference the compiled table is checked against.
    """
    res = [results[k] for k in idx.tolist()]
    return np.array([[r.min_distance, *r.getNearestPoint1(), *r.getNearestPoint2(), *r.normal] for r in res]).reshape(
        -1, COLUMNS
    )
