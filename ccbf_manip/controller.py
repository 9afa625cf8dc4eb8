r"""The CBF-QP (paper eq. 1) and CCBF-QP (paper eq. 2) joint-velocity filters.

.. math::

    u(q) = \arg\min_\mu \|\mu - u_d(q)\|^2 \quad\text{s.t.}\quad
    N^T\mu \ge \alpha(D),\quad T^T\mu \ge \beta(D)\ \text{(circulation)},\quad A\mu \ge b,

with N = ∇D/‖∇D‖ (pointing away from the obstacle region: D grows along N) and
T = ΩN. Solved with proxsuite's dense ProxQP (H = I, g = −u_d), warm-started from the
previous call. ``circulation=False`` drops the T row: the plain CBF-QP of eq. (1).

Assumptions of the paper that can be checked (Assumption 1) are checked at
construction: α(0) = 0 and α(D) < 0 for D > 0; β decreasing with β(0) > 0 and
β(0) < r, r being the radius of the largest ball centred at 0 inside the velocity box
(and static user rows); β(D(q_g)) < 0 when the goal is given. β is defined on R+:
when the robot starts in penetration (D < 0) the circulation row uses β(0).

Odd n (§IV-C): Ω has a kernel k, so ‖T‖ = √(1 − (kᵀN)²) ≤ 1 and T = 0 when N = ±k.
By default (``normalize_tangent=True``) the circulation row is Tᵀμ ≥ β(D)·‖T‖, i.e.
T̂ᵀμ ≥ β with T̂ = T/‖T‖: identical to the paper for even n (‖T‖ = 1), feasible for odd n
whenever T ≠ 0 (witness K·T̂, Theorem 1), and trivial (dropped, status
``"tangent_degenerate"``) when T vanishes. ``normalize_tangent=False`` is the paper's
literal row Tᵀμ ≥ β(D).

``filter`` never raises on numerical trouble; it returns a safe command and a status:

* ``"ok"`` — the QP solution, verified against every constraint;
* ``"tangent_degenerate"`` — T ≈ 0 (odd n); solved without the circulation row;
* ``"degenerate_gradient"`` — ∇D ≈ 0 (q outside the paper's set W): N is undefined;
  the command is u_d clipped into the box if D > 0, else zero;
* ``"fallback"`` — the solver failed, did not converge, or returned a point violating a
  constraint: the command is the minimum-norm one satisfying the barrier row alone,
  μ = max(α(D), 0)·N, scaled into the velocity box (zero when D ≥ 0). Also when a user
  callback (α, β, ``constraints``) raises or returns NaN mid-loop; zero velocity when D,
  ∇D or α(D) is unknown (distance evaluation failed, NaN from a custom term).

u, N and T are always finite; ``FilterInfo.D``/``alpha``/``beta`` are NaN only when they
could not be computed (status ``"fallback"``, the message says why).
"""

from __future__ import annotations

import math
import time
import warnings
from dataclasses import dataclass, field
from typing import Callable, Sequence

import numpy as np
import proxsuite

from .distance import DistanceField, Evaluation
from .omega import check_omega, default_omega
from .robot import as_finite_vector

__all__ = ["CCBFController", "FilterInfo", "LinearAlpha", "LinearBeta"]

_INF = 1e20
_SOLVED = proxsuite.proxqp.QPSolverOutput.PROXQP_SOLVED


@dataclass(frozen=True)
class LinearAlpha:
    """α(D) = −η D (paper Assumption 1-6; η = 0.5 in both of the paper's examples).

    ``recovery`` (default 0, the paper's α) is a minimum escape rate inside the obstacle:
    α(D) = max(−η D, recovery) for D < 0. With the linear α alone, a start in penetration
    with a nominal command pushing inwards only approaches D = 0 from below exponentially
    (Ḋ = η|D|·‖∇D‖); a positive ``recovery`` makes D cross 0 in finite time
    (≈ |D₀| / (recovery·‖∇D‖)). It does not change α on D ≥ 0.
    """

    eta: float = 0.5
    recovery: float = 0.0

    def __call__(self, D: float) -> float:
        if D < 0.0 and self.recovery > 0.0:
            return max(-self.eta * D, self.recovery)
        return -self.eta * D


@dataclass(frozen=True)
class LinearBeta:
    """β(D) = a − b D (paper Assumption 1-7; a, b > 0). Zero at D = a/b.

    The default (a = 0.5, b = 10: circulation only within D < 0.05, in the units of F)
    suits manipulators with self-collision on, whose D rarely exceeds ~0.1 m (panda: its
    link5–finger pairs stay within 0.14–0.17 m). A zero crossing beyond the largest D the
    goal can have breaks β(D(q_g)) < 0: the robot would circulate forever. The paper's
    examples use 0.6 − 2.25 D (arm, F in m²) and 0.9 − 6 D (drones).
    """

    a: float = 0.5
    b: float = 10.0

    def __call__(self, D: float) -> float:
        return self.a - self.b * D


@dataclass
class FilterInfo:
    """What :meth:`CCBFController.filter` did.

    Attributes
    ----------
    status:
        ``"ok"``, ``"tangent_degenerate"``, ``"degenerate_gradient"`` or ``"fallback"``.
    D, N, T:
        The distance, the unit normal and the tangent ΩN (zeros if undefined).
    alpha, beta:
        α(D), β(D).
    lambda_N, lambda_T:
        Dual variables of the barrier and circulation rows (≥ 0), as in the KKT
        conditions (paper eq. 10): u = u_d + N λ_N + T̂ λ_T + Aᵀλ_A.
    lambda_box:
        Box duals (positive: upper bound active, negative: lower bound active).
    active:
        ``{"barrier": bool, "circulation": bool, "box": bool, "user": bool}``.
    solve_time:
        Wall time of the QP solve (s); ``iterations``: solver iterations.
    message:
        Human-readable detail for non-``"ok"`` statuses.
    evaluation:
        The distance-field :class:`~ccbf_manip.distance.Evaluation`.
    """

    status: str
    D: float
    N: np.ndarray
    T: np.ndarray
    alpha: float
    beta: float
    lambda_N: float = 0.0
    lambda_T: float = 0.0
    lambda_box: np.ndarray | None = None
    active: dict[str, bool] = field(default_factory=dict)
    solve_time: float = 0.0
    iterations: int = 0
    message: str = ""
    evaluation: Evaluation | None = None

    @property
    def ok(self) -> bool:
        """True unless a fallback command was returned."""
        return self.status in ("ok", "tangent_degenerate")


class CCBFController:
    """CCBF-QP joint-velocity safety filter (paper eq. 2), or CBF-QP (eq. 1).

    Parameters
    ----------
    field:
        The distance field D(q).
    omega:
        Ω (nv × nv). ``None``: :func:`~ccbf_manip.omega.default_omega`. Validated by
        :func:`~ccbf_manip.omega.check_omega`.
    alpha, beta:
        Callables of D. Defaults: α(D) = −0.5 D, β(D) = 0.5 − 10 D (in the units of F).
    velocity_limit:
        ``"urdf"`` (default: the URDF's velocity limits), a scalar or a vector (|u_i| ≤ r_i),
        or ``None`` for no box.
    circulation:
        Include the circulation row (CCBF-QP); ``False`` gives the CBF-QP.
    constraints:
        Extra rows A μ ≥ b: a pair ``(A, b)`` or a callable ``q -> (A, b)``.
    goal:
        If given, checks β(D(q_g)) < 0 (Assumption 1-7).
    normalize_tangent:
        See the module docstring (odd n).
    gradient_tolerance:
        ‖∇D‖ below this means q ∉ W.
    feasibility_tolerance:
        A QP solution violating a constraint by more than this is rejected.
    """

    def __init__(
        self,
        field: DistanceField,
        *,
        omega: np.ndarray | None = None,
        alpha: Callable[[float], float] | None = None,
        beta: Callable[[float], float] | None = None,
        velocity_limit: float | Sequence[float] | np.ndarray | str | None = "urdf",
        circulation: bool = True,
        constraints=None,
        goal: np.ndarray | None = None,
        normalize_tangent: bool = True,
        gradient_tolerance: float = 1e-9,
        feasibility_tolerance: float = 1e-6,
        eps_abs: float = 1e-9,
    ) -> None:
        self.field = field
        self.robot = field.robot
        n = self.robot.nv
        self.n = n
        self.omega = default_omega(n) if omega is None else check_omega(omega, n)
        self.alpha = alpha if alpha is not None else LinearAlpha()
        self.beta = beta if beta is not None else LinearBeta()
        self.circulation = bool(circulation)
        self.normalize_tangent = bool(normalize_tangent)
        self.gradient_tolerance = float(gradient_tolerance)
        self.feasibility_tolerance = float(feasibility_tolerance)
        self.box = self._velocity_box(velocity_limit)
        self._user = constraints
        self._user_static = None if callable(constraints) or constraints is None else self._check_rows(*constraints)
        self.radius = self._ball_radius()
        self.check_assumptions(goal=goal)
        n_user = 0 if constraints is None else (self._user_static[0].shape[0] if self._user_static else None)
        if n_user is None:
            A, _ = self._check_rows(*constraints(self.robot.q0))
            n_user = A.shape[0]
        self._n_user = n_user
        self._eps_abs = eps_abs
        self._make_solver()

    # ------------------------------------------------------------------ set-up
    def _velocity_box(self, limit) -> np.ndarray | None:
        n = self.n
        if limit is None:
            return None
        if isinstance(limit, str):
            if limit != "urdf":
                raise ValueError(f"velocity_limit must be 'urdf', a number, a vector or None, got {limit!r}")
            r = self.robot.velocity_limit
        else:
            r = np.broadcast_to(np.asarray(limit, dtype=float), (n,)).copy() if np.ndim(limit) == 0 else np.asarray(limit, dtype=float)
        if r.shape != (n,):
            raise ValueError(f"velocity_limit has shape {r.shape}, expected ({n},)")
        if np.any(np.isnan(r)) or np.any(r <= 0):
            raise ValueError(f"velocity_limit must be > 0 (inf allowed), got {r}")
        return None if np.all(np.isinf(r)) else r

    def _check_rows(self, A, b) -> tuple[np.ndarray, np.ndarray]:
        A = np.atleast_2d(np.asarray(A, dtype=float))
        b = np.atleast_1d(np.asarray(b, dtype=float))
        if A.ndim != 2 or A.shape[1] != self.n or b.shape != (A.shape[0],):
            raise ValueError(f"constraints (A, b) must have shapes (l, {self.n}) and (l,), got {A.shape}, {b.shape}")
        if not (np.all(np.isfinite(A)) and np.all(np.isfinite(b))):
            raise ValueError("constraints (A, b) contain non-finite values")
        return A, b

    def _ball_radius(self) -> float:
        """r of Assumption 1-5: the largest ball at 0 inside the box (and static rows)."""
        r = math.inf if self.box is None else float(self.box.min())
        if self._user_static is not None:
            A, b = self._user_static
            norms = np.linalg.norm(A, axis=1)
            if np.any(b > 0):
                raise ValueError("constraints A μ ≥ b exclude μ = 0 (some b_i > 0): Assumption 1-5 fails")
            with np.errstate(divide="ignore"):
                r = min(r, float(np.min(np.where(norms > 0, -b / norms, np.inf))))
        return r

    def check_assumptions(self, *, goal: np.ndarray | None = None) -> None:
        """Check the paper's Assumption 1 items on α and β that can be checked.

        Raises
        ------
        ValueError
            Naming the failing assumption and the values involved.
        """
        a0 = float(self.alpha(0.0))
        if abs(a0) > 1e-12:
            raise ValueError(f"alpha(0) must be 0 (Assumption 1-6), got {a0}")
        for D in (1e-3, 0.1, 1.0, 10.0):
            if not self.alpha(D) < 0:
                raise ValueError(f"alpha(D) must be < 0 for D > 0 (Assumption 1-6), alpha({D}) = {self.alpha(D)}")
        for D in (-1e-3, -0.1):
            try:
                a = float(self.alpha(D))
            except Exception as exc:  # e.g. sqrt of a negative D
                a = f"an error ({type(exc).__name__}: {exc})"
            if not (isinstance(a, float) and a > 0):
                warnings.warn(
                    f"alpha({D}) = {a} is not > 0: from a start in penetration (D < 0) the filter "
                    "cannot drive D back up", stacklevel=3)
                break
        if not self.circulation:
            return
        b0 = float(self.beta(0.0))
        if not b0 > 0:
            raise ValueError(f"beta(0) must be > 0 (Assumption 1-7), got {b0}")
        if not b0 < self.radius:
            raise ValueError(
                f"beta(0) = {b0} must be < r = {self.radius} (Assumption 1-7: the radius of the velocity box); "
                "otherwise the circulation row can be infeasible"
            )
        grid = np.linspace(0.0, 10.0, 201)
        vals = np.array([self.beta(D) for D in grid])
        if not np.all(np.diff(vals) < 0):
            k = int(np.flatnonzero(~(np.diff(vals) < 0))[0])
            raise ValueError(
                f"beta must be decreasing (Assumption 1-7): beta({grid[k]:g}) = {vals[k]:.4g} but "
                f"beta({grid[k + 1]:g}) = {vals[k + 1]:.4g}"
            )
        if not vals[-1] < 0:
            raise ValueError(f"beta(D) must become negative for large D (Assumption 1-7), beta(10) = {vals[-1]}")
        if goal is not None:
            Dg = self.field(self.robot.check_configuration(goal, name="goal")).D
            bg = float(self.beta(Dg))
            if not bg < 0:
                raise ValueError(
                    f"beta(D(q_goal)) = {bg:.4g} must be < 0 (Assumption 1-7; D(q_goal) = {Dg:.4g}): "
                    "the robot could never stop at its goal"
                )

    def _make_solver(self) -> None:
        n_in = 2 + self._n_user
        self._qp = proxsuite.proxqp.dense.QP(self.n, 0, n_in, self.box is not None)
        s = self._qp.settings
        s.eps_abs = self._eps_abs
        s.eps_rel = 0.0
        s.verbose = False
        s.max_iter = 1000
        s.max_iter_in = 100  # worst case (infeasible QP) ~ 20 ms, not seconds (1500 x 1000 inner iterations)
        # No warm start. WARM_START_WITH_PREVIOUS_RESULT returned the previous solution in
        # 0 iterations ("solved") when only l changed and a row had been active (proxsuite
        # 0.8.0; seen: the point robot's CBF-QP kept returning u ≈ 0 from the previous run's
        # spurious equilibrium at every step of the next run, with the barrier row inactive).
        # These QPs are tiny (cold solve ≈ 50–65 µs here). The duality-gap test is needed
        # even from a cold start: without it the returned point satisfies the residual tests
        # but not complementarity to 1e-6 (tests/test_controller.py::test_kkt_conditions).
        s.initial_guess = proxsuite.proxqp.InitialGuess.NO_INITIAL_GUESS
        s.check_duality_gap = True
        s.eps_duality_gap_abs = self._eps_abs
        s.eps_duality_gap_rel = 0.0
        self._initialized = False
        self._C = np.zeros((n_in, self.n))
        self._l = np.full(n_in, -_INF)
        self._u = np.full(n_in, _INF)

    # ------------------------------------------------------------------ filter
    def filter(self, q: np.ndarray, u_nominal: np.ndarray) -> tuple[np.ndarray, FilterInfo]:
        """Filter a nominal joint velocity at configuration q.

        Returns
        -------
        (u, info):
            The safe joint velocity (size nv) and a :class:`FilterInfo`.

        Raises
        ------
        ValueError
            Only for bad arguments (wrong size, NaN or inf in ``q`` or ``u_nominal``).
        """
        q = self.robot.check_configuration(q)
        ud = as_finite_vector(u_nominal, self.n, name="u_nominal")
        try:
            ev = self.field.evaluate(q, full_jacobian=False)
        except Exception as exc:  # Coal/Pinocchio trouble: stop
            zero = np.zeros(self.n)
            return zero, FilterInfo("fallback", math.nan, zero, zero, math.nan, math.nan, message=f"distance evaluation failed: {exc}")
        try:
            return self._solve(q, ud, ev)
        except Exception as exc:  # a user callback (alpha, beta, constraints) failed mid-loop
            return self._guarded_fallback(ev, exc)

    def _solve(self, q: np.ndarray, ud: np.ndarray, ev: Evaluation) -> tuple[np.ndarray, FilterInfo]:
        D = ev.D
        alpha = float(self.alpha(D))
        # β is defined on R+ (Assumption 1-7); in penetration it is evaluated at 0, where
        # β(0) < r keeps the circulation row compatible with the velocity box.
        beta = float(self.beta(max(D, 0.0))) if self.circulation else -math.inf
        grad = ev.gradient
        gnorm = math.sqrt(float(grad @ grad))
        if not (math.isfinite(D) and math.isfinite(gnorm) and math.isfinite(alpha)):
            zero = np.zeros(self.n)
            return zero, FilterInfo("fallback", D, zero, zero, alpha, beta, message="non-finite D or gradient", evaluation=ev)
        if gnorm < self.gradient_tolerance:
            zero = np.zeros(self.n)
            u = self._clip(ud) if D > 0 else zero
            return u, FilterInfo("degenerate_gradient", D, zero, zero, alpha, beta, evaluation=ev,
                                 message=f"|grad D| = {gnorm:.3g} < {self.gradient_tolerance:g}: q is outside W")
        N = grad / gnorm
        T = self.omega @ N
        tnorm = math.sqrt(float(T @ T))
        status, message = "ok", ""
        use_T = self.circulation
        if use_T and tnorm < 1e-9:
            use_T, status, message = False, "tangent_degenerate", f"|T| = {tnorm:.2g}: N is in the kernel of Omega"
        C, l = self._C, self._l
        C[0] = N
        l[0] = alpha
        if use_T:
            C[1] = T / tnorm if self.normalize_tangent else T
            l[1] = beta
        else:
            C[1] = 0.0
            l[1] = -_INF
        if self._n_user:
            A, b = self._user_static if self._user_static is not None else self._check_rows(*self._user(q))
            C[2:] = A
            l[2:] = b
        t0 = time.perf_counter()
        x, z, iters, solved = self._run_qp(ud, C, l)
        dt = time.perf_counter() - t0
        info = FilterInfo(status, D, N, T, alpha, beta, solve_time=dt, iterations=iters, message=message, evaluation=ev)
        slack = C @ x - l if solved else None
        if not solved or not self._feasible(x, slack):
            info.status = "fallback"
            info.message = ("solver did not converge" if not solved else "solver returned an infeasible point") + (
                "; returned max(alpha(D), 0)·N scaled into the box"
            )
            self._initialized = False  # cold start next time
            return self._fallback(N, alpha), info
        info.lambda_N = max(-float(z[0]), 0.0)
        info.lambda_T = max(-float(z[1]), 0.0) if use_T else 0.0
        tol = 1e-7
        active = slack < tol
        info.active = {"barrier": bool(active[0]), "circulation": bool(use_T and active[1]),
                       "box": False, "user": bool(self._n_user and active[2:].any())}
        if self.box is not None:
            info.lambda_box = z[C.shape[0]:]
            info.active["box"] = bool((np.abs(x) - self.box).max() > -tol)
        return x, info

    def _run_qp(self, ud, C, l):
        qp = self._qp
        g = -ud
        try:
            if not self._initialized:
                H = np.eye(self.n)
                if self.box is not None:
                    qp.init(H, g, None, None, C, l, self._u, -self.box, self.box)
                else:
                    qp.init(H, g, None, None, C, l, self._u)
                self._initialized = True
            else:
                qp.update(g=g, C=C, l=l, update_preconditioner=False)
            qp.solve()
        except Exception:
            return None, None, 0, False
        res = qp.results
        x = res.x.copy()
        solved = res.info.status == _SOLVED and math.isfinite(float(x.sum()))
        return x, res.z.copy(), int(res.info.iter), bool(solved)

    def _feasible(self, x: np.ndarray, slack: np.ndarray) -> bool:
        tol = self.feasibility_tolerance
        if not slack.min() >= -tol:  # also rejects NaN (e.g. beta(D) or b(q) returned NaN)
            return False
        return self.box is None or bool((np.abs(x) - self.box).max() <= tol)

    def _clip(self, u: np.ndarray) -> np.ndarray:
        return u if self.box is None else np.clip(u, -self.box, self.box)

    def _fallback(self, N: np.ndarray, alpha: float) -> np.ndarray:
        """Minimum-norm μ with Nᵀμ ≥ α(D): max(α, 0)·N, scaled uniformly into the box."""
        u = max(alpha, 0.0) * N
        if self.box is not None:
            with np.errstate(divide="ignore", invalid="ignore"):
                ratio = np.where(np.abs(u) > 0, self.box / np.abs(u), np.inf)
            u = u * min(1.0, float(ratio.min()))
        return u

    def _guarded_fallback(self, ev: Evaluation, exc: Exception) -> tuple[np.ndarray, FilterInfo]:
        """Safe command when ``_solve`` raised: the barrier-row fallback if N and α(D) can
        be computed, else zero velocity (hardening, issue 5: ``filter`` never raises)."""
        zero = np.zeros(self.n)
        u, N, D, alpha = zero, zero, float(ev.D), math.nan
        try:
            alpha = float(self.alpha(D))
            gnorm = float(np.linalg.norm(ev.gradient))
            if math.isfinite(D) and math.isfinite(alpha) and math.isfinite(gnorm) and gnorm >= self.gradient_tolerance:
                N = ev.gradient / gnorm
                u = self._fallback(N, alpha)
        except Exception:
            u, N = zero, zero
        self._initialized = False  # cold start next time
        return u, FilterInfo("fallback", D, N, zero, alpha, math.nan, evaluation=ev,
                             message=f"filter failed ({type(exc).__name__}: {exc}); "
                             + ("returned max(alpha(D), 0)·N scaled into the box" if N is not zero else "returned zero velocity"))

    def feasibility_witness(self, q: np.ndarray, *, K: float | None = None) -> np.ndarray:
        """μ_f = K·T(q) of Theorem 1 (β(0) < K < r); strictly feasible for q ∈ W."""
        ev = self.field.evaluate(self.robot.check_configuration(q), full_jacobian=False)
        N = ev.gradient / np.linalg.norm(ev.gradient)
        T = self.omega @ N
        if self.normalize_tangent:
            T = T / np.linalg.norm(T)
        if K is None:
            b0 = float(self.beta(0.0))
            K = 0.5 * (b0 + self.radius) if math.isfinite(self.radius) else b0 + 1.0
        return K * T

    __call__ = filter
