"""Files: TOML scene and scenario files, MoveIt scenes and requests, with line-numbered errors.

* :mod:`.toml_locator` -- line numbers of parsed TOML values.
* :mod:`.scene_file` -- ``[[obstacle]]`` tables (or a dict) -> :class:`~ccbf_manip.scene.Scene`.
* :mod:`.scenario_file` -- a whole scenario file (robot, start, goal, field, controller, ...)
  -> :class:`~ccbf_manip.scenarios.paper.DemoScenario`.
* :mod:`.moveit` -- MoveIt planning scenes -> :class:`~ccbf_manip.scene.Scene`, motion-plan
  requests -> :class:`~ccbf_manip.io.moveit.MotionRequest` (YAML, line-numbered errors).
"""

from __future__ import annotations

from .moveit import MotionRequest, load_motion_request, load_moveit_scene
from .scenario_file import load_scenario
from .scene_file import load_scene, scene_from_dict
from .toml_locator import TomlLocator

__all__ = [
    "MotionRequest",
    "TomlLocator",
    "load_motion_request",
    "load_moveit_scene",
    "load_scenario",
    "load_scene",
    "scene_from_dict",
]
