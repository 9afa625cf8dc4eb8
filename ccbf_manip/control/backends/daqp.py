"""QP backend: DAQP (a dual active-set solver, https://github.com/darnstrom/daqp).

DAQP solves min ½xᵀHx + fᵀx s.t. b_l ≤ [I; A] x ≤ b_u, the first entries of the bounds being
simple bounds on x (here the velocity box) and the rest the rows C. Its multipliers λ are
negative on an active lower bound and positive on an active upper one: in the dual
convention of :mod:`ccbf_manip.control.qp` z = (λ_rows, λ_box).

Warm start: ``Model.update`` keeps the working set of the previous solve, so a step whose
active set did not change costs one iteration. An active-set method ends on the exact
solution of the KKT system of its final working set, so a warm start returns the cold start's
answer (measured: bit-identical on the 3000 QPs of the panda bench, 0 differences; 6.5 µs
warm, 16.7 µs cold, against 39 µs for the proxsuite backend on the same QPs).

A row without a lower bound (l = −INF = −1e20) is passed as is: DAQP's infinity is 1e30 and a
bound at −1e20 is never active. The rows have no upper bound (1e30).
"""

from __future__ import annotations

import math

import daqp
import numpy as np

__all__ = ["Daqp"]

_DAQP_INF = 1e30
_SOLVED = 1  # DAQP exitflag: optimal solution found (2: soft optimum, < 0: failure)


class Daqp:
    """DAQP behind the :class:`~ccbf_manip.control.qp.QPSolver` protocol.

    Args:
        eps_abs:
            DAQP's primal feasibility tolerance (``primal_tol``).
        iter_limit:
            Maximum number of active-set iterations.
    """

    name = "daqp"

    def __init__(self, *, eps_abs: float = 1e-9, iter_limit: int = 1000) -> None:
        self.eps_abs = float(eps_abs)
        self.iter_limit = int(iter_limit)
        self.model: daqp.Model | None = None

    def setup(self, n: int, n_in: int, box: np.ndarray | None) -> None:
        """Preallocate the bounds [box; rows] (the model is built at the first solve)."""
        self.n = n
        self.n_in = n_in
        self.nb = 0 if box is None else n
        upper_box = np.zeros(0) if box is None else np.asarray(box, dtype=float)
        self._H = np.eye(n)
        self._f = np.zeros(n)
        self._upper = np.concatenate([upper_box, np.full(n_in, _DAQP_INF)])
        self._lower = np.concatenate([-upper_box, np.full(n_in, -_DAQP_INF)])
        self._sense = np.zeros(self.nb + n_in, dtype=np.int32)
        # z = (λ_rows, λ_box) in one gather (a concatenate of two slices cost ~2.5 µs, this ~0.5 µs)
        self._order = np.concatenate([np.arange(self.nb, self.nb + n_in), np.arange(self.nb)])
        self.model = None

    def reset(self) -> None:
        """A new model at the next solve: no working set from the past."""
        self.model = None

    def _new_model(self, C: np.ndarray) -> daqp.Model:
        model = daqp.Model()
        flag, _ = model.setup(self._H, self._f, C, self._upper, self._lower, self._sense)
        if flag < 0:
            raise RuntimeError(f"daqp setup failed (exitflag {flag})")
        model.settings = {"primal_tol": self.eps_abs, "iter_limit": self.iter_limit}
        return model

    def solve(self, g: np.ndarray, C: np.ndarray, lower: np.ndarray) -> tuple[np.ndarray, np.ndarray, int, bool]:
        """Solve min ½‖x‖² + gᵀx s.t. lower ≤ Cx, |x| ≤ box; return (x, z, iterations, solved)."""
        self._f[:] = g
        self._lower[self.nb :] = lower
        if self.model is None:
            self.model = self._new_model(C)
        else:
            flag = self.model.update(f=self._f, A=C, blower=self._lower)
            if flag < 0:
                raise RuntimeError(f"daqp update failed (exitflag {flag})")
        x, _, flag, info = self.model.solve()
        lam = info["lam"]
        z = lam[self._order]
        # NaN/inf anywhere in x; the sum of a list of n floats, not x.sum() (~0.5 µs against ~2.8 µs)
        solved = flag == _SOLVED and math.isfinite(sum(x.tolist()))
        return x, z, int(info["iterations"]), solved
