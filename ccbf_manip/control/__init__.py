"""The safety filter: gains, the QP and its backends, the controller, circulation policies.

* :mod:`~ccbf_manip.control.gains` — α, β and the Assumption-1 checks;
* :mod:`~ccbf_manip.control.qp` — the QP rows, the :class:`QPSolver` protocol, the checks;
* :mod:`~ccbf_manip.control.backends` — QP backends (daqp by default, proxsuite);
* :mod:`~ccbf_manip.control.filter` — :class:`CCBFController`;
* :mod:`~ccbf_manip.control.info` — :class:`FilterInfo`, :class:`Status`;
* :mod:`~ccbf_manip.control.policies` — :class:`CirculationPolicy`, :class:`FixedOmega`,
  :class:`AutoCirculation` (``omega="auto"``).
"""

from __future__ import annotations

from .backends import BACKENDS, ProxsuiteDense, make_solver
from .filter import CCBFController, GoalWarning
from .gains import LinearAlpha, LinearBeta, check_alpha, check_beta, check_beta_at_goal
from .info import FilterInfo, Status
from .policies import AutoCirculation, CirculationPolicy, FixedOmega, PolicyState, candidate_omegas
from .qp import QPSolver
from .speed import ApproachSpeed

__all__ = [
    "BACKENDS",
    "ApproachSpeed",
    "AutoCirculation",
    "CCBFController",
    "CirculationPolicy",
    "FilterInfo",
    "FixedOmega",
    "GoalWarning",
    "LinearAlpha",
    "LinearBeta",
    "PolicyState",
    "ProxsuiteDense",
    "QPSolver",
    "Status",
    "candidate_omegas",
    "check_alpha",
    "check_beta",
    "check_beta_at_goal",
    "make_solver",
]
