"""User terms: any callable giving F(q) and its Jacobian.

For example the drones' inter-robot vertical-cylinder distance (paper §V-B).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from .term import KinematicState, StatefulMethods, TermRows, TermValues

__all__ = ["CallableTerm", "CustomTerm"]


@dataclass(frozen=True)
class CustomTerm:
    """User constraint functions F(q) ≥ 0 with their Jacobian.

    Attributes:
        labels: One label per row.
        fn: ``fn(q) -> (values, jacobian)`` with shapes (k,) and (k, nv).
        geometric: Whether the values are geometric distances in metres (then they count in the reported true
            minimum distance).
    """

    labels: tuple[str, ...]
    fn: Callable[[np.ndarray], tuple[np.ndarray, np.ndarray]]
    geometric: bool = False


class CallableTerm(StatefulMethods):
    """The :class:`~ccbf_manip.terms.term.Term` of a :class:`CustomTerm`.

    Values and Jacobian come from one call of ``fn`` (shapes checked); the Jacobian travels in the
    values record, so :meth:`gradients` needs no state of its own.
    """

    sparse = False

    def __init__(self, spec: CustomTerm, nv: int) -> None:
        self.spec = spec
        self.labels = list(spec.labels)
        self.geometric = bool(spec.geometric)
        self.nv = nv

    def evaluate(self, state: KinematicState, *, bound: float = math.inf, slack: float = math.inf) -> TermValues:
        """Call ``fn(q)`` and check the shapes (ValueError naming the term otherwise)."""
        vals, jac = self.spec.fn(state.q)
        vals = np.atleast_1d(np.asarray(vals, dtype=float))
        jac = np.atleast_2d(np.asarray(jac, dtype=float))
        k = len(self.labels)
        if vals.shape != (k,) or jac.shape != (k, self.nv):
            raise ValueError(
                f"custom term {tuple(self.labels[:1])}... returned shapes {vals.shape}, {jac.shape}; "
                f"expected ({k},), ({k}, {self.nv})"
            )
        return TermValues(vals, vals if self.geometric else None, token=jac)

    def gradients(
        self, state: KinematicState, values: TermValues, idx: np.ndarray, *, exact_below: float = math.inf
    ) -> TermRows:
        """The Jacobian rows ``fn`` returned with ``values``; no witnesses, time-invariant."""
        return TermRows(values.token[idx])
