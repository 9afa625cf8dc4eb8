"""The default QP backend: proxsuite's dense ProxQP, with the filter's settings defined once.

The settings (measured on the first release, proxsuite 0.8.0):

* ``eps_abs`` = 1e-9, ``eps_rel`` = 0, and the duality-gap test on with the same tolerance:
  without it the returned point satisfies the residual tests but not complementarity to 1e-6
  (tests/control/test_filter.py::test_kkt_conditions), even from a cold start;
* ``max_iter`` = 1000, ``max_iter_in`` = 100: an infeasible QP then costs ~20 ms, not seconds
  (1500 × 1000 inner iterations);
* no warm start. WARM_START_WITH_PREVIOUS_RESULT returned the previous solution in 0
  iterations ("solved") when only l changed and a row had been active (seen: the point
  robot's CBF-QP kept returning u ≈ 0 from the previous run's spurious equilibrium at every
  step of the next run, with the barrier row inactive). These QPs are tiny (cold solve ≈
  50–65 µs here).

The first ``solve`` after ``setup``/``reset`` calls ``init`` (which also computes the
preconditioner); later ones ``update`` g, C, l and keep that preconditioner.
"""

from __future__ import annotations

import math

import numpy as np
import proxsuite

from ..qp import INF

__all__ = ["ProxsuiteDense"]

_SOLVED = proxsuite.proxqp.QPSolverOutput.PROXQP_SOLVED


class ProxsuiteDense:
    """proxsuite dense ProxQP behind the :class:`~ccbf_manip.control.qp.QPSolver` protocol.

    Args:
        eps_abs:
            Absolute tolerance of the primal, dual and duality-gap tests.
        max_iter, max_iter_in:
            Outer and inner iteration caps (module docstring).
    """

    name = "proxsuite"

    def __init__(self, *, eps_abs: float = 1e-9, max_iter: int = 1000, max_iter_in: int = 100) -> None:
        self.eps_abs = float(eps_abs)
        self.max_iter = int(max_iter)
        self.max_iter_in = int(max_iter_in)
        self.qp: proxsuite.proxqp.dense.QP | None = None
        self._initialized = False

    def setup(self, n: int, n_in: int, box: np.ndarray | None) -> None:
        """Create the dense QP of n variables, n_in rows and the optional box."""
        self.n = n
        self.box = box
        self.qp = proxsuite.proxqp.dense.QP(n, 0, n_in, box is not None)
        s = self.qp.settings
        s.eps_abs = self.eps_abs
        s.eps_rel = 0.0
        s.verbose = False
        s.max_iter = self.max_iter
        s.max_iter_in = self.max_iter_in
        s.initial_guess = proxsuite.proxqp.InitialGuess.NO_INITIAL_GUESS
        s.check_duality_gap = True
        s.eps_duality_gap_abs = self.eps_abs
        s.eps_duality_gap_rel = 0.0
        self._H = np.eye(n)
        self._u = np.full(n_in, INF)
        self._initialized = False

    @property
    def settings(self) -> proxsuite.proxqp.Settings:
        """Proxsuite's settings object (e.g. to lower ``max_iter`` in a test)."""
        if self.qp is None:
            raise RuntimeError("ProxsuiteDense.settings: call setup() first")
        return self.qp.settings

    def reset(self) -> None:
        """The next solve calls ``init`` again (new preconditioner, no memory of the past)."""
        self._initialized = False

    def solve(self, g: np.ndarray, C: np.ndarray, lower: np.ndarray) -> tuple[np.ndarray, np.ndarray, int, bool]:
        """Solve min ½‖x‖² + gᵀx s.t. lower ≤ Cx, |x| ≤ box; return (x, z, iterations, solved)."""
        qp = self.qp
        if qp is None:
            raise RuntimeError("ProxsuiteDense.solve: call setup() first")
        if not self._initialized:
            if self.box is not None:
                qp.init(self._H, g, None, None, C, lower, self._u, -self.box, self.box)
            else:
                qp.init(self._H, g, None, None, C, lower, self._u)
            self._initialized = True
        else:
            qp.update(g=g, C=C, l=lower, update_preconditioner=False)
        qp.solve()
        res = qp.results
        x = res.x.copy()
        solved = res.info.status == _SOLVED and math.isfinite(float(x.sum()))
        return x, res.z.copy(), int(res.info.iter), bool(solved)
