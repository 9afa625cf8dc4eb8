"""Optional dependencies: import one, or say which extra installs it.

The core (robots, terms, field, filter) needs only the packages of ``[project] dependencies``;
applications need more (``pip install "ccbf-manip[viewer]"``, ``[plots]``, ``[escape]``,
``[all]``). Each application module calls :func:`require` before importing such a package,
so a missing one is an :class:`MissingExtraError` that names the extra, not a bare
``ModuleNotFoundError`` from deep inside.
"""

from __future__ import annotations

import importlib
from types import ModuleType

__all__ = ["MissingExtraError", "require"]


class MissingExtraError(ModuleNotFoundError):
    """An optional dependency is not installed; the message names the extra that installs it."""


def require(module: str, *, extra: str, needed_by: str) -> ModuleType:
    """Import ``module`` (an optional dependency of ``needed_by``) or raise :class:`MissingExtraError`.

    Only the absence of ``module`` itself is translated; an error raised while it imports (one
    of *its* dependencies is broken) propagates unchanged.
    """
    try:
        return importlib.import_module(module)
    except ModuleNotFoundError as exc:
        top = module.partition(".")[0]
        if exc.name not in (module, top):
            raise
        raise MissingExtraError(
            f"{needed_by} needs {top}, which is not installed: pip install 'ccbf-manip[{extra}]' "
            "(or 'ccbf-manip[all]')",
            name=top,
        ) from exc
