r"""The :class:`Scene` container: uniquely named obstacles with change counters.

Scene and version counters
--------------------------
:class:`Scene` is an ordered name -> obstacle container with three counters
that let consumers (distance evaluators, visualisers, ...) keep cached coal
objects in sync cheaply:

* ``scene.version`` -- incremented by **every** change (``add``, ``remove``,
  ``set_pose``).
* ``scene.structure_version`` -- incremented by ``add`` / ``remove`` only.
  When it differs from the value a consumer built with, the consumer must
  rebuild (the set of geometries changed).
* ``scene.pose_version[name]`` -- the value of ``scene.version`` right after
  the last pose change of ``name`` (or its insertion).
  :meth:`Scene.changed_since` returns the names with
  ``pose_version[name] > v``.

Typical consumer loop::

    if scene.structure_version != self._structure_version:
        self._rebuild(scene)               # new geometries for all obstacles
    elif scene.version != self._version:
        for name in scene.changed_since(self._version):
            self._placement[name] = scene[name].transform()
    self._structure_version = scene.structure_version
    self._version = scene.version

Always move obstacles through :meth:`Scene.set_pose`; assigning
``obstacle.pose`` directly bypasses the counters.

Files and dicts are read by :mod:`ccbf_manip.io.scene_file` (:meth:`Scene.from_file` and
:meth:`Scene.from_dict` delegate there).
"""

from __future__ import annotations

from collections.abc import Iterator, Mapping, Sequence
from pathlib import Path
from typing import Any

from .poses import as_se3
from .shapes import Obstacle

__all__ = ["Scene"]


class Scene:
    """Ordered collection of uniquely named obstacles with change counters.

    Parameters
    ----------
    obstacles
        Initial obstacles (added in order).

    Attributes
    ----------
    version : int
        Incremented by every ``add``, ``remove`` and ``set_pose``.
    structure_version : int
        Incremented by ``add`` and ``remove`` (consumers must rebuild).
    pose_version : dict[str, int]
        ``pose_version[name]`` is the ``version`` right after the last pose
        change (or insertion) of ``name``. Treat as read-only.
    """

    def __init__(self, obstacles: Sequence[Obstacle] | Iterator[Obstacle] = ()) -> None:
        self._obstacles: dict[str, Obstacle] = {}
        self.version: int = 0
        self.structure_version: int = 0
        self.pose_version: dict[str, int] = {}
        for obst in obstacles:
            self.add(obst)

    # -- container protocol ----------------------------------------------------
    def __len__(self) -> int:
        return len(self._obstacles)

    def __iter__(self) -> Iterator[Obstacle]:
        return iter(list(self._obstacles.values()))

    def __contains__(self, name: object) -> bool:
        return name in self._obstacles

    def __getitem__(self, name: str) -> Obstacle:
        try:
            return self._obstacles[name]
        except KeyError:
            raise KeyError(f"no obstacle named {name!r}; known: {self.names}") from None

    def __repr__(self) -> str:
        return f"Scene({list(self._obstacles.values())!r})"

    @property
    def names(self) -> list[str]:
        """Obstacle names in insertion order."""
        return list(self._obstacles)

    @property
    def obstacles(self) -> tuple[Obstacle, ...]:
        """Obstacles in insertion order."""
        return tuple(self._obstacles.values())

    # -- mutation --------------------------------------------------------------
    def add(self, obstacle: Obstacle) -> None:
        """Add an obstacle (``ValueError`` on duplicate name, ``TypeError`` on non-obstacle)."""
        if not isinstance(obstacle, Obstacle):
            raise TypeError(f"expected an Obstacle, got {type(obstacle).__name__}")
        if obstacle.name in self._obstacles:
            raise ValueError(f"duplicate obstacle name {obstacle.name!r}")
        self._obstacles[obstacle.name] = obstacle
        self.version += 1
        self.structure_version += 1
        self.pose_version[obstacle.name] = self.version

    def remove(self, name: str) -> Obstacle:
        """Remove and return the obstacle ``name`` (``KeyError`` if unknown)."""
        obst = self[name]
        del self._obstacles[name]
        del self.pose_version[name]
        self.version += 1
        self.structure_version += 1
        return obst

    def set_pose(self, name: str, pose: Any) -> None:
        """Move obstacle ``name`` to ``pose`` (anything :func:`as_se3` accepts).

        Geometry is untouched; ``version`` is incremented and
        ``pose_version[name]`` set to the new ``version``.
        """
        obst = self[name]
        obst.pose = as_se3(pose, what=f"obstacle '{name}' pose")
        self.version += 1
        self.pose_version[name] = self.version

    def changed_since(self, version: int) -> list[str]:
        """Names whose pose changed (or that were added) after ``version``."""
        return [n for n, v in self.pose_version.items() if v > version]

    # -- serialisation ---------------------------------------------------------
    def to_dict(self) -> dict[str, Any]:
        """``{"obstacle": [entry, ...]}``; round-trips with :meth:`from_dict`."""
        return {"obstacle": [o.to_dict() for o in self._obstacles.values()]}

    @classmethod
    def from_dict(cls, data: Mapping[str, Any], *, base_dir: str | Path | None = None) -> Scene:
        """Build a scene from ``{"obstacle": [entry, ...], ...}``.

        Other top-level keys are ignored. Relative mesh paths are resolved
        against ``base_dir`` (default: the current directory). Errors raise
        :class:`SceneFormatError` (no line information). Delegates to
        :func:`ccbf_manip.io.scene_file.scene_from_dict`.
        """
        from ..io.scene_file import scene_from_dict  # io builds scenes: scene never imports io at import time

        return scene_from_dict(data, base_dir=base_dir)

    @classmethod
    def from_file(cls, path: str | Path) -> Scene:
        """Load the ``[[obstacle]]`` entries of a TOML file (:func:`ccbf_manip.io.scene_file.load_scene`).

        Raises
        ------
        FileNotFoundError
            If the file does not exist.
        SceneFormatError
            TOML syntax errors and invalid obstacle entries, with file and line.
        """
        from ..io.scene_file import load_scene

        return load_scene(path)
