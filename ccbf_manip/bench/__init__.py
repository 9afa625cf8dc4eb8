"""Benchmarks of the filter step against its C++ floor, figures printed, never asserted.

* :mod:`.step` -- the per-step benchmark (panda, three obstacles, self-collision);
* :mod:`.scale` -- the scaling benchmark (``--obstacles K1,K2,...``, ``--memory N``);
* :mod:`.floor` -- the C++ floor, the reference path and the loop rates (``--hz``) both use;
* :mod:`.against` -- this checkout's filter step against another checkout's, in one run;
* :mod:`.lift` -- the plateau lift's cost: the filter with ``plateau_lift`` on and off (``--lift``);
* :mod:`.cli` -- :func:`main`, the command line (``python -m ccbf_manip.bench``, ``ccbf-manip bench``).
"""

from __future__ import annotations

from .cli import main
from .scale import BLOCK, ObstacleSetup, make_obstacle_setup, obstacles_main, run_obstacles
from .step import BenchSetup, make_setup, run, step_main

__all__ = [
    "BLOCK",
    "BenchSetup",
    "ObstacleSetup",
    "main",
    "make_obstacle_setup",
    "make_setup",
    "obstacles_main",
    "run",
    "run_obstacles",
    "step_main",
]
