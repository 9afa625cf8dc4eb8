"""Matplotlib figures (Agg backend when headless).

Sections: time series of a :class:`~ccbf_manip.simulate.Trajectory` (D(t), minimum
distance, ‖u − u_d‖, closest term) and the paper's figures (vector fields, arm
snapshots, configuration-space slices, drone paths).
"""

from __future__ import annotations

import os

import matplotlib

if not os.environ.get("DISPLAY") and os.environ.get("MPLBACKEND") is None:
    matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

__all__: list[str] = []

# ---- time series (viewer/CLI issue)

# ---- paper figures (reproduction issue)
