"""Guard rows: a barrier on each of the smallest terms while D < 0.

D > 0 implies every F_i > 0, but D < 0 (q inside the margin δ) does not bound any single term:
the barrier row only keeps D from falling, so min F can fall to D(start) + δ − h·ln m while
another term recedes. A random collision-free start of a compact robot is often inside the
margin (the dev corpus: 48 of 860 runs on 12 robots penetrated that way, e.g. solo12 and bolt,
whose legs' pairs are all within a few cm). While D < 0 the filter therefore adds, for each of
the :data:`GUARD_ROWS` smallest computed terms with F_i < δ, the row

::

    n_iᵀμ ≥ b_i,   n_i = ∇F_i/‖∇F_i‖,   b_i = the barrier bound of F_i (:func:`barrier_bound`),

i.e. Ḟ_i ≥ α(F_i): a term clear of contact stays clear, one in contact recovers. The rows are
part of the QP at every step (the unused ones are trivial, ``−INF`` lower bound), so the QP
keeps its size and the solver its warm start; with D ≥ 0 they are all trivial and the filter is
the paper's. docs/filter.md has the measurements.
"""

from __future__ import annotations

import math

import numpy as np

from ..field import Evaluation
from .gains import Gain

__all__ = ["GUARD_ROWS", "barrier_bound", "guard_rows"]

#: Rows per step; the smallest terms first.
GUARD_ROWS = 4


def barrier_bound(alpha: float, gnorm: float, dF_dt: float, *, rate: str, reference: float) -> float:
    """Right-hand side b of the row nᵀμ ≥ b (n = ∇F/‖∇F‖) that enforces Ḟ ≥ α(F) (filter module docstring).

    α(F), or α(F)·g_ref/‖∇F‖ where α(F) < 0 and ‖∇F‖ < g_ref (``rate="gradient"``), minus
    (∂F/∂t)/‖∇F‖.
    """
    bound = alpha * reference / gnorm if alpha < 0.0 and gnorm < reference and rate == "gradient" else alpha
    if dF_dt != 0.0:
        bound -= dF_dt / gnorm
    return bound


def guard_rows(
    ev: Evaluation,
    alpha: Gain,
    *,
    count: int,
    tolerance: float,
    rate: str,
    reference: float,
    obstacle_velocity: bool,
) -> tuple[np.ndarray, np.ndarray, list[int]]:
    """The guard rows of one step: (n_i as rows (k × nv), b_i (k,), term indices), k ≤ ``count``.

    Terms: computed rows with F_i < δ (δ = softmin − D) and ‖∇F_i‖ ≥ ``tolerance``, the
    smallest F_i first. Nothing when D ≥ 0 or ``count`` is 0.
    """
    n = ev.gradient.size
    if not ev.D < 0.0 or count <= 0:
        return _no_rows(n)
    margin = ev.softmin - ev.D
    values = ev.values[ev.row_index]
    order = np.argsort(values, kind="stable")
    normals: list[np.ndarray] = []
    bounds: list[float] = []
    terms: list[int] = []
    times = ev.row_time_derivatives if obstacle_velocity else None
    for k in order:
        F = float(values[k])
        if not F < margin or len(terms) == count:
            break
        g = ev.rows[k]
        gnorm = math.sqrt(float(g @ g))
        if not (gnorm >= tolerance and math.isfinite(gnorm)):
            continue
        dF_dt = float(times[k]) if times is not None else 0.0
        normals.append(g / gnorm)
        bounds.append(barrier_bound(float(alpha(F)), gnorm, dF_dt, rate=rate, reference=reference))
        terms.append(int(ev.row_index[k]))
    if not terms:
        return _no_rows(n)
    return np.array(normals), np.array(bounds), terms


_NO_ROWS: dict[int, tuple[np.ndarray, np.ndarray]] = {}


def _no_rows(n: int) -> tuple[np.ndarray, np.ndarray, list[int]]:
    """No guard rows (the usual step, D ≥ 0): shared read-only empty arrays, not two new ones per step."""
    empty = _NO_ROWS.get(n)
    if empty is None:
        normals, bounds = np.zeros((0, n)), np.zeros(0)
        normals.flags.writeable = bounds.flags.writeable = False
        empty = _NO_ROWS[n] = (normals, bounds)
    return empty[0], empty[1], []
