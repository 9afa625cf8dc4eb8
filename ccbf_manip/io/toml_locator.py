r"""Line numbers for values of a parsed TOML file.

``tomllib`` gives no line numbers for parsed values, so they are recovered by a light scan of
the source text: the scanner tracks strings (basic/literal, single and multi-line), comments and
bracket depth so that only lines starting a top-level statement are considered; each
``[[obstacle]]`` header opens block *k* (the k-th entry of the parsed array), ``[obstacle.*]``
sub-tables continue it, any other table header closes it. A key's line is the first
``key = ...`` (or ``key.sub = ...``) statement inside the block; if the key is absent the
header line is reported. If the obstacles are written in a form the scanner does not map
one-to-one (e.g. an inline ``obstacle = [{...}, ...]`` array) the line of the ``obstacle`` key
is used.
"""

from __future__ import annotations

import re

__all__ = ["TomlLocator", "statement_lines"]

_HEADER_RE = re.compile(r"^\[\[?(?P<name>[^\[\]]*)\]\]?\s*(#.*)?$")
_KEY_RE = re.compile(r"""^(?:"(?P<dq>[^"]*)"|'(?P<sq>[^']*)'|(?P<bare>[A-Za-z0-9_-]+))\s*[=.]""")


def _normalise_table_name(name: str) -> tuple[str, ...]:
    parts = []
    for part in re.split(r"\.(?=(?:[^\"']|\"[^\"]*\"|'[^']*')*$)", name):
        part = part.strip()
        if len(part) >= 2 and part[0] == part[-1] and part[0] in "\"'":
            part = part[1:-1]
        parts.append(part)
    return tuple(parts)


def statement_lines(text: str) -> list[tuple[int, str]]:
    """(1-based line number, stripped text) of lines starting a top-level statement.

    Lines inside multi-line strings, multi-line arrays / inline tables, blank
    lines and comment-only lines are skipped.
    """
    out: list[tuple[int, str]] = []
    depth = 0
    ml: str | None = None  # '"""' or "'''" while inside a multi-line string
    for lineno, line in enumerate(text.splitlines(), start=1):
        if ml is None and depth == 0:
            stripped = line.strip()
            if stripped and not stripped.startswith("#"):
                out.append((lineno, stripped))
            if stripped.startswith("["):
                continue  # table header: no state to track
        j, n = 0, len(line)
        while j < n:
            if ml is not None:
                if ml == '"""' and line[j] == "\\":
                    j += 2
                    continue
                if line.startswith(ml, j):
                    j += 3
                    while j < n and line[j] == ml[0]:  # up to 2 quotes of content
                        j += 1
                    ml = None
                    continue
                j += 1
                continue
            c = line[j]
            if c == "#":
                break
            if line.startswith('"""', j) or line.startswith("'''", j):
                ml = line[j : j + 3]
                j += 3
                continue
            if c in "\"'":
                j += 1
                while j < n and line[j] != c:
                    if c == '"' and line[j] == "\\":
                        j += 1
                    j += 1
                j += 1
                continue
            if c in "[{":
                depth += 1
            elif c in "]}":
                depth = max(depth - 1, 0)
            j += 1
    return out


class TomlLocator:
    """Map (obstacle index, key) -> line number in the TOML source (see the module docstring).

    :meth:`table` does the same for the other tables (``[field]``, ``[controller]``, ...): the
    line of a key inside the first ``[section]`` header, else of the header itself.
    """

    def __init__(self, text: str, n_obstacles: int) -> None:
        self.blocks: list[tuple[int, dict[str, int]]] = []  # (header line, key -> line)
        self.tables: dict[tuple[str, ...], tuple[int, dict[str, int]]] = {}  # other tables, same
        self.root_line: int | None = None
        current: tuple[int, dict[str, int]] | None = None
        table: tuple[int, dict[str, int]] | None = None
        in_root = True
        for lineno, stmt in statement_lines(text):
            m = _HEADER_RE.match(stmt)
            if stmt.startswith("[") and m:
                parts = _normalise_table_name(m.group("name"))
                in_root = False
                if parts[0] == "obstacle" and self.root_line is None:
                    self.root_line = lineno
                table = None if parts[0] == "obstacle" else self.tables.setdefault(parts, (lineno, {}))
                if stmt.startswith("[[") and parts == ("obstacle",):
                    current = (lineno, {})
                    self.blocks.append(current)
                elif current is not None and parts[0] == "obstacle" and len(parts) > 1:
                    current[1].setdefault(parts[1], lineno)
                else:
                    current = None
                continue
            km = _KEY_RE.match(stmt)
            if not km:
                continue
            key = km.group("dq") or km.group("sq") or km.group("bare")
            if current is not None:
                current[1].setdefault(key, lineno)
            elif table is not None:
                table[1].setdefault(key, lineno)
            elif in_root and key == "obstacle" and self.root_line is None:
                self.root_line = lineno
        if len(self.blocks) != n_obstacles:
            self.blocks = []

    def __call__(self, index: int | None, key: str | None = None) -> int | None:
        """The line of entry ``index`` (its ``key`` if given), or of the table when unknown."""
        if index is None or not self.blocks:
            return self.root_line
        header, keys = self.blocks[index]
        if key is not None and key in keys:
            return keys[key]
        return header

    def table(self, section: str, key: str | None = None) -> int | None:
        """Line of ``key`` in the table ``[section]`` (of its header if the key is absent; ``None``: no such table)."""
        entry = self.tables.get((section,))
        if entry is None:
            return None
        header, keys = entry
        return keys.get(key, header) if key is not None else header
