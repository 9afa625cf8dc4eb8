"""The fold of the terms into D(q): the softmin of the F_i, and ∇D, ∂D/∂t from the computed rows.

Two strategies with one interface, as the collision kernels have (:mod:`.terms.kernels`):
:class:`NumpyFold` (the reference) and :class:`CompiledFold`, ``ccbf_manip_native.softmin`` and
``ccbf_manip_native.weighted_rows`` (native/fold.cpp): two calls writing into arrays allocated
here instead of ~9 NumPy calls per step. The first result of each compiled function is compared
with the reference (1e-12 relative); a mismatch or an exception warns once
(:class:`~ccbf_manip.exceptions.PerformanceWarning`) and the reference answers from then on.
A module without the two functions (an older build), or ``CCBF_MANIP_COMPILED=0``, gives the
reference. The math is in docs/terms.md; the measurement in docs/performance.md.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from .compiled import compiled_attribute
from .first_use import FirstUseChecks

__all__ = [
    "FOLD_ABI",
    "CompiledFold",
    "FirstUseChecks",
    "NumpyFold",
    "choose_fold",
    "compiled_functions",
    "softmin_at",
    "weighted_rows_at",
]

#: the interface of the compiled fold this module calls; ``ccbf_manip_native.FOLD_ABI`` must equal it
FOLD_ABI = 1


def softmin_at(g: np.ndarray, h: float, gmin: float) -> tuple[float, np.ndarray]:
    """Averaged softmin of a float array whose minimum ``gmin`` is known, and its weights (NumPy).

    softmin_h(g) = g_min − h ln( (1/m) Σₖ exp(−(gₖ − g_min)/h) ); the weights are
    ∂softmin/∂g_k (the softmax, summing to 1).
    """
    # in place: one temporary instead of four (m = 4858 rows: 39 → 27 µs)
    e = np.subtract(g, gmin)
    e *= -1.0 / h
    np.exp(e, out=e)
    s = float(e.sum())
    e /= s
    return gmin - h * math.log(s / g.size), e


def weighted_rows_at(
    w: np.ndarray, row_index: np.ndarray, rows: np.ndarray, times: np.ndarray | None
) -> tuple[np.ndarray, float]:
    """(Σ_j w[row_index_j] rows_j, Σ_j w[row_index_j] times_j) (NumPy); ``times`` None: 0."""
    w_rows = w[row_index]
    return w_rows @ rows, (0.0 if times is None else float(w_rows @ times))


class NumpyFold:
    """The reference fold (NumPy)."""

    compiled = False

    def softmin(self, g: np.ndarray, h: float, gmin: float) -> tuple[float, np.ndarray]:
        """(softmin_h(g), weights) of a float array whose minimum is ``gmin``."""
        return softmin_at(g, h, gmin)

    def gradient(
        self, w: np.ndarray, row_index: np.ndarray, rows: np.ndarray, times: np.ndarray | None
    ) -> tuple[np.ndarray, float]:
        """(∇D, ∂D/∂t) = (Σ_j w[row_index_j] rows_j, Σ_j w[row_index_j] times_j); ``times`` None: 0."""
        return weighted_rows_at(w, row_index, rows, times)


class CompiledFold(FirstUseChecks, NumpyFold):
    """The compiled fold; each function is checked against :class:`NumpyFold` on first use."""

    compiled = True
    user = "the distance field folds its terms"

    def __init__(self, softmin: Any, weighted_rows: Any) -> None:
        super().__init__(("softmin", "weighted_rows"))
        self._softmin = softmin
        self._weighted_rows = weighted_rows

    def softmin(self, g: np.ndarray, h: float, gmin: float) -> tuple[float, np.ndarray]:
        """:meth:`NumpyFold.softmin` in one compiled call."""
        return self._checked("softmin", self._compiled_softmin, softmin_at, _same_softmin, g, h, gmin)

    def gradient(
        self, w: np.ndarray, row_index: np.ndarray, rows: np.ndarray, times: np.ndarray | None
    ) -> tuple[np.ndarray, float]:
        """:meth:`NumpyFold.gradient` in one compiled call."""
        return self._checked(
            "weighted_rows", self._compiled_gradient, weighted_rows_at, _same_gradient, w, row_index, rows, times
        )

    def _compiled_softmin(self, g: np.ndarray, h: float, gmin: float) -> tuple[float, np.ndarray]:
        g = np.ascontiguousarray(g, dtype=float)
        w = np.empty(g.size)
        return float(self._softmin(g, float(h), float(gmin), w)), w

    def _compiled_gradient(
        self, w: np.ndarray, row_index: np.ndarray, rows: np.ndarray, times: np.ndarray | None
    ) -> tuple[np.ndarray, float]:
        rows = np.ascontiguousarray(rows, dtype=float)
        index = np.ascontiguousarray(row_index, dtype=np.int64)
        if times is not None:
            times = np.ascontiguousarray(times, dtype=float)
        grad = np.empty(rows.shape[1])
        return grad, float(self._weighted_rows(w, index, rows, times, grad))


def _same_softmin(out: tuple[float, np.ndarray], ref: tuple[float, np.ndarray], *_: Any) -> bool:
    (s, w), (ref_s, ref_w) = out, ref
    return (abs(s - ref_s) <= 1e-12 * max(1.0, abs(ref_s)) or (math.isnan(s) and math.isnan(ref_s))) and bool(
        np.allclose(w, ref_w, rtol=1e-12, atol=1e-300, equal_nan=True)
    )


def _same_gradient(
    out: tuple[np.ndarray, float],
    ref: tuple[np.ndarray, float],
    w: np.ndarray,
    row_index: np.ndarray,
    rows: np.ndarray,
    times: np.ndarray | None,
) -> bool:
    (grad, rate), (ref_grad, ref_rate) = out, ref
    scale = float(np.abs(rows).max(initial=0.0))
    rate_scale = 0.0 if times is None else float(np.abs(times).max(initial=0.0))
    return bool(np.allclose(grad, ref_grad, rtol=1e-12, atol=1e-12 * scale, equal_nan=True)) and (
        abs(rate - ref_rate) <= 1e-12 * max(rate_scale, abs(ref_rate)) or (math.isnan(rate) and math.isnan(ref_rate))
    )


def compiled_functions(names: tuple[str, ...], *, compiled: bool | None, what: str) -> tuple[Any, ...] | None:
    """The compiled functions ``names`` of native/fold.cpp, or None for the NumPy reference.

    ``compiled=None``: the compiled ones when available (``FOLD_ABI`` equal, every name present);
    ``True``: them, raising :class:`RuntimeError` naming ``what`` when they are not available;
    ``False``: None.
    """
    functions = tuple(compiled_attribute(name) for name in names)
    abi = compiled_attribute("FOLD_ABI")
    available = abi == FOLD_ABI and all(callable(f) for f in functions)
    if compiled and not available:
        raise RuntimeError(
            f"the compiled {what} is not available (ccbf_manip_native FOLD_ABI {abi}, this ccbf_manip needs "
            f"{FOLD_ABI} and {', '.join(names)})"
        )
    return functions if (available if compiled is None else compiled) else None


def choose_fold(*, compiled: bool | None = None) -> NumpyFold:
    """The fold strategy: compiled when available (``compiled=None``) or as asked.

    ``compiled=True`` raises :class:`RuntimeError` when the compiled fold is not available.
    """
    functions = compiled_functions(("softmin", "weighted_rows"), compiled=compiled, what="fold")
    return NumpyFold() if functions is None else CompiledFold(*functions)
