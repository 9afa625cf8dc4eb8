"""The class-K gains α (barrier row) and β (circulation row) and the checks of Assumption 1.

The paper (Assumption 1-6, 1-7) asks

* α(0) = 0 and α(D) < 0 for D > 0 (α extended class K, sign flipped: the barrier row
  Nᵀμ ≥ α(D) lets D decrease at most at rate |α(D)| outside the obstacle region);
* β decreasing, β(0) > 0, β(0) < r (r: the radius of the largest ball centred at 0 inside
  the velocity box and the static user rows, so that the circulation row stays compatible
  with them, Theorem 1), β(D) < 0 for large D and β(D(q_g)) < 0 (the robot may stop at its
  goal).

The functions below check those items that can be checked numerically; the controller calls
them at construction (:meth:`~ccbf_manip.control.filter.CCBFController.check_assumptions`).
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from ..exceptions import ConfigurationError

__all__ = [
    "LinearAlpha",
    "LinearBeta",
    "check_alpha",
    "check_beta",
    "check_beta_at_goal",
    "default_beta",
]

Gain = Callable[[float], float]

# Sample points of the checks (the first release's; a gain that passes them passed before).
_ALPHA_POSITIVE_D = (1e-3, 0.1, 1.0, 10.0)
_ALPHA_NEGATIVE_D = (-1e-3, -0.1)
_BETA_GRID = np.linspace(0.0, 10.0, 201)
#: The default band: circulate within D < 0.05 with β(0) = 0.5 (the first release's
#: LinearBeta()); narrowed for goals closer than 0.1 and for small velocity boxes.
_BAND, _BETA0 = 0.05, 0.5
#: The band edge is at most this fraction of D(q_g), so that β(D(q_g)) = −β(0) or less.
_GOAL_FRACTION = 0.5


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
        """α(D)."""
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
        """β(D) = a − b·D."""
        return self.a - self.b * D


#: The paper's barrier rate η (1/s) and the longest barrier-limited descent (s) the default α
#: allows from the band edge to a goal's D: at η = 0.5 a grasp at D(q_g) = 0.6 mm took
#: 2·ln(0.05/0.0006) = 8.8 s of e-folds alone (corpus runs that timed out 0.02 rad from the goal).
_ETA, _GOAL_DESCENT, _MAX_ETA = 0.5, 2.0, 5.0


def default_alpha(*, D_goal: float | None) -> LinearAlpha:
    """The default α: α(D) = −η D with η = max(0.5, ln(0.05 / D(q_g)) / 2), at most 5.

    With a goal closer than the band edge the descent from D = 0.05 to D(q_g) at the barrier's
    rate (e-fold per 1/η s) then takes at most 2 s; any η > 0 keeps D ≥ 0 invariant, and with
    dt = 0.01 s, η·dt ≤ 0.05. ``D_goal`` ``None``, not finite, ≤ 0 or ≥ 0.05·e^-1 keeps the
    paper's η = 0.5.
    """
    eta = _ETA
    if D_goal is not None and math.isfinite(D_goal) and 0 < D_goal < _BAND:
        eta = min(_MAX_ETA, max(_ETA, math.log(_BAND / D_goal) / _GOAL_DESCENT))
    return LinearAlpha(eta)


def default_beta(*, radius: float, D_ref: float | None) -> LinearBeta:
    """The default β: β(D) = a·(1 − D/e), fitted to the velocity box and the goal.

    a = min(0.5, r/2) keeps β(0) < r for any box (a gripper joint limited to 0.2 m/s no
    longer breaks Assumption 1-7); e = min(0.05, D_ref/2) keeps β(D(q_g)) ≤ −a < 0 for any
    goal with D(q_g) > 0 — a grasp 5 mm from a shelf included — so the robot can stop there.
    ``D_ref`` is D(q_g) (or D(q0) without a goal); ``None`` or ≤ 0 keeps e = 0.05.
    With r ≥ 1 and D_ref ≥ 0.1 this is the first release's 0.5 − 10 D.
    """
    a = _BETA0 if not math.isfinite(radius) else min(_BETA0, 0.5 * radius)
    e = _BAND
    if D_ref is not None and math.isfinite(D_ref) and D_ref > 0:
        e = min(_BAND, _GOAL_FRACTION * D_ref)
    return LinearBeta(a, a / e)


def check_alpha(alpha: Gain, *, stacklevel: int = 2) -> None:
    """Check α(0) = 0 and α(D) < 0 for D > 0 (Assumption 1-6); warn if α(D) ≤ 0 for D < 0.

    Args:
        alpha:
            The barrier gain, a callable of D.
        stacklevel:
            Passed to :func:`warnings.warn` (the frame the warning points at).

    Raises:
        ConfigurationError:
            Naming the failing item and the value of α there.
    """
    a0 = float(alpha(0.0))
    if abs(a0) > 1e-12:
        raise ConfigurationError(f"alpha(0) must be 0 (Assumption 1-6), got {a0}")
    for D in _ALPHA_POSITIVE_D:
        if not alpha(D) < 0:
            raise ConfigurationError(f"alpha(D) must be < 0 for D > 0 (Assumption 1-6), alpha({D}) = {alpha(D)}")
    for D in _ALPHA_NEGATIVE_D:
        a: float | str
        try:
            a = float(alpha(D))
        except Exception as exc:  # e.g. sqrt of a negative D
            a = f"an error ({type(exc).__name__}: {exc})"
        if not (isinstance(a, float) and a > 0):
            warnings.warn(
                f"alpha({D}) = {a} is not > 0: from a start in penetration (D < 0) the filter cannot drive D back up",
                stacklevel=stacklevel + 1,
            )
            break


def check_beta(beta: Gain, *, radius: float) -> None:
    """Check β(0) > 0, β(0) < r, β decreasing on [0, 10] and β(10) < 0 (Assumption 1-7).

    Args:
        beta:
            The circulation gain, a callable of D.
        radius:
            r: the radius of the largest ball centred at 0 inside the velocity box and the
            static user rows (``math.inf`` without either).

    Raises:
        ConfigurationError:
            Naming the failing item and the values involved.
    """
    b0 = float(beta(0.0))
    if not b0 > 0:
        raise ConfigurationError(f"beta(0) must be > 0 (Assumption 1-7), got {b0}")
    if not b0 < radius:
        raise ConfigurationError(
            f"beta(0) = {b0} must be < r = {radius} (Assumption 1-7: the radius of the velocity box); "
            f"otherwise the circulation row can be infeasible. Fix: a smaller beta(0), e.g. "
            f"beta=LinearBeta({0.5 * radius:.3g}, {0.5 * radius / _BAND:.3g}) (or leave beta unset: the default "
            "adapts to the box), a larger velocity_limit, or lock the joints with the smallest velocity limits"
        )
    grid = _BETA_GRID
    vals = np.array([beta(D) for D in grid])
    if not np.all(np.diff(vals) < 0):
        k = int(np.flatnonzero(~(np.diff(vals) < 0))[0])
        raise ConfigurationError(
            f"beta must be decreasing (Assumption 1-7): beta({grid[k]:g}) = {vals[k]:.4g} but "
            f"beta({grid[k + 1]:g}) = {vals[k + 1]:.4g}"
        )
    if not vals[-1] < 0:
        raise ConfigurationError(f"beta(D) must become negative for large D (Assumption 1-7), beta(10) = {vals[-1]}")


def check_beta_at_goal(beta: Gain, D_goal: float, *, closest: str | None = None) -> None:
    """Check β(D(q_g)) < 0 (Assumption 1-7): otherwise the robot could never stop at its goal.

    ``closest`` (the label of the smallest term at the goal) is named in the error.

    Raises:
        ConfigurationError
            With β(D(q_g)), D(q_g) and the fix: the band that would work, or (D(q_g) ≤ 0) the
            term that keeps D below 0 at the goal.
    """
    bg = float(beta(D_goal))
    if not bg < 0:  # also NaN
        at = f"; the smallest term there is '{closest}'" if closest else ""
        if D_goal > 0:
            b0 = float(beta(0.0))
            e = _GOAL_FRACTION * D_goal
            fix = (
                f"Fix: a band ending below D(q_goal), e.g. beta=LinearBeta({b0:.3g}, {b0 / e:.4g}) "
                f"(zero at D = {e:.4g}), or leave beta unset (the default adapts to the goal)"
            )
        else:
            fix = (
                "No beta can work: the goal is inside the safety margin (D(q_goal) <= 0), so the barrier stops "
                "the robot before it. Fix: move the goal, disable that pair (SRDF disable_collisions) if it "
                "cannot collide, or lower smoothing (D >= min F - h ln(number of near terms))"
            )
        raise ConfigurationError(
            f"beta(D(q_goal)) = {bg:.4g} must be < 0 (Assumption 1-7; D(q_goal) = {D_goal:.4g}{at}): "
            f"the robot could never stop at its goal. {fix}"
        )
