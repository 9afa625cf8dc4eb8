"""Sensors: a synthetic depth camera (ray casting a scene of primitives) and the robot self filter.

* :mod:`.camera` -- :class:`DepthCamera`, what a user simulates a camera with.
* :mod:`.self_filter` -- :class:`SelfFilter` / :func:`self_filter`, removing the robot's own image.
"""

from __future__ import annotations

from .camera import DepthCamera
from .self_filter import SelfFilter, self_filter

__all__ = ["DepthCamera", "SelfFilter", "self_filter"]
