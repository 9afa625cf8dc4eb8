"""QP backends behind :class:`~ccbf_manip.control.qp.QPSolver` (daqp is the default, proxsuite the other).

A new backend is one file here with a class that has ``name``, ``setup(n, n_in, box)``,
``solve(g, C, l) -> (x, z, iterations, solved)`` and ``reset()``, plus one line in
:data:`BACKENDS`; ``tests/contract/test_backends.py`` runs the KKT contract test on it.
"""

from __future__ import annotations

from collections.abc import Callable

from ...exceptions import ConfigurationError
from ..qp import QPSolver
from .daqp import Daqp
from .proxsuite import ProxsuiteDense

__all__ = ["BACKENDS", "DEFAULT_BACKEND", "Daqp", "ProxsuiteDense", "make_solver"]

BACKENDS: dict[str, Callable[..., QPSolver]] = {"daqp": Daqp, "proxsuite": ProxsuiteDense}

# The default, picked by measurement (``python -m ccbf_manip.bench`` prints every backend on the
# same QPs): on the panda bench daqp's warm-started solve is ~2x faster than proxsuite's
# (median 20.8 vs 42.9 µs through this interface; 6.5 vs 39 µs raw) and returns the cold-start
# answer exactly (tests/contract/test_backends.py::test_warm_start_equals_cold_start).
DEFAULT_BACKEND = "daqp"


def make_solver(solver: str | QPSolver | None, *, eps_abs: float = 1e-9) -> QPSolver:
    """A backend from a name in :data:`BACKENDS`, an instance (used as is), or None (:data:`DEFAULT_BACKEND`)."""
    if solver is None:
        solver = DEFAULT_BACKEND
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
