"""Constants and small helpers shared by the collision-pair modules of :mod:`ccbf_manip.terms`."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["COAL_FAILED", "CONTACT_DISTANCE", "EPA_MIN_TOLERANCE", "ExcludedPair"]

#: |distance| at or above this means Coal's query failed (EPA reports -DBL_MAX).
COAL_FAILED = 1e300
#: Floor on Coal's EPA (penetration) tolerance. Below 1e-6, EPA on curved shapes fails
#: often (cylinder–cylinder at 1e-10: ~10 % of penetrating poses report -DBL_MAX, ~3 %
#: a finite but wrong depth, e.g. -0.18 instead of -0.009) — silently, in the second case.
EPA_MIN_TOLERANCE = 1e-6

#: An excluded pair at or below this signed distance (metres) is reported as in contact.
CONTACT_DISTANCE = 1e-4

_I1, _I2 = [1, 2, 0], [2, 0, 1]


@dataclass(frozen=True)
class ExcludedPair:
    """A pair left out of D: its geometries cannot move relative to each other.

    Attributes
    ----------
    label:
        ``"geometry 1 | geometry 2"``.
    distance:
        The signed distance (metres) at ``robot.q0`` — the same at every q for ``"fixed"``
        and ``"invariant"`` pairs.
    reason:
        ``"fixed"`` (the geometries cannot move relative to each other), ``"invariant"``
        (they move, but no joint changes their distance: :mod:`.invariance`) or
        ``"always overlapping"`` (a robot–obstacle pair in penetration at every sampled q).
    """

    label: str
    distance: float
    reason: str = "fixed"

    @property
    def constant_overlap(self) -> bool:
        """A moving pair that overlaps and that no command can clear (the controller then
        reports ``constant_overlap``); a fixed pair overlapping (a base in its mounting
        plate) is not one."""
        return self.reason == "always overlapping" or (self.reason == "invariant" and self.distance < 0)

    @property
    def in_contact(self) -> bool:
        """Touching or penetrating (distance ≤ :data:`CONTACT_DISTANCE`)."""
        return self.distance <= CONTACT_DISTANCE

    @property
    def penetrating(self) -> bool:
        """Overlapping (distance < 0): normal for a base resting in its mounting plate."""
        return self.distance < 0


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Row-wise cross product of (k, 3) arrays (np.cross is slow for small k)."""
    return a[:, _I1] * b[:, _I2] - a[:, _I2] * b[:, _I1]
