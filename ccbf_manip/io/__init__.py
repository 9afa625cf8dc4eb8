"""Files: TOML scene and scenario files with line-numbered errors.

* :mod:`.toml_locator` -- line numbers of parsed TOML values.
* :mod:`.scene_file` -- ``[[obstacle]]`` tables (or a dict) -> :class:`~ccbf_manip.scene.Scene`.
* :mod:`.scenario_file` -- a whole scenario file (robot, start, goal, field, controller, ...)
  -> :class:`~ccbf_manip.scenarios.paper.DemoScenario`.
"""

from __future__ import annotations

from .scenario_file import load_scenario
from .scene_file import load_scene, scene_from_dict
from .toml_locator import TomlLocator

__all__ = ["TomlLocator", "load_scenario", "load_scene", "scene_from_dict"]
