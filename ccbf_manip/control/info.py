"""What one filter step did: :class:`Status` and the frozen :class:`FilterInfo` record."""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from enum import Enum
from typing import Any

import numpy as np

from ..field import Evaluation
from .policies import EMPTY_STATE

__all__ = ["FilterInfo", "Status"]


class Status(str, Enum):
    """Outcome of a filter step; a ``str`` whose value is the first release's string.

    ``info.status == "ok"`` keeps working, and ``str()``/``format()`` give the value.

    * ``OK`` (``"ok"``): the QP solution, verified against every constraint;
    * ``TANGENT_DEGENERATE`` (``"tangent_degenerate"``): T ≈ 0 (odd n, N in the kernel of Ω);
      solved without the circulation row;
    * ``DEGENERATE_GRADIENT`` (``"degenerate_gradient"``): ∇D ≈ 0 (q outside the paper's
      set W); u_d clipped into the box if D > 0, else zero;
    * ``FALLBACK`` (``"fallback"``): the solver failed or a callback raised; the barrier-row
      fallback command or zero (see :mod:`ccbf_manip.control.filter`);
    * ``OVERWHELMED`` (``"overwhelmed"``): an obstacle moves too fast for the velocity box:
      no μ in the box satisfies the time-varying barrier row; the command maximises
      Ḋ = ∇Dᵀμ + ∂D/∂t within the box (moving obstacles);
    * ``CIRCULATION_DROPPED`` (``"circulation_dropped"``): the barrier row is feasible within
      the box but not together with the circulation row (a moving obstacle shifts the barrier
      row, Theorem 1 no longer applies; or, while D < 0, a guard row conflicts with it);
      solved without the circulation row;
    * ``IN_COLLISION`` (``"in_collision"``): D < 0 and some F_i < 0 — a pair penetrates or a
      joint is past its limit (starting or recovering in collision; D < 0 inside the margin δ
      alone stays ``ok``): the verified QP command, which drives D back up (α(D) > 0 there);
    * ``CONSTANT_OVERLAP`` (``"constant_overlap"``): an obstacle overlaps a pair that no joint
      motion can clear (:attr:`~ccbf_manip.field.DistanceField.constant_overlaps`): zero velocity.
    """

    OK = "ok"
    TANGENT_DEGENERATE = "tangent_degenerate"
    DEGENERATE_GRADIENT = "degenerate_gradient"
    FALLBACK = "fallback"
    OVERWHELMED = "overwhelmed"
    CIRCULATION_DROPPED = "circulation_dropped"
    IN_COLLISION = "in_collision"
    CONSTANT_OVERLAP = "constant_overlap"

    def __str__(self) -> str:
        return str(self.value)

    def __format__(self, format_spec: str) -> str:
        return format(str(self.value), format_spec)


@dataclass(frozen=True, init=False)
class FilterInfo:
    """What :meth:`CCBFController.filter` did (built once per step, never modified).

    Attributes:
        status:
            A :class:`Status` (compares equal to ``"ok"``, ``"tangent_degenerate"``,
            ``"degenerate_gradient"``, ``"fallback"``, ``"overwhelmed"``, ``"circulation_dropped"``,
            ``"in_collision"`` or ``"constant_overlap"``).
        D, N, T:
            The distance, the unit normal and the tangent ΩN (zeros if undefined).
        alpha, beta:
            α(D), β(D).
        bound:
            b_N, the barrier row's right-hand side Nᵀμ ≥ b_N: α(D) in the paper's row,
            α(D)·g_ref/‖∇D‖ where the filter bounds Ḋ (``barrier_rate="gradient"``), minus (∂D/∂t)/‖∇D‖ for
            moving obstacles.
        lambda_N, lambda_T:
            Dual variables of the barrier and circulation rows (≥ 0), as in the KKT
            conditions (paper eq. 10): u = u_d + N λ_N + T̂ λ_T + Aᵀλ_A − λ_box.
        guarded, lambda_guard:
            The terms given a guard row this step (indices into ``evaluation.values``; empty while
            D ≥ 0, :mod:`~ccbf_manip.control.guard`) and their rows' duals (≥ 0): the KKT
            conditions gain + Σ λ_g,i n_i. A term appears twice when its witness feature switched
            (its previous normal is kept as a second row).
        guard_normals:
            The guard rows' normals n_i (one per entry of ``guarded``): ∇F_i/‖∇F_i‖, or a term's
            previous normal for its second row.
        lambda_box:
            Box duals (positive: upper bound active, negative: lower bound active).
        active:
            ``{"barrier": bool, "circulation": bool, "box": bool, "user": bool, "limits": bool,
            "guard": bool}`` (``"limits"``: a joint-limit row of :mod:`~ccbf_manip.control.limit_rows`,
            ``"guard"``: a guard row of :mod:`~ccbf_manip.control.guard` is active).
        nominal_scale:
            The factor s ≤ 1 the nominal was scaled by before the QP (near contact,
            :mod:`~ccbf_manip.control.speed`; 1: unscaled). The QP's target, and u_d in the KKT
            conditions above, is s·u_d.
        solve_time:
            Wall time of the QP solve (s); ``iterations``: solver iterations.
        message:
            Human-readable detail for non-``"ok"`` statuses.
        evaluation:
            The distance-field :class:`~ccbf_manip.field.Evaluation`.
        policy:
            The circulation policy's ``state`` after this step (empty for a fixed Ω).
    """

    status: Status
    D: float
    N: np.ndarray
    T: np.ndarray
    alpha: float
    beta: float
    lambda_N: float = 0.0
    lambda_T: float = 0.0
    lambda_box: np.ndarray | None = None
    guarded: tuple[int, ...] = ()
    lambda_guard: np.ndarray | None = None
    guard_normals: np.ndarray | None = None
    active: dict[str, bool] = field(default_factory=dict)
    solve_time: float = 0.0
    iterations: int = 0
    message: str = ""
    evaluation: Evaluation | None = None
    policy: Mapping[str, Any] = field(default_factory=lambda: EMPTY_STATE)
    bound: float = math.nan
    nominal_scale: float = 1.0

    def __init__(
        self,
        status: Status,
        D: float,
        N: np.ndarray,
        T: np.ndarray,
        alpha: float,
        beta: float,
        lambda_N: float = 0.0,
        lambda_T: float = 0.0,
        lambda_box: np.ndarray | None = None,
        guarded: tuple[int, ...] = (),
        lambda_guard: np.ndarray | None = None,
        guard_normals: np.ndarray | None = None,
        active: dict[str, bool] | None = None,
        solve_time: float = 0.0,
        iterations: int = 0,
        message: str = "",
        evaluation: Evaluation | None = None,
        policy: Mapping[str, Any] = EMPTY_STATE,
        bound: float | None = None,
        nominal_scale: float = 1.0,
    ) -> None:
        # One dict update instead of the frozen dataclass's per-field object.__setattr__:
        # ~1-2 µs instead of ~7 µs per step (timeit, python 3.11, on the shared 2-core machine).
        self.__dict__.update(
            status=status, D=D, N=N, T=T, alpha=alpha, beta=beta, lambda_N=lambda_N, lambda_T=lambda_T,
            lambda_box=lambda_box, guarded=guarded, lambda_guard=lambda_guard, guard_normals=guard_normals,
            active={} if active is None else active, solve_time=solve_time, iterations=iterations,
            message=message, evaluation=evaluation, policy=policy,
            bound=alpha if bound is None else bound, nominal_scale=nominal_scale,
        )  # fmt: skip

    @property
    def ok(self) -> bool:
        """True unless a fallback command was returned."""
        return self.status in (Status.OK, Status.TANGENT_DEGENERATE, Status.CIRCULATION_DROPPED, Status.IN_COLLISION)
