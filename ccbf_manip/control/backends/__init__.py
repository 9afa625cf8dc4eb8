"""QP backends behind :class:`~ccbf_manip.control.qp.QPSolver` (proxsuite is the default).

A new backend is one file here with a class that has ``name``, ``setup(n, n_in, box)``,
``solve(g, C, l) -> (x, z, iterations, solved)`` and ``reset()``, plus one line in
:data:`BACKENDS`; ``tests/test_control_backends.py`` runs the KKT contract test on it.
"""

from __future__ import annotations

from collections.abc import Callable

from ...exceptions import ConfigurationError
from ..qp import QPSolver
from .proxsuite import ProxsuiteDense

__all__ = ["BACKENDS", "ProxsuiteDense", "make_solver"]

BACKENDS: dict[str, Callable[..., QPSolver]] = {"proxsuite": ProxsuiteDense}


def make_solver(solver: str | QPSolver | None, *, eps_abs: float = 1e-9) -> QPSolver:
    """A backend from a name in :data:`BACKENDS`, an instance (used as is), or None (proxsuite)."""
    if solver is None:
        solver = "proxsuite"
    if isinstance(solver, str):
        try:
            factory = BACKENDS[solver]
        except KeyError:
            raise ConfigurationError(
                f"solver must be one of {sorted(BACKENDS)} or a QPSolver, got {solver!r}"
            ) from None
        return factory(eps_abs=eps_abs)
    if not isinstance(solver, QPSolver):
        raise ConfigurationError(f"solver must be one of {sorted(BACKENDS)} or a QPSolver, got {type(solver).__name__}")
    return solver
