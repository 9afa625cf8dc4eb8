"""User terms: any callable giving F(q) and its Jacobian (e.g. the drones' inter-robot
vertical-cylinder distance, paper §V-B)."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from .term import KinematicState

__all__ = ["CallableTerm", "CustomTerm"]

_NAN_WITNESS = np.full((2, 3), np.nan)


@dataclass(frozen=True)
class CustomTerm:
    """User constraint functions F(q) ≥ 0 with their Jacobian.

    Attributes
    ----------
    labels:
        One label per row.
    fn:
        ``fn(q) -> (values, jacobian)`` with shapes (k,) and (k, nv).
    geometric:
        Whether the values are geometric distances in metres (then they count in the
        reported true minimum distance).
    """

    labels: tuple[str, ...]
    fn: Callable[[np.ndarray], tuple[np.ndarray, np.ndarray]]
    geometric: bool = False


class CallableTerm:
    """The :class:`~ccbf_manip.terms.term.Term` of a :class:`CustomTerm` (values and
    Jacobian from one call of ``fn``, shapes checked)."""

    sparse = False

    def __init__(self, spec: CustomTerm, nv: int) -> None:
        self.spec = spec
        self.labels = list(spec.labels)
        self.geometric = bool(spec.geometric)
        self.nv = nv
        self._values = np.zeros(len(self.labels))
        self._jacobian = np.zeros((len(self.labels), nv))

    def values(self, state: KinematicState) -> np.ndarray:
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
        self._values, self._jacobian = vals, jac
        return vals

    def rows(self, state: KinematicState, idx: np.ndarray) -> np.ndarray:
        """The Jacobian rows returned with the last values."""
        return self._jacobian[idx]

    def distances(self) -> np.ndarray | None:
        """The values, when the term is geometric."""
        return self._values if self.geometric else None

    def witnesses(self, idx: np.ndarray) -> np.ndarray:
        """No witness points (NaN)."""
        return np.broadcast_to(_NAN_WITNESS, (idx.size, 2, 3)).copy()

    def time_derivative(self, idx: np.ndarray) -> np.ndarray:
        """Time-invariant: ∂F/∂t = 0."""
        return np.zeros(idx.size)
