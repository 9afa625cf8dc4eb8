"""The filter's per-step arithmetic on its few rows: N, T = ΩN, T̂ and the slack Cx − l.

:class:`NumpyArith` is the reference; :class:`CompiledArith` runs the same in
``ccbf_manip_native.unit_rows`` / ``.row_slack`` (native/fold.cpp): one call each instead of
five NumPy calls (~2-3 µs apiece for n = 7 on the shared machine) for the rows and two plus a
``tolist`` for the slack. Each is compared with the reference on first use (1e-12 relative); a
mismatch or an exception warns once and the reference answers from then on
(:class:`~ccbf_manip.fold.FirstUseChecks`).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from ..first_use import FirstUseChecks
from ..fold import compiled_functions

__all__ = ["CompiledArith", "NumpyArith", "choose_arith", "slack_at", "unit_rows_at"]


def unit_rows_at(grad: np.ndarray, gnorm: float, omega: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, float]:
    """(N, T, T̂, ‖T‖) with N = ∇D/‖∇D‖ (``gnorm`` = ‖∇D‖), T = ΩN and T̂ = T/‖T‖ (NumPy)."""
    N = grad / gnorm
    T = omega @ N
    tnorm = math.sqrt(float(T @ T))
    with np.errstate(divide="ignore", invalid="ignore"):  # T = 0 (odd n): T̂ is not used
        return N, T, T / tnorm, tnorm


def slack_at(C: np.ndarray, x: np.ndarray, lower: np.ndarray) -> list[float]:
    """Cx − l as Python floats (NumPy)."""
    return (C @ x - lower).tolist()


class NumpyArith:
    """The reference (NumPy)."""

    compiled = False

    def unit_rows(
        self, grad: np.ndarray, gnorm: float, omega: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, float]:
        """(N, T, T̂, ‖T‖) with N = ∇D/‖∇D‖ (``gnorm`` = ‖∇D‖), T = ΩN and T̂ = T/‖T‖."""
        return unit_rows_at(grad, gnorm, omega)

    def slack(self, C: np.ndarray, x: np.ndarray, lower: np.ndarray) -> list[float]:
        """Cx − l as Python floats."""
        return slack_at(C, x, lower)


class CompiledArith(FirstUseChecks, NumpyArith):
    """The compiled twin of :class:`NumpyArith`, each function checked on first use."""

    compiled = True
    user = "the filter computes its rows"

    def __init__(self, unit_rows: Any, row_slack: Any) -> None:
        super().__init__(("unit_rows", "row_slack"))
        self._unit_rows = unit_rows
        self._row_slack = row_slack

    def unit_rows(
        self, grad: np.ndarray, gnorm: float, omega: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, float]:
        """:meth:`NumpyArith.unit_rows` in one compiled call."""
        return self._checked("unit_rows", self._compiled_unit_rows, unit_rows_at, _same_unit_rows, grad, gnorm, omega)

    def slack(self, C: np.ndarray, x: np.ndarray, lower: np.ndarray) -> list[float]:
        """:meth:`NumpyArith.slack` in one compiled call."""
        return self._checked("row_slack", self._compiled_slack, slack_at, _same_slack, C, x, lower)

    def _compiled_unit_rows(
        self, grad: np.ndarray, gnorm: float, omega: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, float]:
        n = grad.size
        N, T, T_hat = np.empty(n), np.empty(n), np.empty(n)
        tnorm = float(self._unit_rows(grad, float(gnorm), np.ascontiguousarray(omega, dtype=float), N, T, T_hat))
        return N, T, T_hat, tnorm

    def _compiled_slack(self, C: np.ndarray, x: np.ndarray, lower: np.ndarray) -> list[float]:
        return self._row_slack(C, np.ascontiguousarray(x, dtype=float), lower)


def _same_unit_rows(out: tuple[Any, ...], ref: tuple[Any, ...], *_: Any) -> bool:
    return all(np.allclose(a, b, rtol=1e-12, atol=1e-15, equal_nan=True) for a, b in zip(out[:3], ref[:3])) and abs(
        out[3] - ref[3]
    ) <= 1e-12 * max(1.0, ref[3])


def _same_slack(out: list[float], ref: list[float], C: np.ndarray, x: np.ndarray, lower: np.ndarray) -> bool:
    scale = float(np.abs(C).max(initial=0.0)) * float(np.abs(x).max(initial=0.0))
    return bool(np.allclose(out, ref, rtol=1e-12, atol=1e-12 * scale, equal_nan=True))


def choose_arith(*, compiled: bool | None = None) -> NumpyArith:
    """The arithmetic strategy: compiled when available (``compiled=None``) or as asked (``True`` raises if absent)."""
    functions = compiled_functions(("unit_rows", "row_slack"), compiled=compiled, what="filter arithmetic")
    return NumpyArith() if functions is None else CompiledArith(*functions)
