"""The :class:`Term` protocol: a family of constraint functions F_i(q) ≥ 0 (docs/terms.md).

A term answers two calls on one :class:`KinematicState`, and each answer is an immutable record:
:meth:`Term.evaluate` gives :class:`TermValues` (F, true distances, culled rows),
:meth:`Term.gradients` gives :class:`TermRows` (∇F rows, witness points, ∂F/∂t) for the rows the
field asks for. Terms written for the older five-method protocol (:class:`StatefulTerm`) are
wrapped by :func:`as_term`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Protocol, runtime_checkable

import numpy as np
import pinocchio as pin

__all__ = [
    "KinematicState",
    "StatefulAdapter",
    "StatefulMethods",
    "StatefulTerm",
    "Term",
    "TermRows",
    "TermValues",
    "TimeVaryingTerm",
    "as_term",
]


@dataclass
class KinematicState:
    """The kinematics shared by every term at one configuration.

    Attributes:
        q: The configuration (size nq).
        model: The Pinocchio model.
        data: Its data after ``computeJointJacobians(model, data, q)``: joint placements
            ``data.oMi`` and WORLD-frame joint Jacobians ``data.J``.
    """

    q: np.ndarray
    model: pin.Model
    data: pin.Data

    @classmethod
    def compute(cls, model: pin.Model, data: pin.Data, q: np.ndarray) -> KinematicState:
        """Run ``computeJointJacobians`` (forward kinematics included) once at q."""
        pin.computeJointJacobians(model, data, q)
        return cls(q, model, data)


@dataclass(frozen=True, init=False)
class TermValues:
    """What one :meth:`Term.evaluate` call found.

    Attributes:
        values: F_i of every row (size k). A culled row holds a lower bound F(d̲) ≤ F_i.
        distances: True signed distances (metres) of a geometric term, lower bounds d̲ on
            culled rows; ``None`` for other terms.
        culled: Rows reported at a lower bound (bool, size k), or ``None`` when none is.
        n_queried: Distance queries this call made (0 for terms that make none).
        token: Opaque data the term needs in :meth:`Term.gradients` (e.g. a call counter).
        minimum: ``values.min()`` when the term has it at hand without a NumPy call (the field
            then skips that reduction), else ``None``.
    """

    values: np.ndarray
    distances: np.ndarray | None = None
    culled: np.ndarray | None = None
    n_queried: int = 0
    token: Any = None
    minimum: float | None = None

    def __init__(
        self,
        values: np.ndarray,
        distances: np.ndarray | None = None,
        culled: np.ndarray | None = None,
        n_queried: int = 0,
        token: Any = None,
        minimum: float | None = None,
    ) -> None:
        # one dict update instead of the frozen dataclass's per-field object.__setattr__ (built
        # for every term at every step: ~1 µs against ~3.8 µs, timeit on the shared machine)
        self.__dict__.update(
            values=values, distances=distances, culled=culled, n_queried=n_queried, token=token, minimum=minimum
        )


@dataclass(frozen=True, init=False)
class TermRows:
    """What one :meth:`Term.gradients` call computed for the rows ``idx`` it was given.

    Attributes:
        rows: ∇F_i (``len(idx) × nv``).
        witnesses: World witness points [p₁, p₂] (``len(idx) × 2 × 3``), or ``None``.
        dF_dt: ∂F_i/∂t at fixed q (size ``len(idx)``), or ``None`` for time-invariant rows.
        revised: New values when computing the rows corrected some F_i (a re-queried pair),
            else ``None``; the field then folds the softmin again with them.
    """

    rows: np.ndarray
    witnesses: np.ndarray | None = None
    dF_dt: np.ndarray | None = None
    revised: TermValues | None = None

    def __init__(
        self,
        rows: np.ndarray,
        witnesses: np.ndarray | None = None,
        dF_dt: np.ndarray | None = None,
        revised: TermValues | None = None,
    ) -> None:
        # as TermValues: ~1 µs against ~2.7 µs per record
        self.__dict__.update(rows=rows, witnesses=witnesses, dF_dt=dF_dt, revised=revised)


@runtime_checkable
class Term(Protocol):
    """A block of constraint functions F_i(q) ≥ 0 with their gradients (docs/terms.md)."""

    #: One label per row, e.g. ``"panda_link3_0 | wall"`` or ``"joint2 lower"``.
    labels: list[str]
    #: Whether the rows are geometric distances in metres (count in the minimum distance).
    geometric: bool
    #: Whether :meth:`gradients` is costly enough per row for the field to skip negligible rows.
    sparse: bool

    def evaluate(self, state: KinematicState, *, bound: float = math.inf, slack: float = math.inf) -> TermValues:
        """F_i at ``state``; rows with F_i ≥ min(bound, own min) + slack may be culled."""
        ...

    def gradients(
        self, state: KinematicState, values: TermValues, idx: np.ndarray, *, exact_below: float = math.inf
    ) -> TermRows:
        """∇F_i of the rows ``idx`` at ``state`` (``values``: this state's :meth:`evaluate`).

        Rows with F_i ≤ ``exact_below`` need the most accurate gradient the term has; others
        may use a cheaper one.
        """
        ...


@runtime_checkable
class StatefulTerm(Protocol):
    """The older protocol: the answers of the last call are read back by later methods.

    ``values(state)``, then ``rows(state, idx)``, ``distances()`` and ``witnesses(idx)`` (and
    optionally ``time_derivative(idx)``, ``cullable`` with ``values(state, bound=, slack=)``
    and a ``culled`` mask). Still accepted everywhere a :class:`Term` is, through :func:`as_term`.
    """

    labels: list[str]
    geometric: bool
    sparse: bool

    def values(self, state: KinematicState) -> np.ndarray:
        """F_i at ``state`` (size ``len(labels)``)."""
        ...

    def rows(self, state: KinematicState, idx: np.ndarray) -> np.ndarray:
        """∇F_i (``len(idx) × nv``) of the local rows ``idx`` at ``state``."""
        ...

    def distances(self) -> np.ndarray | None:
        """True distances (metres) of the last :meth:`values` call, or ``None``."""
        ...

    def witnesses(self, idx: np.ndarray) -> np.ndarray:
        """World witness points (``len(idx) × 2 × 3``) of the last :meth:`rows` call."""
        ...


@runtime_checkable
class TimeVaryingTerm(StatefulTerm, Protocol):
    """A :class:`StatefulTerm` that also gives ∂F_i/∂t of the rows of its last ``rows`` call."""

    def time_derivative(self, idx: np.ndarray) -> np.ndarray:
        """∂F_i/∂t (size ``len(idx)``) of the rows ``idx`` of the last :meth:`rows` call."""
        ...


class StatefulAdapter:
    """A :class:`Term` around a :class:`StatefulTerm` (the older protocol).

    Args:
        term: The wrapped term; its methods are called in the order the older protocol expects.
    """

    def __init__(self, term: Any) -> None:
        self.term = term
        self.geometric = bool(term.geometric)
        self.sparse = bool(term.sparse)
        self.cullable = bool(getattr(term, "cullable", False))

    @property
    def labels(self) -> list[str]:
        """The wrapped term's labels."""
        return self.term.labels

    @labels.setter
    def labels(self, value: list[str]) -> None:
        self.term.labels = value

    def evaluate(self, state: KinematicState, *, bound: float = math.inf, slack: float = math.inf) -> TermValues:
        """``values`` (with bound and slack for a cullable term), then ``distances``."""
        term = self.term
        vals = term.values(state, bound=bound, slack=slack) if self.cullable else term.values(state)
        culled = getattr(term, "culled", None) if self.cullable else None
        d = term.distances() if self.geometric else None
        return TermValues(np.asarray(vals, dtype=float), d, culled)

    def gradients(
        self, state: KinematicState, values: TermValues, idx: np.ndarray, *, exact_below: float = math.inf
    ) -> TermRows:
        """``rows``, ``witnesses`` and, where it exists, ``time_derivative`` of ``idx``."""
        term = self.term
        rows = term.rows(state, idx)
        witnesses = np.asarray(term.witnesses(idx), dtype=float)
        time_derivative = getattr(term, "time_derivative", None)
        return TermRows(
            rows,
            None if np.isnan(witnesses).all() else witnesses,  # none to show
            time_derivative(idx) if time_derivative is not None else None,
        )


def as_term(term: Any) -> Term:
    """``term`` itself when it follows :class:`Term`, else a :class:`StatefulAdapter` around it."""
    if callable(getattr(term, "evaluate", None)) and callable(getattr(term, "gradients", None)):
        return term
    if all(callable(getattr(term, name, None)) for name in ("values", "rows", "distances", "witnesses")):
        return StatefulAdapter(term)
    raise TypeError(
        f"{type(term).__name__} is not a Term: implement evaluate(state) and gradients(state, values, idx) "
        "(or the older values/rows/distances/witnesses methods)"
    )


class StatefulMethods:
    """The older :class:`StatefulTerm` methods on top of :meth:`Term.evaluate` and :meth:`Term.gradients`.

    For code written against the older protocol: each method keeps the record of its call and
    the next method reads it. The field itself only uses the records.
    """

    _last_values: TermValues | None = None
    _last_rows: TermRows | None = None
    _last_rows_index: np.ndarray | None = None

    def values(self, state: KinematicState, *, bound: float = math.inf, slack: float = math.inf) -> np.ndarray:
        """F of :meth:`evaluate` (its record is kept for the next calls)."""
        self._last_values = self.evaluate(state, bound=bound, slack=slack)  # type: ignore[attr-defined]
        return self._last_values.values

    @property
    def culled(self) -> np.ndarray:
        """Culled rows of the last :meth:`values` call."""
        rec = self._last_values
        if rec is None or rec.culled is None:
            return np.zeros(len(self.labels), dtype=bool)  # type: ignore[attr-defined]
        return rec.culled

    def distances(self) -> np.ndarray | None:
        """Distances of the last :meth:`values` call (after any revision by :meth:`rows`)."""
        return None if self._last_values is None else self._last_values.distances

    def rows(self, state: KinematicState, idx: np.ndarray) -> np.ndarray:
        """∇F rows of :meth:`gradients` on the record of the last :meth:`values` call."""
        if self._last_values is None:
            self.values(state)
        out = self.gradients(state, self._last_values, idx)  # type: ignore[attr-defined]
        if out.revised is not None:
            self._last_values = out.revised
        self._last_rows, self._last_rows_index = out, idx
        return out.rows

    def _rows_of(self, idx: np.ndarray, what: str) -> TermRows:
        rec = self._last_rows
        if rec is None or self._last_rows_index is None or idx.size != self._last_rows_index.size:
            raise ValueError(f"{what}(idx) must be called with the rows of the last rows() call")
        return rec

    def witnesses(self, idx: np.ndarray) -> np.ndarray:
        """Witness points of the last :meth:`rows` call (NaN where the term has none)."""
        rec = self._rows_of(idx, "witnesses")
        return rec.witnesses if rec.witnesses is not None else np.full((idx.size, 2, 3), np.nan)

    def time_derivative(self, idx: np.ndarray) -> np.ndarray:
        """∂F/∂t of the last :meth:`rows` call (0 where the term is time-invariant)."""
        rec = self._rows_of(idx, "time_derivative")
        return rec.dF_dt if rec.dF_dt is not None else np.zeros(idx.size)
