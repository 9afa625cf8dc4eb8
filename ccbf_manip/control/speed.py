"""Approach speed: the nominal joint speed allowed near contact.

The barrier and guard rows are first-order: they bound Ḟ_i = ∇F_iᵀμ at the current q. A
distance between convex hulls is only piecewise smooth (the witness features switch), so one
control period at a high joint speed can cross a switch and lose more distance than the rows
predicted. On the dev corpus this was the cause of most remaining penetrations: bolt's and
solo12's URDFs give every joint 1000 rad/s, the corpus nominal then asks up to 13 rad/s, and a
base–upper-leg pair fell 5·10⁻⁵ m in a 0.6 ms step whose first-order rate predicted 3·10⁻⁸ m
(docs/filter.md). Like MoveIt Servo's collision velocity scaling, the filter therefore scales
the nominal uniformly so that

::

    max_i |u_d,i| ≤ cap(D) = floor + slope·max(D, 0)

before the QP. Only the nominal is scaled: the rows may still ask for any speed in the velocity
box (a start in collision recovers at the barrier's rate). Far from contact the cap is above
any sane nominal (5 rad/s at D = 0.2 m with the defaults) and the filter is the paper's.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..exceptions import ConfigurationError

__all__ = ["ApproachSpeed"]


@dataclass(frozen=True)
class ApproachSpeed:
    """Cap of the nominal's largest joint speed as a function of D: floor + slope·max(D, 0).

    Attributes:
        floor:
            The cap at D ≤ 0 (rad/s, or m/s for a prismatic joint: the largest component of u_d).
        slope:
            Its growth with D ((rad/s)/m).
    """

    floor: float = 1.0
    slope: float = 20.0

    def __post_init__(self) -> None:
        if not (math.isfinite(self.floor) and self.floor > 0.0):
            raise ConfigurationError(f"ApproachSpeed.floor must be a finite number > 0, got {self.floor!r}")
        if not (math.isfinite(self.slope) and self.slope >= 0.0):
            raise ConfigurationError(f"ApproachSpeed.slope must be a finite number >= 0, got {self.slope!r}")

    def cap(self, D: float) -> float:
        """Floor + slope·max(D, 0)."""
        return self.floor + self.slope * max(D, 0.0)

    def scale(self, nominal: np.ndarray, D: float) -> float:
        """The factor s ∈ (0, 1] with max_i |s·u_d,i| ≤ cap(D) (1 when the nominal is within it)."""
        peak = float(np.abs(nominal).max()) if nominal.size else 0.0
        cap = self.cap(D)
        return cap / peak if peak > cap else 1.0
