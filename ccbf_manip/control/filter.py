"""The CBF-QP (paper eq. 1) and CCBF-QP (paper eq. 2) joint-velocity filters.

::

    u(q) = argmin_μ ‖μ − u_d(q)‖²   s.t.   Nᵀμ ≥ α(D),   Tᵀμ ≥ β(D) (circulation),   Aμ ≥ b,

with N = ∇D/‖∇D‖ (pointing away from the obstacle region: D grows along N) and T = ΩN, Ω picked by a
circulation policy (:mod:`ccbf_manip.control.policies`; a fixed Ω by default). The QP
(:mod:`ccbf_manip.control.qp`) is solved by a backend (:mod:`ccbf_manip.control.backends`; daqp by default,
proxsuite's dense ProxQP the other). ``circulation=False`` drops the T row: the plain CBF-QP of eq. (1).

Assumptions of the paper that can be checked (Assumption 1) are checked at construction
(:mod:`ccbf_manip.control.gains`): α(0) = 0 and α(D) < 0 for D > 0; β decreasing with β(0) > 0 and β(0) < r, r
being the radius of the largest ball centred at 0 inside the velocity box (and static user rows); β(D(q_g)) <
0 when the goal is given. β is defined on R+: when the robot starts in penetration (D < 0) the circulation row
uses β(0).

Odd n (§IV-C): Ω has a kernel k, so T vanishes when N = ±k. By default
(``normalize_tangent=True``) the circulation row is T̂ᵀμ ≥ β(D) with T̂ = T/‖T‖ (identical to
the paper for even n, feasible for odd n whenever T ≠ 0) and is dropped, status
``"tangent_degenerate"``, when T vanishes; ``normalize_tangent=False`` is the paper's literal
row Tᵀμ ≥ β(D).

Barrier rate (``barrier_rate``): the default ``"gradient"`` bounds Ḋ itself where ‖∇D‖ < g_ref =
:data:`GRADIENT_REFERENCE` (b_N = α(D)·g_ref/‖∇D‖ while α(D) < 0), so a pair the joints barely move does not
stall every motion; ``"normalized"`` is the paper's row Nᵀμ ≥ α(D) (the paper scenarios use it). Moving
obstacles (the paper treats static ones only): the barrier row becomes Nᵀμ ≥ α(D) − (∂D/∂t)/‖∇D‖ and the
circulation row is unchanged; ``obstacle_velocity=False`` drops ∂D/∂t (the paper's quasi-static filter). Near
contact the nominal is slowed (:mod:`~ccbf_manip.control.speed`) and, while D < 0, guard rows hold the
smallest terms (:mod:`~ccbf_manip.control.guard`). Derivations, what still holds and the measurements:
``docs/filter.md``.

``filter`` never raises on numerical trouble; it returns a safe command and a
:class:`~ccbf_manip.control.info.Status` (each one described there). The two commands that are not a verified
QP solution: ``"overwhelmed"`` (moving obstacles, no μ in the box satisfies the barrier row) returns μ = r ⊙
sign(∇D), the maximiser of Ḋ = ∇Dᵀμ + ∂D/∂t over the box (user rows are not enforced then: D comes first);
``"fallback"`` (the solver failed, did not converge or returned a point violating a constraint; or a user
callback raised or returned NaN) returns the minimum-norm command satisfying the barrier row alone, μ =
max(b_N, 0)·N scaled into the box, or zero velocity when D, ∇D or α(D) is unknown. In a static scene an
infeasible barrier row (deep penetration with a steep α) is a ``"fallback"``.

u, N and T are always finite; ``FilterInfo.D``/``alpha``/``beta`` are NaN only when they could not be computed
(status ``"fallback"``, the message says why).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable

import numpy as np

from ..configuration import as_finite_vector
from ..exceptions import ConfigurationError
from ..field import DistanceField, Evaluation
from ..omega import default_omega
from .arith import NumpyArith, choose_arith
from .backends import make_solver
from .gains import Gain, LinearAlpha, LinearBeta, check_alpha, check_beta, check_beta_at_goal, default_alpha
from .goal_fit import GoalWarning, fit_to_goal
from .guard import GUARD_ROWS, SWITCH_ROWS, GuardMemory, barrier_bound, guard_rows
from .info import FilterInfo, Status
from .limit_rows import LimitRows, release_limits_at_goal
from .policies import AutoCirculation, CirculationPolicy, FixedOmega
from .qp import (
    CIRCULATION,
    USER,
    QPRows,
    QPSolver,
    VelocityLimit,
    ball_radius,
    box_excess,
    check_rows,
    is_feasible,
    velocity_box,
)
from .speed import ApproachSpeed

__all__ = ["GRADIENT_REFERENCE", "CCBFController", "GoalWarning"]


_ACTIVE_TOL = 1e-7  # a row with slack below this is reported active
_TANGENT_TOL = 1e-9  # ‖T‖ below this: N is in the kernel of Ω (odd n)
_FALLBACK_MESSAGE = "; returned max(alpha(D), 0)·N scaled into the box"
_BARRIER_RATES = ("gradient", "normalized")
#: g_ref of barrier_rate="gradient" (m/rad): below it the barrier row bounds Ḋ ≥ g_ref·α(D).
#: 1.0 reached as much of the dev corpus but dropped the fixed-Ω CCBF-QP on the panda `single`
#: escape suite from 85 % to 77.5 % (seed 1, 40 scenes); 0.3 and 0.1 kept 85 %; 0.1 lost
#: corpus reach (moveit_panda 100 → 80 %, erd_ur5_gripper obstacle 80 → 40 %), 0.3 did not.
GRADIENT_REFERENCE = 0.3

Rows = tuple[np.ndarray, np.ndarray]
Constraints = Rows | tuple[object, object] | Callable[[np.ndarray], tuple[object, object]] | None
OmegaOption = np.ndarray | CirculationPolicy | str | None


class CCBFController:
    """CCBF-QP joint-velocity safety filter (paper eq. 2), or CBF-QP (eq. 1).

    Args:
        field:
            The distance field D(q).
        omega:
            Ω (nv × nv) or a :class:`~ccbf_manip.control.policies.CirculationPolicy`.
            ``None``: :func:`~ccbf_manip.omega.default_omega`. A matrix is validated by
            :func:`~ccbf_manip.omega.check_omega` and used at every step (``FixedOmega``).
            ``"auto"``: :class:`~ccbf_manip.control.policies.AutoCirculation` (Ω chosen per step
            among valid candidates, starting from the default Ω; its stall test uses ``goal``,
            and with a goal its look-ahead models u_d as −(q ⊖ q_g) capped at 1 rad/s, the demos'
            nominal; for another nominal pass ``AutoCirculation(n, goal=..., nominal=u_d)``).
        alpha, beta:
            Callables of D. Defaults (in the units of F) fitted to the goal: α(D) = −η D, η ≥ 0.5
            (:func:`~.gains.default_alpha`), β(D) = 0.5 − 10 D or narrower (:func:`~.gains.default_beta`).
        velocity_limit:
            ``"urdf"`` (default: the URDF's velocity limits), a scalar or a vector (|u_i| ≤ r_i),
            or ``None`` for no box.
        circulation:
            Include the circulation row (CCBF-QP); ``False`` gives the CBF-QP.
        constraints:
            Extra rows A μ ≥ b: a pair ``(A, b)`` or a callable ``q -> (A, b)``.
        goal:
            If given, checks β(D(q_g)) < 0 (Assumption 1-7). With the default β, a goal clear of
            every term but inside the margin (D(q_g) ≤ 0) lowers the field's smoothing h (the
            margin follows, clearance kept) until D(q_g) > 0; ``smoothing_fit`` says so.
        normalize_tangent:
            See the module docstring (odd n).
        gradient_tolerance:
            ‖∇D‖ below this means q ∉ W.
        feasibility_tolerance:
            A QP solution violating a constraint by more than this is rejected.
        eps_abs:
            Absolute tolerance of the default QP backend.
        solver:
            QP backend: a name in :data:`~ccbf_manip.control.backends.BACKENDS` or a
            :class:`~ccbf_manip.control.qp.QPSolver` instance; ``None``: daqp (:data:`~ccbf_manip.control.backends.DEFAULT_BACKEND`).
        obstacle_velocity:
            Use ∂D/∂t (moving obstacles) in the barrier row (module docstring). ``False`` is the
            quasi-static filter; with every obstacle at rest both give identical commands.
        barrier_rate:
            ``"gradient"`` (default): the barrier row bounds Ḋ by g_ref·α(D) where ‖∇D‖ < g_ref
            (:data:`GRADIENT_REFERENCE`);
            ``"normalized"``: the paper's Nᵀμ ≥ α(D) (module docstring).
        guard:
            While D < 0, add a barrier row on each of the smallest terms
            (:mod:`~ccbf_manip.control.guard`); ``False``: the paper's QP.
        approach_speed:
            Scale the nominal near contact so that its largest joint speed is at most
            floor + slope·max(D, 0) (:mod:`~ccbf_manip.control.speed`, reported as
            ``FilterInfo.nominal_scale``); ``None``: the paper's QP.
        goal_limits:
            ``"rows"`` (default): a goal with D(q_g) ≤ 0 within the margin of a joint limit moves
            that joint's limits from D to QP rows (:mod:`~ccbf_manip.control.limit_rows`, named by
            ``limit_rows``); ``"terms"``: they stay in D. Joints the field released are rows either way.
    """

    def __init__(
        self,
        field: DistanceField,
        *,
        omega: OmegaOption = None,
        alpha: Gain | None = None,
        beta: Gain | None = None,
        velocity_limit: VelocityLimit = "urdf",
        circulation: bool = True,
        constraints: Constraints = None,
        goal: np.ndarray | None = None,
        normalize_tangent: bool = True,
        gradient_tolerance: float = 1e-9,
        feasibility_tolerance: float = 1e-6,
        eps_abs: float = 1e-9,
        solver: str | QPSolver | None = None,
        obstacle_velocity: bool = True,
        barrier_rate: str = "gradient",
        guard: bool = True,
        approach_speed: ApproachSpeed | None = ApproachSpeed(),  # noqa: B008 (frozen, immutable)
        goal_limits: str = "rows",
    ) -> None:
        if barrier_rate not in _BARRIER_RATES:
            raise ConfigurationError(f"barrier_rate must be one of {_BARRIER_RATES}, got {barrier_rate!r}")
        if goal_limits not in ("rows", "terms"):
            raise ConfigurationError(f"goal_limits must be 'rows' or 'terms', got {goal_limits!r}")
        self.barrier_rate = barrier_rate
        self.field = field
        self.robot = field.robot
        n = self.robot.nv
        self.n = n
        self.policy = self._as_policy(omega, goal=goal)
        self.alpha: Gain = alpha if alpha is not None else LinearAlpha()
        # the default β is fitted to the velocity box and the goal once r is known (gains.default_beta)
        self.beta: Gain = beta if beta is not None else LinearBeta()
        self._default_beta = beta is None
        #: (h before, h after) when a goal inside the margin lowered the field's smoothing, else None
        self.smoothing_fit: tuple[float, float] | None = None
        self.circulation = bool(circulation)
        self.normalize_tangent = bool(normalize_tangent)
        self.gradient_tolerance = float(gradient_tolerance)
        self.feasibility_tolerance = float(feasibility_tolerance)
        self.obstacle_velocity = bool(obstacle_velocity)
        self.box = velocity_box(velocity_limit, n=n, urdf_limit=self.robot.velocity_limit)
        self._user = constraints
        self._user_static: Rows | None = None
        if constraints is not None and not callable(constraints):
            self._user_static = check_rows(*constraints, n=n)
        self.radius = ball_radius(self.box, self._user_static)
        if goal is not None and goal_limits == "rows":  # a goal on a joint limit: that limit as rows
            release_limits_at_goal(self.field, self.robot.check_configuration(goal, name="goal"))
        if self._default_beta:
            self.beta, reachable, self.smoothing_fit = fit_to_goal(self.field, self.robot, goal, radius=self.radius)
            if not reachable:  # no β can pass β(D(q_g)) < 0: fit_to_goal warned (GoalWarning)
                goal = None
        if alpha is None and goal is not None:  # a goal near a surface: a faster barrier (gains.default_alpha)
            self.alpha = default_alpha(D_goal=float(self.field(self.robot.check_configuration(goal)).D))
        self.check_assumptions(goal=goal, _stacklevel=3)
        self.guard = bool(guard)
        if approach_speed is not None and not isinstance(approach_speed, ApproachSpeed):
            raise ConfigurationError(f"approach_speed must be an ApproachSpeed or None, got {approach_speed!r}")
        self.approach_speed = approach_speed
        self._guard_memory = GuardMemory()
        self._eps_abs = eps_abs
        self.solver = make_solver(solver, eps_abs=eps_abs)
        self._set_up_rows()
        self._g = np.zeros(n)  # g = −u_d, written in place every step (backends copy it)
        #: N, T, T̂ and the slack of a step (control/arith.py: compiled when available)
        self._arith: NumpyArith = choose_arith()
        self._last_omega: np.ndarray | None = self.policy.matrix if isinstance(self.policy, FixedOmega) else None
        bind = getattr(self.policy, "bind", None)
        if callable(bind):  # e.g. AutoCirculation's look-ahead copies the field, gains and box
            bind(self)

    # ------------------------------------------------------------------ set-up
    def rollout_copy(self) -> CCBFController:
        """A private controller for look-ahead rollouts.

        It has this one's field, α, β, box and user rows, circulation on, and its own QP backend
        (the default, cold-started per rollout).
        """
        return CCBFController(
            self.field,
            alpha=self.alpha,
            beta=self.beta,
            velocity_limit=self.box,
            circulation=True,
            constraints=self._user,
            normalize_tangent=self.normalize_tangent,
            gradient_tolerance=self.gradient_tolerance,
            feasibility_tolerance=self.feasibility_tolerance,
            obstacle_velocity=self.obstacle_velocity,
            barrier_rate=self.barrier_rate,
            guard=self.guard,
            approach_speed=self.approach_speed,
        )

    def _as_policy(self, omega: OmegaOption, *, goal: np.ndarray | None = None) -> CirculationPolicy:
        if isinstance(omega, str):
            if omega != "auto":
                raise ConfigurationError(f"omega must be a matrix, a CirculationPolicy, None or 'auto', got {omega!r}")
            goal_q = None if goal is None else self.robot.check_configuration(goal, name="goal")
            nominal = None if goal_q is None else _demo_nominal(goal_q, self.robot)
            return AutoCirculation(self.n, goal=goal_q, model=self.robot.model, nominal=nominal)
        if omega is None:
            return FixedOmega(default_omega(self.n), n=self.n)
        if isinstance(omega, FixedOmega):
            if omega.matrix.shape != (self.n, self.n):
                raise ConfigurationError(f"omega has shape {omega.matrix.shape}, expected ({self.n}, {self.n})")
            return omega
        if isinstance(omega, CirculationPolicy):
            return omega
        return FixedOmega(omega, n=self.n)

    def _set_up_rows(self) -> None:
        """The QP's rows (user, limit rows of the field's released joints, guard) and the backend."""
        free = self.field.released_joint_limits
        lim = self._limit_rows = LimitRows(self.robot.model, free, self.field.limits.gains, self.box) if free else None
        guard = GUARD_ROWS + SWITCH_ROWS if self.guard else 0
        self._rows = QPRows(self.n, self._count_user_rows(), guard, lim.n_rows if lim is not None else 0)
        if lim is not None:  # constant rows: only their bounds change per step
            self._rows.set_limits(lim.A)
        self.solver.setup(self.n, self._rows.n_in, self.box)

    @property
    def limit_rows(self) -> tuple[str, ...]:
        """Joints whose limits are QP rows instead of terms of D (``goal_limits``), sorted."""
        return tuple(sorted(self._limit_rows.joints)) if self._limit_rows is not None else ()

    def _count_user_rows(self) -> int:
        if self._user is None:
            return 0
        if self._user_static is not None:
            return int(self._user_static[0].shape[0])
        assert callable(self._user)
        A, _ = check_rows(*self._user(self.robot.q0), n=self.n)
        return int(A.shape[0])

    @property
    def omega(self) -> np.ndarray | None:
        """Ω: the fixed matrix, or (other policies) the one of the last step (None before)."""
        return self._last_omega

    @omega.setter
    def omega(self, value: np.ndarray) -> None:
        self.policy = FixedOmega(value, n=self.n)
        self._last_omega = self.policy.matrix

    @property
    def _n_user(self) -> int:
        return self._rows.n_user

    def check_assumptions(self, *, goal: np.ndarray | None = None, _stacklevel: int = 2) -> None:
        """Check the paper's Assumption 1 items on α and β that can be checked.

        Raises:
            ConfigurationError:
                (a ``ValueError``) naming the failing assumption and the values involved.
        """
        check_alpha(self.alpha, stacklevel=_stacklevel + 1)
        if not self.circulation:
            return
        check_beta(self.beta, radius=self.radius)
        if goal is not None:
            ev = self.field(self.robot.check_configuration(goal, name="goal"))
            check_beta_at_goal(self.beta, ev.D, closest=ev.closest)

    def reset(self) -> None:
        """Start a new run: cold-start the QP backend, reset the circulation policy, forget the guard rows."""
        self.solver.reset()
        self._guard_memory.clear()
        self.policy.reset()

    # ------------------------------------------------------------------ filter
    def filter(self, q: np.ndarray, u_nominal: np.ndarray) -> tuple[np.ndarray, FilterInfo]:
        """Filter a nominal joint velocity at configuration q.

        Returns:
            (u, info):
                The safe joint velocity (size nv) and a :class:`FilterInfo`.

        Raises:
            ValueError:
                Only for bad arguments (wrong size, NaN or inf in ``q`` or ``u_nominal``).
        """
        q = self.robot.check_configuration(q)
        ud = as_finite_vector(u_nominal, self.n, name="u_nominal")
        try:  # q checked above: the field does not check it again
            ev = self.field.evaluate(q, full_jacobian=False, checked=True)
        except Exception as exc:  # Coal/Pinocchio trouble: stop
            zero = np.zeros(self.n)
            msg = f"distance evaluation failed: {exc}"
            return zero, FilterInfo(Status.FALLBACK, math.nan, zero, zero, math.nan, math.nan, message=msg)
        overlaps = self.field.constant_overlaps
        if overlaps:  # no command can clear them: stop, and say so
            zero = np.zeros(self.n)
            msg = "obstacle overlapping a pair no joint motion can clear: " + ", ".join(
                f"{e.label} ({e.distance:+.3f} m)" for e in overlaps[:4]
            )
            return zero, FilterInfo(Status.CONSTANT_OVERLAP, ev.D, zero, zero, math.nan, math.nan,
                                    message=msg, evaluation=ev)  # fmt: skip
        if (self._limit_rows.joints if self._limit_rows else frozenset()) != self.field.released_joint_limits:
            self._set_up_rows()  # the field released more joints (another controller's goal)
        lim = self._limit_rows
        try:
            u, info = self._solve(q, ud, ev)
        except Exception as exc:  # a user callback (alpha, beta, constraints, policy) failed mid-loop
            u, info = self._guarded_fallback(ev, exc)
        return (u, info) if lim is None else (lim.clip(u, q, self.alpha), info)

    __call__ = filter

    def _solve(self, q: np.ndarray, ud: np.ndarray, ev: Evaluation) -> tuple[np.ndarray, FilterInfo]:
        D = ev.D
        scale = 1.0
        if self.approach_speed is not None and math.isfinite(D):  # near contact (control/speed.py)
            scale = self.approach_speed.scale(ud, D)
            if scale < 1.0:
                ud = ud * scale
        alpha = float(self.alpha(D))
        # β is defined on R+ (Assumption 1-7); in penetration it is evaluated at 0, where
        # β(0) < r keeps the circulation row compatible with the velocity box.
        beta = float(self.beta(max(D, 0.0))) if self.circulation else -math.inf
        grad = ev.gradient
        gnorm = math.hypot(*grad.tolist())  # ‖∇D‖ on Python floats: ~1 µs against ~3 µs for sqrt(grad @ grad)
        dD_dt = float(ev.dD_dt) if self.obstacle_velocity else 0.0
        if not (math.isfinite(D) and math.isfinite(gnorm) and math.isfinite(alpha) and math.isfinite(dD_dt)):
            zero = np.zeros(self.n)
            msg = "non-finite D or gradient"
            return zero, FilterInfo(Status.FALLBACK, D, zero, zero, alpha, beta, message=msg, evaluation=ev)
        if gnorm < self.gradient_tolerance:
            zero = np.zeros(self.n)
            u = self._clip(ud) if D > 0 else zero
            msg = f"|grad D| = {gnorm:.3g} < {self.gradient_tolerance:g}: q is outside W"
            info = FilterInfo(Status.DEGENERATE_GRADIENT, D, zero, zero, alpha, beta, evaluation=ev, message=msg,
                              nominal_scale=scale)  # fmt: skip
            return u, info
        omega = self.policy.omega(q, ev, ud, beta=beta)
        self._last_omega = omega
        N, T, T_hat, tnorm = self._arith.unit_rows(grad, gnorm, omega)  # N = ∇D/‖∇D‖, T = ΩN, T̂ = T/‖T‖
        status, message = Status.OK, ""
        use_T = self.circulation
        if use_T and tnorm < _TANGENT_TOL:
            use_T, status, message = False, Status.TANGENT_DEGENERATE, f"|T| = {tnorm:.2g}: N is in the kernel of Omega"
        # barrier bound b_N (module docstring): α(D), or α(D)·g_ref/‖∇D‖ outside the obstacle
        # region where ‖∇D‖ < g_ref (barrier_rate="gradient"); minus (∂D/∂t)/‖∇D‖ for moving obstacles
        bound = barrier_bound(alpha, gnorm, dD_dt, rate=self.barrier_rate, reference=GRADIENT_REFERENCE)
        if dD_dt != 0.0 and self._overwhelmed(N, bound):
            return self._max_ascent(grad, dD_dt, D, N, T, alpha, beta, bound, ev)
        rows = self._rows
        rows.set_barrier(N, bound)
        rows.set_circulation((T_hat if self.normalize_tangent else T) if use_T else None, beta)
        if rows.n_user:
            A, b = self._user_static if self._user_static is not None else self._user_rows(q)
            rows.set_user(A, b)
        if self._limit_rows is not None:
            rows.set_limit_bounds(self._limit_rows.bounds(q, self.alpha))
        # D < 0: a barrier on each of the smallest terms too (control/guard.py)
        memory = self._guard_memory
        normals, bounds, guarded = guard_rows(ev, self.alpha, count=GUARD_ROWS if rows.n_guard else 0,
                                              tolerance=self.gradient_tolerance, rate=self.barrier_rate,
                                              reference=GRADIENT_REFERENCE, obstacle_velocity=self.obstacle_velocity,
                                              previous=memory.near(q) if memory.normals else None,
                                              switch_rows=rows.n_guard - GUARD_ROWS)  # fmt: skip
        if guarded or memory.normals:
            memory.store(q, normals, guarded)
        rows.set_guard(normals, bounds)
        C, lower = rows.C, rows.lower
        t0 = time.perf_counter()
        x, z, iters, solved = self._run_qp(ud, C, lower)
        # checked here only where a row may be dropped below (moving obstacles, guard rows)
        ok = not (dD_dt != 0.0 or guarded) or self._verified(x, z, solved, C, lower)
        if not ok and use_T and (dD_dt != 0.0 or (x is not None and math.isfinite(beta))):
            # a moving obstacle shifted the barrier row beyond Theorem 1's witness, or a guard row
            # conflicts with the circulation row: keep the barrier (and the guards)
            use_T, status = False, Status.CIRCULATION_DROPPED
            message = "the barrier and circulation rows are not feasible together in the box; circulation dropped"
            rows.set_circulation(None, beta)
            self.solver.reset()
            x, z, iters, solved = self._run_qp(ud, C, lower)
            ok = not guarded or self._verified(x, z, solved, C, lower)
        if not ok and guarded and x is not None:
            guarded, normals = [], normals[:0]
            message = (message + "; " if message else "") + "guard rows infeasible with the barrier; dropped"
            rows.clear_guard()
            self.solver.reset()
            x, z, iters, solved = self._run_qp(ud, C, lower)
        dt = time.perf_counter() - t0
        # the checks on Python floats: the rows and the box are a handful of numbers (docs/performance.md)
        slack = self._arith.slack(C, x, lower) if solved and x is not None else None
        excess = box_excess(x, self.box) if slack is not None and x is not None else math.nan
        if x is None or z is None or slack is None or not is_feasible(slack, excess, tol=self.feasibility_tolerance):
            message = (
                "solver did not converge" if not solved else "solver returned an infeasible point"
            ) + _FALLBACK_MESSAGE
            self.solver.reset()  # cold start next time
            info = FilterInfo(Status.FALLBACK, D, N, T, alpha, beta, solve_time=dt, iterations=iters,
                              message=message, evaluation=ev, policy=self.policy.state, bound=bound)  # fmt: skip
            return self._fallback(N, bound), info
        if D < 0.0 and status is Status.OK and ev.values.min() < 0.0:
            # a term is violated (a pair penetrates, a joint is past a limit), not only the margin δ
            status = Status.IN_COLLISION
            message = f"D = {D:.4g} < 0 and {ev.closest} = {ev.values.min():.4g} < 0: in collision, recovering"
        flags = {
            "barrier": slack[0] < _ACTIVE_TOL,
            "circulation": bool(use_T and slack[CIRCULATION] < _ACTIVE_TOL),
            "box": excess > -_ACTIVE_TOL,
            "user": bool(rows.n_user and min(slack[USER : rows.limit]) < _ACTIVE_TOL),
            "limits": bool(rows.n_limit and min(slack[rows.limit : rows.guard]) < _ACTIVE_TOL),
            "guard": bool(guarded and min(slack[rows.guard : rows.guard + len(guarded)]) < _ACTIVE_TOL),
        }
        z_rows = z[:2].tolist()
        info = FilterInfo(
            status, D, N, T, alpha, beta,
            lambda_N=max(-z_rows[0], 0.0),
            lambda_T=max(-z_rows[CIRCULATION], 0.0) if use_T else 0.0,
            lambda_box=z[C.shape[0]:] if self.box is not None else None,
            guarded=tuple(guarded),
            lambda_guard=np.maximum(-z[rows.guard : rows.guard + len(guarded)], 0.0) if guarded else None,
            guard_normals=normals if guarded else None,
            active=flags, solve_time=dt, iterations=iters, message=message, evaluation=ev,
            policy=self.policy.state, bound=bound, nominal_scale=scale,
        )  # fmt: skip
        return x, info

    def _verified(
        self, x: np.ndarray | None, z: np.ndarray | None, solved: bool, C: np.ndarray, lower: np.ndarray
    ) -> bool:
        """Whether a backend result is a solution satisfying every row and the box."""
        if not solved or x is None or z is None:
            return False
        return is_feasible(self._arith.slack(C, x, lower), box_excess(x, self.box), tol=self.feasibility_tolerance)

    def _overwhelmed(self, N: np.ndarray, bound: float) -> bool:
        """No μ in the box satisfies Nᵀμ ≥ bound: max over the box of Nᵀμ = Σ r_i|N_i| < bound.

        Within the feasibility tolerance, so that the maximiser is also returned where the
        row is only just feasible (the QP would end on the same vertex). No box, or an
        unlimited joint that moves N: never.
        """
        return self.box is not None and self._capacity(N) < bound + self.feasibility_tolerance

    def _capacity(self, N: np.ndarray) -> float:
        """Max over the box of Nᵀμ = Σ r_i|N_i| (inf if an unlimited joint moves N)."""
        assert self.box is not None
        return float(np.abs(N) @ np.where(N != 0.0, self.box, 0.0))

    def _max_ascent(
        self,
        grad: np.ndarray,
        dD_dt: float,
        D: float,
        N: np.ndarray,
        T: np.ndarray,
        alpha: float,
        beta: float,
        bound: float,
        ev: Evaluation,
    ) -> tuple[np.ndarray, FilterInfo]:
        """``"overwhelmed"``: μ = r ⊙ sign(∇D), which maximises Ḋ = ∇Dᵀμ + ∂D/∂t over the box."""
        assert self.box is not None
        u = np.where(grad != 0.0, self.box, 0.0) * np.sign(grad)
        rate = float(grad @ u) + dD_dt
        gnorm = float(np.linalg.norm(grad))
        message = (
            f"obstacle too fast for the velocity box: Nᵀμ ≥ {bound:.3g} needed, the box gives at most "
            f"{self._capacity(N):.3g}; returned r ⊙ sign(∇D) (Ḋ = {rate:.3g}, "
            f"‖∇D‖α(D) = {gnorm * alpha:.3g})"
        )
        info = FilterInfo(Status.OVERWHELMED, D, N, T, alpha, beta, active={"barrier": True, "box": True},
                          message=message, evaluation=ev, policy=self.policy.state, bound=bound)  # fmt: skip
        return u, info

    def _user_rows(self, q: np.ndarray) -> Rows:
        assert callable(self._user)
        return check_rows(*self._user(q), n=self.n)

    def _run_qp(
        self, ud: np.ndarray, C: np.ndarray, lower: np.ndarray
    ) -> tuple[np.ndarray | None, np.ndarray | None, int, bool]:
        g = np.negative(ud, out=self._g)
        try:
            return self.solver.solve(g, C, lower)
        except Exception:  # solver crash: a fallback (filter never raises)
            return None, None, 0, False

    def _clip(self, u: np.ndarray) -> np.ndarray:
        return u if self.box is None else np.clip(u, -self.box, self.box)

    def _fallback(self, N: np.ndarray, bound: float) -> np.ndarray:
        """Minimum-norm μ with Nᵀμ ≥ b_N (α(D) in a static scene).

        That is max(b_N, 0)·N, scaled uniformly into the box.
        """
        u = max(bound, 0.0) * N
        if self.box is not None:
            with np.errstate(divide="ignore", invalid="ignore"):
                ratio = np.where(np.abs(u) > 0, self.box / np.abs(u), np.inf)
            u = u * min(1.0, float(ratio.min()))
        return u

    def _guarded_fallback(self, ev: Evaluation, exc: Exception) -> tuple[np.ndarray, FilterInfo]:
        """Safe command when ``_solve`` raised (``filter`` never raises).

        The barrier-row fallback if N and α(D) can be computed, else zero velocity.
        """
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
        self.solver.reset()  # cold start next time
        what = "returned max(alpha(D), 0)·N scaled into the box" if N is not zero else "returned zero velocity"
        message = f"filter failed ({type(exc).__name__}: {exc}); {what}"
        return u, FilterInfo(Status.FALLBACK, D, N, zero, alpha, math.nan, evaluation=ev, message=message)

    def feasibility_witness(self, q: np.ndarray, *, K: float | None = None) -> np.ndarray:
        """μ_f = K·T(q) of Theorem 1 (β(0) < K < r); strictly feasible for q ∈ W.

        Uses :attr:`omega` (a non-fixed policy: the Ω of the last step).
        """
        if self.omega is None:
            raise ConfigurationError("feasibility_witness: the circulation policy has not picked an Omega yet")
        ev = self.field.evaluate(self.robot.check_configuration(q), full_jacobian=False)
        N = ev.gradient / np.linalg.norm(ev.gradient)
        T = self.omega @ N
        if self.normalize_tangent:
            T = T / np.linalg.norm(T)
        if K is None:
            b0 = float(self.beta(0.0))
            K = 0.5 * (b0 + self.radius) if math.isfinite(self.radius) else b0 + 1.0
        return K * T


def _demo_nominal(goal: np.ndarray, robot: object) -> Callable[[np.ndarray], np.ndarray]:
    """u_d = −(q ⊖ q_g) capped at 1 rad/s (the demos' nominal): the look-ahead model of ``omega="auto"``."""
    from ..nominal import GoalPotential

    return GoalPotential(goal, gain=0.5, power=2.0, saturation=1.0, robot=robot)
