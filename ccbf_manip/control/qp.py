"""The filter's QP (paper eq. 1, eq. 2) as arrays, the solver protocol, and the checks.

Every backend solves

::

    min_μ ½‖μ‖² + gᵀμ   s.t.   l ≤ Cμ,   −r ≤ μ ≤ r (if a box is given),

with g = −u_d (so the objective is ½‖μ − u_d‖² up to a constant) and the rows of C

* row 0, barrier: Nᵀμ ≥ α(D) (N = ∇D/‖∇D‖), or with moving obstacles the time-varying
  Nᵀμ ≥ α(D) − ∂D/∂t/‖∇D‖ (:mod:`ccbf_manip.control.filter`);
* row 1, circulation: T̂ᵀμ ≥ β(D) (T̂ = T/‖T‖, or the paper's literal T), or the trivial
  row 0ᵀμ ≥ −∞ when the CBF-QP or a vanishing T drops it;
* rows 2…, user rows Aμ ≥ b;
* then the joint-limit rows of joints released from D (:mod:`ccbf_manip.control.limit_rows`);
* then the guard rows n_iᵀμ ≥ b_i of the smallest terms while D < 0
  (:mod:`ccbf_manip.control.guard`; trivial rows otherwise).

A row without a lower bound carries l = −``INF`` (a finite stand-in: proxsuite and daqp
both treat ±1e20 as "no bound").

Dual convention (proxsuite's; every backend returns it): z has n_in + n entries, the rows'
duals then the box duals, and the KKT conditions (paper eq. 10) read

::

    μ = u_d − Cᵀ z_C − z_box,   z_C ≤ 0,   z_Cᵀ(Cμ − l) = 0,

so λ = −z_C ≥ 0 are the multipliers of the rows (u = u_d + N λ_N + T̂ λ_T + Aᵀλ_A − z_box)
and z_box,i > 0 when the upper bound μ_i = r_i is active, < 0 when the lower one is.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Protocol, runtime_checkable

import numpy as np

from ..exceptions import ConfigurationError

__all__ = [
    "BARRIER",
    "CIRCULATION",
    "INF",
    "USER",
    "KKTResiduals",
    "QPRows",
    "QPSolver",
    "ball_radius",
    "box_excess",
    "check_rows",
    "is_feasible",
    "kkt_residuals",
    "velocity_box",
]

INF = 1e20
BARRIER, CIRCULATION, USER = 0, 1, 2

VelocityLimit = float | Sequence[float] | np.ndarray | str | None


@runtime_checkable
class QPSolver(Protocol):
    """A QP backend: set up once for a size, then solved many times with new g, C, l.

    The Hessian is the identity and the upper bounds of the rows are +∞ (module docstring).
    ``setup`` is called once by the controller; ``solve`` on every filter step; ``reset``
    forgets any warm-start state (the next ``solve`` is a cold start).
    """

    name: str

    def setup(self, n: int, n_in: int, box: np.ndarray | None) -> None:
        """Prepare for QPs with ``n`` variables, ``n_in`` rows and the box |μ_i| ≤ box_i (or none)."""
        ...

    def solve(self, g: np.ndarray, C: np.ndarray, lower: np.ndarray) -> tuple[np.ndarray, np.ndarray, int, bool]:
        """Return ``(x, z, iterations, solved)``: primal, duals (module docstring), work, success.

        ``x`` and ``z`` are fresh arrays the caller may keep. May raise on solver trouble
        (the controller turns it into a ``"fallback"``).
        """
        ...

    def reset(self) -> None:
        """Cold-start the next solve."""
        ...


class QPRows:
    """The rows lower ≤ Cμ of the filter's QP, preallocated once (module docstring for the order).

    Args:
        n:
            Number of variables (the robot's nv).
        n_user:
            Number of user rows Aμ ≥ b.
        n_guard:
            Number of guard rows (after the limit rows, from :attr:`guard`).
        n_limit:
            Number of joint-limit rows (after the user rows, from :attr:`limit`).
    """

    def __init__(self, n: int, n_user: int, n_guard: int = 0, n_limit: int = 0) -> None:
        self.n = n
        self.n_user = n_user
        self.n_guard = n_guard
        self.n_limit = n_limit
        self.limit = USER + n_user
        self.guard = self.limit + n_limit
        self.n_in = 2 + n_user + n_limit + n_guard
        self.C = np.zeros((self.n_in, n))
        self.lower = np.full(self.n_in, -INF)
        self._guards_set = 0

    def set_barrier(self, N: np.ndarray, alpha: float) -> None:
        """Row 0: Nᵀμ ≥ α(D)."""
        self.C[BARRIER] = N
        self.lower[BARRIER] = alpha

    def set_circulation(self, t: np.ndarray | None, beta: float) -> None:
        """Row 1: tᵀμ ≥ β(D), or the trivial row when ``t`` is None."""
        if t is None:
            self.C[CIRCULATION] = 0.0
            self.lower[CIRCULATION] = -INF
        else:
            self.C[CIRCULATION] = t
            self.lower[CIRCULATION] = beta

    def set_user(self, A: np.ndarray, b: np.ndarray) -> None:
        """Rows 2…: Aμ ≥ b (already checked by :func:`check_rows`)."""
        self.C[USER : self.limit] = A
        self.lower[USER : self.limit] = b

    def set_limits(self, A: np.ndarray) -> None:
        """The joint-limit rows' A (``n_limit`` rows, constant), trivial until :meth:`set_limit_bounds`."""
        self.C[self.limit : self.guard] = A
        self.lower[self.limit : self.guard] = -INF

    def set_limit_bounds(self, b: np.ndarray) -> None:
        """New right-hand sides b of the joint-limit rows (their A is constant)."""
        self.lower[self.limit : self.guard] = b

    def set_guard(self, normals: np.ndarray, bounds: np.ndarray) -> None:
        """The guard rows: the first k rows n_iᵀμ ≥ b_i (k ≤ ``n_guard``), the others trivial."""
        k = bounds.size
        if k > self.n_guard:
            raise ValueError(f"{k} guard rows, room for {self.n_guard}")
        g = self.guard
        if k:
            self.C[g : g + k] = normals
            self.lower[g : g + k] = bounds
        if self._guards_set > k:  # clear the rows of an earlier step
            self.C[g + k : g + self._guards_set] = 0.0
            self.lower[g + k : g + self._guards_set] = -INF
        self._guards_set = k

    def clear_guard(self) -> None:
        """Every guard row trivial (no guard this step)."""
        g = self.guard
        self.C[g : g + self._guards_set] = 0.0
        self.lower[g : g + self._guards_set] = -INF
        self._guards_set = 0


def velocity_box(limit: VelocityLimit, *, n: int, urdf_limit: np.ndarray) -> np.ndarray | None:
    """The box |μ_i| ≤ r_i from the ``velocity_limit`` option (None: no box).

    Args:
        limit:
            ``"urdf"`` (``urdf_limit``), a scalar, a vector of size n, or None.
        n:
            Number of variables.
        urdf_limit:
            The robot's URDF velocity limits (size n, inf where unlimited).

    Returns:
        numpy.ndarray or None:
            r (size n), or None if there is no limit at all (all r_i = ∞).
    """
    if limit is None:
        return None
    if isinstance(limit, str):
        if limit != "urdf":
            raise ConfigurationError(f"velocity_limit must be 'urdf', a number, a vector or None, got {limit!r}")
        r = urdf_limit
    elif np.ndim(limit) == 0:
        r = np.broadcast_to(np.asarray(limit, dtype=float), (n,)).copy()
    else:
        r = np.asarray(limit, dtype=float)
    if r.shape != (n,):
        raise ConfigurationError(f"velocity_limit has shape {r.shape}, expected ({n},)")
    if np.any(np.isnan(r)) or np.any(r <= 0):
        raise ConfigurationError(f"velocity_limit must be > 0 (inf allowed), got {r}")
    return None if np.all(np.isinf(r)) else r


def check_rows(A: object, b: object, *, n: int) -> tuple[np.ndarray, np.ndarray]:
    """Validate user rows Aμ ≥ b: shapes (l, n) and (l,), finite; return float arrays."""
    A_ = np.atleast_2d(np.asarray(A, dtype=float))
    b_ = np.atleast_1d(np.asarray(b, dtype=float))
    if A_.ndim != 2 or A_.shape[1] != n or b_.shape != (A_.shape[0],):
        raise ConfigurationError(f"constraints (A, b) must have shapes (l, {n}) and (l,), got {A_.shape}, {b_.shape}")
    if not (np.all(np.isfinite(A_)) and np.all(np.isfinite(b_))):
        raise ConfigurationError("constraints (A, b) contain non-finite values")
    return A_, b_


def ball_radius(box: np.ndarray | None, static_rows: tuple[np.ndarray, np.ndarray] | None) -> float:
    """R of Assumption 1-5: the radius of the largest ball at 0 inside the box and static rows.

    A row aᵀμ ≥ b with b ≤ 0 keeps the ball of radius −b/‖a‖; b > 0 excludes μ = 0.
    """
    r = math.inf if box is None else float(box.min())
    if static_rows is not None:
        A, b = static_rows
        norms = np.linalg.norm(A, axis=1)
        if np.any(b > 0):
            raise ConfigurationError("constraints A μ ≥ b exclude μ = 0 (some b_i > 0): Assumption 1-5 fails")
        with np.errstate(divide="ignore"):
            r = min(r, float(np.min(np.where(norms > 0, -b / norms, np.inf))))
    return r


def box_excess(x: np.ndarray, box: np.ndarray | None) -> float:
    """max_i(|x_i| − r_i): > 0 outside the box, −∞ without a box, NaN if x has a NaN (once per step)."""
    if box is None:
        return -math.inf
    # on Python floats: n is a handful, and three NumPy calls cost ~7 µs against ~1 µs here
    xs = x.tolist()
    if not math.isfinite(sum(xs)):  # a NaN (or inf) in x: NumPy's max would propagate it
        return float((np.abs(x) - box).max())
    return max(map(float.__sub__, map(abs, xs), box.tolist()))


def is_feasible(slack: np.ndarray | Sequence[float], excess: float, *, tol: float) -> bool:
    """Primal feasibility of a returned point: Cx − l ≥ −tol and |x_i| ≤ r_i + tol.

    ``slack`` = Cx − l (an array or a list of floats), ``excess`` = :func:`box_excess`.
    Rejects NaN (e.g. β(D) or b(q) returned NaN, or a NaN x).
    """
    values = slack.tolist() if isinstance(slack, np.ndarray) else [float(s) for s in slack]
    return all(map(float(-tol).__le__, values)) and excess <= tol  # -tol <= s is False for a NaN s


@dataclass(frozen=True)
class KKTResiduals:
    """Worst violation of each KKT condition of a (x, z) pair (module docstring)."""

    stationarity: float
    primal: float
    dual: float
    complementarity: float

    def max(self) -> float:
        """The largest of the four residuals."""
        return max(self.stationarity, self.primal, self.dual, self.complementarity)


def kkt_residuals(
    x: np.ndarray, z: np.ndarray, g: np.ndarray, C: np.ndarray, lower: np.ndarray, box: np.ndarray | None
) -> KKTResiduals:
    """KKT residuals of x, z for the QP of the module docstring (rows with lower ≤ −INF/2 are free).

    * stationarity: ‖x + g + Cᵀz_C + z_box‖_∞;
    * primal: max(l − Cx, |x| − r, 0);
    * dual: max(z_C, 0) over the rows, and 0 for the box duals (either sign, one side active);
    * complementarity: max |z_C,i (Cx − l)_i| over bounded rows and
      |z_box,i|·min(r_i − x_i, r_i + x_i) over the box, plus the box sign (z_box,i > 0 needs
      the upper side, < 0 the lower side).
    """
    n_in = C.shape[0]
    zc = z[:n_in]
    zb = z[n_in:] if box is not None else np.zeros_like(x)
    stat = float(np.abs(x + g + C.T @ zc + zb).max())
    bounded = lower > -INF / 2
    slack = C @ x - lower
    primal = max(0.0, float(np.max(-slack[bounded], initial=0.0)))
    if box is not None:
        primal = max(primal, float(np.max(np.abs(x) - box, initial=0.0)))
    dual = float(np.max(zc, initial=0.0))
    dual = max(dual, float(np.max(np.abs(zc[~bounded]), initial=0.0)))  # a free row has no multiplier
    comp = float(np.max(np.abs(zc[bounded] * slack[bounded]), initial=0.0))
    if box is not None:
        up, lo = box - x, box + x
        comp = max(comp, float(np.max(np.where(zb > 0, zb * up, -zb * lo), initial=0.0)))
    return KKTResiduals(stat, primal, dual, comp)
