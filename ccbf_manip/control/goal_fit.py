"""The default β and smoothing fitted to the robot's velocity box and the goal.

:func:`fit_to_goal` is what :class:`~ccbf_manip.control.filter.CCBFController` runs at
construction when β is left to its default: β's circulation band ends below D(q_g)/2 (D(q0)/2
without a goal; :func:`~ccbf_manip.control.gains.default_beta`), and a goal clear of every term
but inside the margin (D(q_g) ≤ 0: several terms a few millimetres away at once) first lowers the
field's smoothing h, δ following, until D(q_g) > 0 (:func:`fit_smoothing`). A goal it cannot fit
(in contact, at a joint limit, within :data:`MIN_SMOOTHING_MARGIN` of a term or inside the user's
clearance) gets a :class:`GoalWarning` naming the smallest term and the fixes. The derivation and
the measurements: docs/defaults.md.
"""

from __future__ import annotations

import math
import warnings
from typing import TYPE_CHECKING

import numpy as np

from ..field import DistanceField, Evaluation
from .gains import LinearBeta, default_beta

if TYPE_CHECKING:
    from ..robot import Robot

__all__ = ["MIN_SMOOTHING_MARGIN", "GoalWarning", "fit_smoothing", "fit_to_goal"]


class GoalWarning(UserWarning):
    """The goal given to :class:`~ccbf_manip.control.filter.CCBFController` has D(q_g) <= 0: the filter cannot reach it."""


#: The smallest h·ln m the fit leaves (units of F): the margin is also the buffer for what a
#: first-order row misses between steps. Measured: fitted to a goal 0.17 mm from contact
#: (h·ln m = 0.08 mm) a franka_fr3 run dipped 1.2 mm into an obstacle on the way (dt = 0.01 s,
#: up to 1.2 rad/s); with the default 4.2 cm the same run stayed clear.
MIN_SMOOTHING_MARGIN = 0.005


def fit_smoothing(field: DistanceField, ev: Evaluation) -> tuple[float, float] | None:
    """Lower ``field``'s smoothing for the goal evaluated as ``ev``; (h before, h after) or None.

    h' = max((F_min − c)/(2 ln m), :data:`MIN_SMOOTHING_MARGIN` / ln m) with c = δ − h ln m the
    clearance, applied when h' < h and F_min − c > h' ln m (then D(q_g) ≥ F_min − δ' > 0);
    δ' = h' ln m + c.
    """
    log_m = math.log(field.m) if field.m > 1 else 0.0
    clearance = field.margin - field.h * log_m
    f_min = float(np.min(ev.values))
    if log_m == 0.0:
        return None
    h = max((f_min - clearance) / (2.0 * log_m), MIN_SMOOTHING_MARGIN / log_m)
    if not (h < field.h and f_min - clearance > h * log_m):  # D(q_g) ≥ F_min − h' ln m − c > 0
        return None
    before = field.h
    field.h, field.margin = h, h * log_m + clearance
    return before, h


def fit_to_goal(
    field: DistanceField, robot: Robot, goal: np.ndarray | None, *, radius: float
) -> tuple[LinearBeta, bool, tuple[float, float] | None]:
    """(the default β, whether D(q_g) > 0, the smoothing change or None) for the box radius and goal."""
    if goal is None:
        try:  # a term that fails at q0 is the filter's business (a fallback), not construction's
            D0 = float(field(robot.q0).D)
        except Exception:
            D0 = math.nan
        return default_beta(radius=radius, D_ref=D0), True, None
    goal_q = robot.check_configuration(goal, name="goal")
    ev = field(goal_q)
    fitted = None
    if not ev.D > 0:
        fitted = fit_smoothing(field, ev)
        if fitted is not None:
            ev = field(goal_q)
    if not ev.D > 0:
        warnings.warn(
            f"D(q_goal) = {ev.D:.4g} <= 0 (smallest term '{ev.closest}', {ev.values.min():.4g}): the goal is "
            "inside the safety margin and the barrier will stop the robot before it. Move the goal, disable "
            "that pair (SRDF) if it cannot collide, or lower smoothing",
            GoalWarning,
            stacklevel=4,
        )
    return default_beta(radius=radius, D_ref=ev.D), ev.D > 0, fitted
