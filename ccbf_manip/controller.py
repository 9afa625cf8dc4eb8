"""Deprecated import path of the filter; import from :mod:`ccbf_manip.control` (or the top level).

Importing this module warns (:class:`DeprecationWarning`); every name it offered still works.
"""

from __future__ import annotations

import warnings

from .control.filter import CCBFController
from .control.gains import LinearAlpha, LinearBeta
from .control.info import FilterInfo, Status
from .control.policies import CirculationPolicy, FixedOmega

warnings.warn(
    "ccbf_manip.controller is deprecated: import CCBFController, CirculationPolicy, FilterInfo, FixedOmega, "
    "LinearAlpha, LinearBeta and Status from ccbf_manip.control (or ccbf_manip)",
    DeprecationWarning,
    stacklevel=2,
)

__all__ = ["CCBFController", "CirculationPolicy", "FilterInfo", "FixedOmega", "LinearAlpha", "LinearBeta", "Status"]
