r"""The :class:`Term` protocol: a family of scalar constraint functions F_i(q) ≥ 0.

The paper's D(q) folds m scalar constraints F_i(q) ≥ 0 into one function (§IV-A). A
*term* supplies a block of k of them — a batch of collision pairs, the joint-limit rows, a
user callable — evaluated on one shared :class:`KinematicState` (forward kinematics and the
WORLD-frame joint Jacobians, computed once per q by the field).

A term answers five questions, in this order on one state:

1. ``values(state)`` — F (size k);
2. ``rows(state, idx)`` — ∇F_i for the local rows ``idx`` (``len(idx) × nv``), so that the
   field can skip rows whose softmin weight is negligible;
3. ``distances()`` — for geometric terms, the true distances (metres) of the last
   ``values`` call (what "min distance" reports), else ``None``;
4. ``witnesses(idx)`` — world witness points [p₁, p₂] of the rows ``idx`` computed by the
   last ``rows`` call (``len(idx) × 2 × 3``; NaN where a term has none);
5. ``time_derivative(idx)`` — ∂F_i/∂t of the rows ``idx`` of the last ``rows`` call: how F_i
   changes at fixed q because the scene moves (obstacle velocities, issue 11). Zero for
   terms that do not depend on time (joint limits, callables). A term without this method
   is treated as time-invariant by the field (terms written before issue 11 keep working;
   :class:`TimeVaryingTerm` is the protocol with this method).

A new kind of F_i is one class implementing this protocol, passed to
:class:`~ccbf_manip.field.DistanceField` with ``terms=[...]``.

Optional extension: culling (issue 10). A term with the class attribute ``cullable = True``
is evaluated after the others, as ``values(state, bound=b, slack=s)``: b is the smallest F of
the terms evaluated before it (``inf``: none), s = cutoff·h (``inf``: no culling, e.g. with
``full_jacobian=True``). It may then report, for a row i, a lower bound L_i ≤ F_i instead of
F_i, provided L_i ≥ min(b, smallest F it computed) + s (so F_i ≥ min_j F_j + s: a softmin
weight ≤ e^{−cutoff}), and flags those rows in the attribute ``culled`` (bool mask of the
last ``values`` call); the field never asks ``rows`` for them and shows them as culled, not
as distances. Called as ``values(state)`` it computes every row.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol, runtime_checkable

import numpy as np
import pinocchio as pin

__all__ = ["KinematicState", "Term", "TimeVaryingTerm"]


@dataclass
class KinematicState:
    """The kinematics shared by every term at one configuration.

    Attributes
    ----------
    q:
        The configuration (size nq).
    model, data:
        The Pinocchio model and its data after ``computeJointJacobians(model, data, q)``:
        joint placements ``data.oMi`` and WORLD-frame joint Jacobians ``data.J``.
    """

    q: np.ndarray
    model: pin.Model
    data: pin.Data

    @classmethod
    def compute(cls, model: pin.Model, data: pin.Data, q: np.ndarray) -> KinematicState:
        """Run ``computeJointJacobians`` (forward kinematics included) once at q."""
        pin.computeJointJacobians(model, data, q)
        return cls(q, model, data)


@runtime_checkable
class Term(Protocol):
    """A block of constraint functions F_i(q) ≥ 0 with their gradients (see module doc)."""

    #: One label per row, e.g. ``"panda_link3_0 | wall"`` or ``"joint2 lower"``.
    labels: list[str]
    #: Whether the rows are geometric distances in metres (count in the minimum distance).
    geometric: bool
    #: Whether :meth:`rows` is costly enough per row for the field to skip negligible rows.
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
class TimeVaryingTerm(Term, Protocol):
    """A :class:`Term` with the optional fifth method (module doc): ∂F_i/∂t.

    Kept out of :class:`Term` itself so that terms written before issue 11 still satisfy
    ``isinstance(term, Term)``; the field calls ``time_derivative`` where it exists and uses
    ∂F_i/∂t = 0 otherwise. Every built-in term implements it.
    """

    def time_derivative(self, idx: np.ndarray) -> np.ndarray:
        """∂F_i/∂t (size ``len(idx)``) of the rows ``idx`` of the last :meth:`rows` call."""
        ...
