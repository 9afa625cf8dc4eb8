"""The vocabulary of obstacle file schemas: type checks of parsed TOML / dict values.

Each shape class in :mod:`ccbf_manip.scene.shapes` declares its keys with these
(``key_types``); :data:`COMMON_KEYS` are accepted by every obstacle entry.
:mod:`ccbf_manip.io.scene_file` runs the checks and reports the key and line of a failure.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

__all__ = ["COMMON_KEYS", "NUMBER", "PATH", "POINTS", "SCALE", "STRING", "KeyType", "is_number", "is_seq", "vector_of"]

#: A key's type check: (predicate on the parsed value, description for the error message).
KeyType = tuple[Callable[[Any], bool], str]


def is_number(value: Any) -> bool:
    """A real number (Python or NumPy), not a boolean."""
    return isinstance(value, (int, float, np.integer, np.floating)) and not isinstance(value, (bool, np.bool_))


def is_seq(value: Any) -> bool:
    """TOML array (list); tuples and 1-D/2-D arrays are accepted from dicts."""
    return isinstance(value, (list, tuple)) or (isinstance(value, np.ndarray) and value.ndim >= 1)


def vector_of(n: int) -> KeyType:
    """An array of ``n`` numbers."""
    return (lambda v: is_seq(v) and len(v) == n and all(is_number(x) for x in v), f"an array of {n} numbers")


NUMBER: KeyType = (is_number, "a number")
STRING: KeyType = (lambda v: isinstance(v, str), "a string")
PATH: KeyType = (lambda v: isinstance(v, (str, Path)), "a string")
#: An (N, 3) point set.
POINTS: KeyType = (
    lambda v: is_seq(v) and all(is_seq(p) and len(p) == 3 and all(is_number(x) for x in p) for p in v),
    "an array of [x, y, z] arrays",
)
#: A uniform or per-axis scale.
SCALE: KeyType = (
    lambda v: is_number(v) or (is_seq(v) and len(v) == 3 and all(is_number(x) for x in v)),
    "a number or an array of 3 numbers",
)

#: Keys every obstacle entry accepts (``type`` and ``name`` are required).
COMMON_KEYS: dict[str, KeyType] = {
    "type": STRING,
    "name": STRING,
    "position": vector_of(3),
    "rpy": vector_of(3),
    "quaternion": vector_of(4),
    "color": (
        lambda v: is_seq(v) and len(v) in (3, 4) and all(is_number(x) for x in v),
        "an array of 3 or 4 numbers",
    ),
    "velocity": (
        lambda v: is_seq(v) and len(v) in (3, 6) and all(is_number(x) for x in v),
        "an array of 3 or 6 numbers",
    ),
}
