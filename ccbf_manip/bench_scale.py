"""Deprecated import path of the scaling benchmark; import from :mod:`ccbf_manip.bench.scale`.

Importing this module warns (:class:`DeprecationWarning`); every public name it offered still works.
"""

from __future__ import annotations

import warnings

from .bench.scale import BLOCK, ObstacleSetup, make_obstacle_setup, obstacles_main, run_obstacles

warnings.warn(
    "ccbf_manip.bench_scale is deprecated: import from ccbf_manip.bench.scale",
    DeprecationWarning,
    stacklevel=2,
)

__all__ = ["BLOCK", "ObstacleSetup", "make_obstacle_setup", "obstacles_main", "run_obstacles"]
