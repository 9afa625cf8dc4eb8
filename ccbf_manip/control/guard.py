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

Feature switches: the distance between two convex hulls is the minimum over their features, so
it has concave kinks where two witness features are equally close, and Coal reports one of them.
A row on that one alone lets the command cut into the other: on the dev corpus (bolt, base and
upper leg) the witness alternated every step between two features 6 cm apart whose gradients
had cosine −0.15, and F fell 10⁻⁵ per 0.6 ms step against a guarded rate of 10⁻⁷. So a guarded
term whose normal switched (cosine below :data:`SWITCH_COS`) keeps its previous feature's
normal as a second row with the same bound (:class:`GuardMemory`; up to :data:`SWITCH_ROWS`
such rows) until q has moved :data:`SWITCH_RADIUS` away: both features are then held to first
order, whichever one Coal reports.
"""

from __future__ import annotations

import math

import numpy as np

from ..field import Evaluation
from .gains import Gain

__all__ = ["GUARD_ROWS", "SWITCH_COS", "SWITCH_RADIUS", "SWITCH_ROWS", "GuardMemory", "barrier_bound", "guard_rows"]

#: Rows per step; the smallest terms first.
GUARD_ROWS = 4
#: Extra rows for the previous normals of terms whose witness feature switched.
SWITCH_ROWS = 2
#: A normal that turned below this cosine since the previous step is a feature switch.
SWITCH_COS = 0.9
#: The previous step's normals are used only while every coordinate of q moved less than this.
SWITCH_RADIUS = 0.05


def barrier_bound(alpha: float, gnorm: float, dF_dt: float, *, rate: str, reference: float) -> float:
    """Right-hand side b of the row nᵀμ ≥ b (n = ∇F/‖∇F‖) that enforces Ḟ ≥ α(F) (filter module docstring).

    α(F), or α(F)·g_ref/‖∇F‖ where α(F) < 0 and ‖∇F‖ < g_ref (``rate="gradient"``), minus
    (∂F/∂t)/‖∇F‖.
    """
    bound = alpha * reference / gnorm if alpha < 0.0 and gnorm < reference and rate == "gradient" else alpha
    if dF_dt != 0.0:
        bound -= dF_dt / gnorm
    return bound


class GuardMemory:
    """Per guarded term, its normal and the last *different* one (a feature switch).

    Each is kept with the q where it was the term's reported normal. A feature is forgotten once
    q has moved :data:`SWITCH_RADIUS` (any coordinate) from there, or when the term is no longer
    guarded.
    """

    __slots__ = ("normals",)

    def __init__(self) -> None:
        self.normals: dict[int, list[tuple[np.ndarray, np.ndarray]]] = {}

    def clear(self) -> None:
        """Forget every term (a reset)."""
        self.normals = {}

    def near(self, q: np.ndarray) -> dict[int, list[np.ndarray]] | None:
        """The remembered normals of each term recorded within :data:`SWITCH_RADIUS` of q."""
        out: dict[int, list[np.ndarray]] = {}
        for i, entries in self.normals.items():
            kept = [n for n, at in entries if _within(q, at)]
            if kept:
                out[i] = kept
        return out or None

    def store(self, q: np.ndarray, normals: np.ndarray, terms: list[int]) -> None:
        """Remember this step: each term's reported normal (its first row), and its previous one if it switched."""
        old, self.normals = self.normals, {}
        for i, n in zip(terms, normals, strict=True):
            if i in self.normals:
                continue
            entries = [(n, q.copy())]
            for m, at in old.get(i, ()):
                if float(m @ n) < SWITCH_COS and _within(q, at):
                    entries.append((m, at))
                    break
            self.normals[i] = entries


def _within(q: np.ndarray, at: np.ndarray) -> bool:
    """Whether every coordinate of q is within :data:`SWITCH_RADIUS` of ``at``."""
    return at.shape == q.shape and float(np.max(np.abs(q - at))) < SWITCH_RADIUS


def guard_rows(
    ev: Evaluation,
    alpha: Gain,
    *,
    count: int,
    tolerance: float,
    rate: str,
    reference: float,
    obstacle_velocity: bool,
    previous: dict[int, list[np.ndarray]] | None = None,
    switch_rows: int = SWITCH_ROWS,
) -> tuple[np.ndarray, np.ndarray, list[int]]:
    """The guard rows of one step: (n_i as rows (k × nv), b_i (k,), the term of each row).

    Terms: computed rows with F_i < δ (δ = softmin − D) and ‖∇F_i‖ ≥ ``tolerance``, the
    smallest F_i first, at most ``count``. Then, for each of them, every normal in ``previous``
    (:meth:`GuardMemory.near`, by term) that differs from its normal now (cosine below
    :data:`SWITCH_COS`), with the same bound, at most ``switch_rows`` (a term then appears twice).
    Nothing when D ≥ 0 or ``count`` is 0.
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
    if previous:
        for j in range(len(terms)):
            for old in previous.get(terms[j], ()):
                if switch_rows > 0 and float(old @ normals[j]) < SWITCH_COS:
                    normals.append(old)
                    bounds.append(bounds[j])
                    terms.append(terms[j])
                    switch_rows -= 1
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
