"""Compiled functions checked against their NumPy reference on first use.

:class:`FirstUseChecks` is the bookkeeping the compiled strategies share (the fold,
:mod:`ccbf_manip.fold`; the filter's rows, :mod:`ccbf_manip.control.arith`; a point cloud's
voxels, :mod:`ccbf_manip.scene.cloud`): the first result of each compiled function is compared with
its reference; a mismatch or an exception warns once (:class:`~ccbf_manip.exceptions.PerformanceWarning`)
and the reference answers from then on.
"""

from __future__ import annotations

import warnings
from collections.abc import Callable
from typing import Any

from .exceptions import PerformanceWarning

__all__ = ["FirstUseChecks"]


class FirstUseChecks:
    """The bookkeeping of compiled functions checked against their reference on first use.

    ``unchecked`` holds the names not compared yet; after a mismatch or an exception
    :meth:`_swap` warns once and sets ``swapped`` (the reason), and the reference answers.
    """

    #: who falls back, for the warning (e.g. "the distance field folds its terms")
    user = "ccbf_manip"

    def __init__(self, names: tuple[str, ...]) -> None:
        #: compiled functions not compared with the reference yet
        self.unchecked = set(names)
        #: why the reference answers instead (None while the compiled functions do)
        self.swapped: str | None = None

    def _swap(self, what: str, why: str) -> None:
        if self.swapped is None:
            self.swapped = f"{what}: {why}"
            warnings.warn(
                f"ccbf_manip_native.{what} {why}: {self.user} with NumPy from now on (same results, slower)",
                PerformanceWarning,
                stacklevel=5,
            )

    def _checked(
        self,
        name: str,
        compiled: Callable[..., Any],
        reference: Callable[..., Any],
        agree: Callable[..., bool],
        *args: Any,
    ) -> Any:
        """``compiled(*args)``, compared with ``reference(*args)`` on its first use.

        ``agree(out, ref, *args)`` decides the comparison. After a mismatch, an exception, or an
        earlier swap of any function, the reference answers; it also answers, without a check,
        when ``compiled`` returns None (an input it declines).
        """
        if self.swapped:
            return reference(*args)
        try:
            out = compiled(*args)
        except Exception as exc:
            self._swap(name, f"raised {type(exc).__name__}: {exc}")
            return reference(*args)
        if out is None:
            return reference(*args)
        if name in self.unchecked:
            self.unchecked.discard(name)
            ref = reference(*args)
            if not agree(out, ref, *args):
                self._swap(name, "returned other results than its NumPy reference")
                return ref
        return out
