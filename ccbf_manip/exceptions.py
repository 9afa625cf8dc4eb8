"""The exceptions of ccbf_manip: one hierarchy under :class:`CCBFError`.

Every error kind also derives from :class:`ValueError` (what the first release raised), so
``except ValueError`` in user code keeps working.

::

    CCBFError
    ├── RobotLoadError         a URDF/SRDF/mesh/option could not be loaded
    ├── ConfigurationError     a q, velocity or option of the wrong size or value
    └── SceneError
        ├── ObstacleError      an invalid obstacle parameter
        └── SceneFormatError   an invalid scene/scenario dict or TOML file (names key and line)
            └── ScenarioFormatError

Warnings: :class:`PerformanceWarning` (a faster path could not be used; results are unchanged).
"""

from __future__ import annotations

from pathlib import Path

__all__ = [
    "CCBFError",
    "ConfigurationError",
    "ObstacleError",
    "PerformanceWarning",
    "RobotLoadError",
    "ScenarioFormatError",
    "SceneError",
    "SceneFormatError",
]


class PerformanceWarning(UserWarning):
    """A faster code path could not be used (e.g. the compiled Coal reader); results are unchanged."""


class CCBFError(ValueError):
    """Base class of every error raised by ccbf_manip on bad input."""


class RobotLoadError(CCBFError):
    """A robot description (URDF, SRDF, meshes, options) could not be loaded."""


class ConfigurationError(CCBFError):
    """A configuration, velocity or option has the wrong size or a non-finite value."""


class SceneError(CCBFError):
    """An obstacle or a scene is invalid."""


class ObstacleError(SceneError):
    """Invalid obstacle parameter.

    Attributes:
        obstacle (str | None):
            Obstacle name (``None`` if the name itself is invalid).
        field (str):
            Offending dataclass field (``"radius"``, ``"pose"``, ``"path"``, ...).
    """

    def __init__(self, message: str, *, obstacle: str | None, field: str) -> None:
        super().__init__(message)
        self.obstacle = obstacle
        self.field = field


class SceneFormatError(SceneError):
    """Error in a scene dict / TOML file.

    Attributes:
        path (pathlib.Path | None):
            Scene file (``None`` for :meth:`Scene.from_dict`).
        line (int | None):
            1-based line in the file, when known.
        obstacle (str | None):
            Obstacle name (or ``"#k"`` entry number if unnamed).
        key (str | None):
            Offending key.
    """

    def __init__(
        self,
        message: str,
        *,
        path: Path | None = None,
        line: int | None = None,
        obstacle: str | None = None,
        key: str | None = None,
    ) -> None:
        super().__init__(message)
        self.path = path
        self.line = line
        self.obstacle = obstacle
        self.key = key


class ScenarioFormatError(SceneFormatError):
    """A scenario file (TOML) is invalid; the message names the file, section and key."""
