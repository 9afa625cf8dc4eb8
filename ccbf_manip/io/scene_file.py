r"""Scene files: the ``[[obstacle]]`` tables of a TOML file (or a dict) -> :class:`~ccbf_manip.scene.Scene`.

:func:`load_scene` (what :meth:`Scene.from_file` calls) reads the ``[[obstacle]]`` array of
tables; all other top-level keys/tables (``[robot]``, ``[controller]``, ``[start]``,
``[goal]``, ...) belong to other modules and are ignored::

    [[obstacle]]
    type = "sphere"        # sphere | box | cylinder | capsule | mesh
    name = "ball"
    radius = 0.1
    position = [0.5, 0.0, 0.4]      # optional, default [0, 0, 0]
    rpy = [0.0, 0.0, 0.0]           # optional (or quaternion = [x, y, z, w])
    color = [1.0, 0.0, 0.0, 0.8]    # optional, RGB or RGBA in [0, 1]
    velocity = [0.0, -0.6, 0.0]     # optional, world-frame m/s; or 6 numbers [v; ω] (ω in rad/s)

Type-specific keys: box ``size = [lx, ly, lz]``, optional ``rounding``;
cylinder / capsule ``radius``, ``length``; mesh ``path`` (relative to the TOML
file's directory) **or** ``points = [[x, y, z], ...]``, optional ``scale``
(number or 3 numbers). Each shape class declares its own keys
(:attr:`~ccbf_manip.scene.Obstacle.required_keys`, :attr:`~ccbf_manip.scene.Obstacle.key_types`);
this module only runs the checks and builds the obstacles with
:meth:`~ccbf_manip.scene.Obstacle.from_entry`.

Errors (unknown key inside an obstacle entry, wrong value type, missing
required key, invalid value, duplicate name, TOML syntax error) raise
:class:`~ccbf_manip.exceptions.SceneFormatError` (a :class:`ValueError`) whose message starts with
``"<file>, line <n>: "`` and names the obstacle and the key; the lines come from
:class:`~ccbf_manip.io.toml_locator.TomlLocator`.
"""

from __future__ import annotations

import re
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

from ..exceptions import ObstacleError, SceneFormatError
from ..scene.poses import as_se3
from ..scene.scene import READERS, Scene
from ..scene.schema import COMMON_KEYS
from ..scene.shapes import OBSTACLE_TYPES, Obstacle
from .toml_locator import TomlLocator

try:  # Python >= 3.11
    import tomllib
except ModuleNotFoundError:  # pragma: no cover - Python 3.10
    import tomli as tomllib

__all__ = ["load_scene", "read_toml", "scene_from_dict", "scene_from_toml_data", "type_name"]

# dataclass field -> TOML key (for ObstacleError.field)
_FIELD_KEYS = {"pose": "position"}


def type_name(value: Any) -> str:
    """The TOML name of a parsed value's type (``integer``, ``float``, ``string``, ``array``, ...)."""
    if isinstance(value, bool):
        return "boolean"
    return {int: "integer", float: "float", str: "string", list: "array", dict: "table"}.get(
        type(value), type(value).__name__
    )


def _parse_obstacle(
    entry: Any,
    index: int,
    *,
    base_dir: Path | None,
    error: Callable[..., SceneFormatError],
) -> Obstacle:
    label = f"#{index + 1}"
    if not isinstance(entry, Mapping):
        raise error(f"obstacle {label}: entry must be a table, got {type_name(entry)}", index)
    name = entry.get("name")
    if isinstance(name, str) and name:
        label = f"'{name}' (entry #{index + 1})"
    who = name if isinstance(name, str) and name else f"#{index + 1}"

    def fail(key: str | None, msg: str) -> SceneFormatError:
        return error(f"obstacle {label}: {msg}", index, key=key, obstacle=who)

    for key in ("type", "name"):
        if key not in entry:
            raise fail(key, f"missing required key '{key}'")
        ok, desc = COMMON_KEYS[key]
        if not ok(entry[key]):
            raise fail(key, f"key '{key}' must be {desc}, got {type_name(entry[key])} {entry[key]!r}")
    if not entry["name"].strip():
        raise fail("name", "key 'name' must be a non-empty string")
    kind = entry["type"]
    if kind not in OBSTACLE_TYPES:
        raise fail("type", f"unknown type {kind!r}; expected one of {sorted(OBSTACLE_TYPES)}")
    cls = OBSTACLE_TYPES[kind]
    schema = cls.schema()
    for key in entry:
        if key not in schema:
            raise fail(
                str(key),
                f"unknown key '{key}' for type '{kind}'; allowed keys: {sorted(schema)}",
            )
    for key in cls.required_keys:
        if key not in entry:
            raise fail(key, f"missing required key '{key}' for type '{kind}'")
    problem = cls.check_entry(entry)
    if problem is not None:
        raise fail(*problem)
    for key, value in entry.items():
        ok, desc = schema[key]
        if not ok(value):
            raise fail(key, f"key '{key}' must be {desc}, got {type_name(value)} {value!r}")

    rot_keys = [k for k in ("rpy", "quaternion") if k in entry]
    if len(rot_keys) > 1:
        raise fail(rot_keys[1], "give at most one of 'rpy' and 'quaternion'")
    pose_spec = {k: entry[k] for k in ("position", "rpy", "quaternion") if k in entry}
    try:
        pose = as_se3(pose_spec, what="pose")
    except ValueError as exc:
        msg = str(exc)
        bad = next((k for k in ("quaternion", "rpy", "position") if k in msg and k in entry), None)
        if bad is None:
            bad = rot_keys[0] if (rot_keys and "rotation" in msg) else "position"
        raise fail(bad, msg) from None

    common: dict[str, Any] = {"pose": pose}
    if "color" in entry:
        common["color"] = tuple(entry["color"])
    if "velocity" in entry:
        common["velocity"] = entry["velocity"]
    try:
        return cls.from_entry(entry, base_dir=base_dir, **common)
    except ObstacleError as exc:
        key = _FIELD_KEYS.get(exc.field, exc.field)
        raise fail(key, str(exc).split(": ", 1)[-1]) from None


def _scene_from_data(
    data: Any,
    *,
    base_dir: Path | None,
    path: Path | None = None,
    locate: Callable[[int | None, str | None], int | None] | None = None,
) -> Scene:
    def error(msg: str, index: int | None, *, key: str | None = None, obstacle: str | None = None) -> SceneFormatError:
        line = locate(index, key) if locate is not None else None
        prefix = ""
        if path is not None:
            prefix = f"{path}, line {line}: " if line is not None else f"{path}: "
        return SceneFormatError(prefix + msg, path=path, line=line, obstacle=obstacle, key=key)

    if not isinstance(data, Mapping):
        raise error(f"scene data must be a table/dict, got {type_name(data)}", None)
    entries = data.get("obstacle", [])
    if not isinstance(entries, list):
        raise error(
            f"'obstacle' must be an array of tables (write each obstacle as [[obstacle]]), got {type_name(entries)}",
            None,
            key="obstacle",
        )
    scene = Scene()
    for index, entry in enumerate(entries):
        obst = _parse_obstacle(entry, index, base_dir=base_dir, error=error)
        if obst.name in scene:
            raise error(
                f"obstacle '{obst.name}' (entry #{index + 1}): duplicate name",
                index,
                key="name",
                obstacle=obst.name,
            )
        scene.add(obst)
    return scene


def scene_from_dict(data: Mapping[str, Any], *, base_dir: str | Path | None = None) -> Scene:
    """Build a scene from ``{"obstacle": [entry, ...], ...}`` (what :meth:`Scene.from_dict` calls).

    Other top-level keys are ignored. Relative mesh paths are resolved against ``base_dir``
    (default: the current directory). Errors raise :class:`SceneFormatError` (no line information).
    """
    return _scene_from_data(data, base_dir=None if base_dir is None else Path(base_dir))


def read_toml(path: Path) -> tuple[str, dict[str, Any]]:
    """The text and the parsed table of a TOML file.

    Raises:
        FileNotFoundError:
            If the file does not exist.
        SceneFormatError:
            On a TOML syntax error, with the file and the line ``tomllib`` reports.
    """
    text = path.read_text(encoding="utf-8")
    try:
        return text, tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        msg = str(exc)
        m = re.search(r"line (\d+)", msg)
        line = int(m.group(1)) if m else getattr(exc, "lineno", None)
        prefix = f"{path}, line {line}" if line is not None else f"{path}"
        raise SceneFormatError(f"{prefix}: invalid TOML syntax: {msg}", path=path, line=line) from exc


def scene_from_toml_data(data: Mapping[str, Any], *, text: str, path: Path) -> Scene:
    """The scene of an already parsed TOML file (``text`` is its source, for line numbers)."""
    entries = data.get("obstacle", [])
    n = len(entries) if isinstance(entries, list) else -1
    locate = TomlLocator(text, n)
    return _scene_from_data(data, base_dir=path.parent, path=path, locate=locate)


def load_scene(path: str | Path) -> Scene:
    """Load the ``[[obstacle]]`` entries of a TOML file (what :meth:`Scene.from_file` calls).

    Raises:
        FileNotFoundError:
            If the file does not exist.
        SceneFormatError:
            TOML syntax errors and invalid obstacle entries, with file and line.
    """
    path = Path(path)
    text, data = read_toml(path)
    return scene_from_toml_data(data, text=text, path=path)


READERS.update(from_dict=scene_from_dict, from_file=load_scene)
