"""Shared helpers of the ``ccbf-manip`` subcommands (tables, number formats)."""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any


def _table(rows: Sequence[Sequence[Any]], header: Sequence[str]) -> str:
    cells = [[str(c) for c in header]] + [[str(c) for c in r] for r in rows]
    widths = [max(len(r[i]) for r in cells) for i in range(len(header))]
    lines = ["  ".join(c.ljust(w) for c, w in zip(r, widths)).rstrip() for r in cells]
    lines.insert(1, "  ".join("-" * w for w in widths))
    return "\n".join(lines)


def _fmt(v, spec=".3f") -> str:
    if v is None:
        return "—"
    if isinstance(v, float) and not math.isfinite(v):
        return "inf" if v > 0 else "—"
    return format(v, spec)


def _listed(items: Sequence[str], shown: int | None, sep: str = ", ") -> str:
    """The first ``shown`` items (all when None), and "..." if some were left out."""
    head = list(items[:shown])
    return sep.join(head) + (f"{sep}... {len(items) - len(head)} more" if len(head) < len(items) else "")
