"""Old import path of the filter (first release); the code lives in :mod:`ccbf_manip.control`."""

from __future__ import annotations

from .control import CCBFController, CirculationPolicy, FilterInfo, FixedOmega, LinearAlpha, LinearBeta, Status

__all__ = ["CCBFController", "CirculationPolicy", "FilterInfo", "FixedOmega", "LinearAlpha", "LinearBeta", "Status"]
