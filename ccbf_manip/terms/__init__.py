"""Terms of the distance field: families of constraint functions F_i(q) ≥ 0.

See :mod:`ccbf_manip.terms.term` for the protocol a new kind of F_i implements (docs/terms.md).
"""

from .callable import CallableTerm, CustomTerm
from .collision import CollisionPairs
from .joint_limits import JointLimits
from .term import KinematicState, StatefulTerm, Term, TermRows, TermValues, TimeVaryingTerm, as_term

__all__ = [
    "CallableTerm",
    "CollisionPairs",
    "CustomTerm",
    "JointLimits",
    "KinematicState",
    "StatefulTerm",
    "Term",
    "TermRows",
    "TermValues",
    "TimeVaryingTerm",
    "as_term",
]
