r"""The :class:`Scene` container: uniquely named obstacles with change counters.

Scene and version counters
--------------------------
:class:`Scene` is an ordered name -> obstacle container with three counters
that let consumers (distance evaluators, visualisers, ...) keep cached coal
objects in sync cheaply:

* ``scene.version`` -- incremented by **every** change (``add``, ``remove``,
  ``set_pose``, ``set_velocity``).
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

Velocities
----------
Every obstacle carries a world-frame twist ``obstacle.velocity = [v; ω]`` (6,), zero by
default (:func:`~ccbf_manip.scene.poses.as_twist`). Set it with ``set_pose(name, pose,
velocity=...)`` (3 linear components or 6 numbers) or ``set_velocity(name, linear, angular)``.
A zero velocity changes nothing: the scene is static as before.

Files and dicts are read by :mod:`ccbf_manip.io.scene_file` (:meth:`Scene.from_file` and
:meth:`Scene.from_dict` delegate there).
"""

from __future__ import annotations

from collections.abc import Callable, Iterator, Mapping, Sequence
from pathlib import Path
from typing import Any

from ..exceptions import ObstacleError
from .poses import as_se3, as_twist, linear_angular_twist
from .shapes import Obstacle

__all__ = ["Scene"]


class Scene:
    """Ordered collection of uniquely named obstacles with change counters.

    Args:
        obstacles:
            Initial obstacles (added in order).

    Attributes:
        version (int):
            Incremented by every ``add``, ``remove``, ``set_pose`` and ``set_velocity``.
        structure_version (int):
            Incremented by ``add`` and ``remove`` (consumers must rebuild).
        pose_version (dict[str, int]):
            ``pose_version[name]`` is the ``version`` right after the last pose
            change (or insertion) of ``name``. Treat as read-only.
        velocity_version (int):
            Incremented by ``add``, ``remove``, ``set_velocity`` and ``set_pose(..., velocity=...)``:
            the obstacle twists can only have changed when it did.
    """

    def __init__(self, obstacles: Sequence[Obstacle] | Iterator[Obstacle] = ()) -> None:
        self._obstacles: dict[str, Obstacle] = {}
        self.version: int = 0
        self.structure_version: int = 0
        self.pose_version: dict[str, int] = {}
        self.velocity_version: int = 0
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
        self.velocity_version += 1
        self.pose_version[obstacle.name] = self.version

    def remove(self, name: str) -> Obstacle:
        """Remove and return the obstacle ``name`` (``KeyError`` if unknown)."""
        obst = self[name]
        del self._obstacles[name]
        del self.pose_version[name]
        self.version += 1
        self.structure_version += 1
        self.velocity_version += 1
        return obst

    def set_pose(self, name: str, pose: Any, *, velocity: Any = None) -> None:
        """Move obstacle ``name`` to ``pose`` (anything :func:`as_se3` accepts).

        ``velocity`` (optional): its new world-frame twist, 3 linear components (ω = 0) or a
        6-vector ``[v; ω]``; ``None`` keeps the current one. Both are validated before anything
        changes. Geometry is untouched; ``version`` is incremented and ``pose_version[name]``
        set to the new ``version``.

        Raises:
            KeyError:
                Unknown ``name``.
            ValueError:
                Invalid ``pose``; :class:`~ccbf_manip.exceptions.ObstacleError` for an invalid ``velocity``.
        """
        obst = self[name]
        new_pose = as_se3(pose, what=f"obstacle '{name}' pose")
        twist = None if velocity is None else self._twist(name, velocity)
        obst.pose = new_pose
        if twist is not None:
            obst.velocity = twist
            self.velocity_version += 1
        self.version += 1
        self.pose_version[name] = self.version

    def set_velocity(self, name: str, linear: Any, angular: Any = (0.0, 0.0, 0.0)) -> None:
        """Set the world-frame twist of obstacle ``name``: ``[linear; angular]`` (m/s, rad/s).

        ``linear`` is the velocity of the obstacle frame's origin. The pose is untouched:
        ``version`` is incremented (every change does), ``pose_version`` is not.

        Raises:
            KeyError:
                Unknown ``name``.
            ObstacleError:
                ``linear`` or ``angular`` is not 3 finite numbers.
        """
        obst = self[name]
        try:
            twist = linear_angular_twist(linear, angular, what=f"obstacle '{name}' velocity")
        except ValueError as exc:
            raise ObstacleError(str(exc), obstacle=name, field="velocity") from None
        obst.velocity = twist
        self.version += 1
        self.velocity_version += 1

    def set_points(self, name: str, points: Any, stamp: Any = None) -> None:
        """Replace the points of the point cloud ``name`` (a sensor's new frame), at sensor rate.

        ``points`` is (N, 3) in the cloud's frame (N may be 0; NaN rows are dropped); ``stamp``
        (any value, e.g. the sensor time) is kept as ``scene[name].stamp``. Nothing is rebuilt:
        ``version`` is incremented and the cloud's ``revision``; ``pose_version`` is not.

        Raises:
            KeyError:
                Unknown ``name``.
            TypeError:
                ``name`` is not a :class:`~ccbf_manip.scene.cloud.PointCloud`.
            ObstacleError:
                ``points`` is not an (N, 3) array of numbers.
        """
        obst = self[name]
        replace = getattr(obst, "_replace", None)
        if obst.kind != "points" or replace is None:
            raise TypeError(f"set_points: obstacle {name!r} is a {type(obst).__name__}, not a PointCloud")
        replace(points, stamp)
        self.version += 1

    @staticmethod
    def _twist(name: str, velocity: Any) -> Any:
        try:
            return as_twist(velocity, what=f"obstacle '{name}' velocity")
        except ValueError as exc:
            raise ObstacleError(str(exc), obstacle=name, field="velocity") from None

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
        return _reader("from_dict")(data, base_dir=base_dir)

    @classmethod
    def from_file(cls, path: str | Path) -> Scene:
        """Load the ``[[obstacle]]`` entries of a TOML file (:func:`ccbf_manip.io.scene_file.load_scene`).

        Raises:
            FileNotFoundError:
                If the file does not exist.
            SceneFormatError:
                TOML syntax errors and invalid obstacle entries, with file and line.
        """
        return _reader("from_file")(path)


#: The scene-file readers behind :meth:`Scene.from_dict` and :meth:`Scene.from_file`. The file
#: format lives in :mod:`ccbf_manip.io.scene_file`, which builds scenes and installs its readers
#: here when imported (``import ccbf_manip`` imports it), so this module never imports io.
READERS: dict[str, Callable[..., Scene]] = {}


def _reader(kind: str) -> Callable[..., Scene]:
    try:
        return READERS[kind]
    except KeyError:
        raise RuntimeError(
            f"Scene.{kind}: no scene-file reader installed (import ccbf_manip.io.scene_file first)"
        ) from None
