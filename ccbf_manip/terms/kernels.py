"""One kernel strategy per pairs term: how Coal is queried and read, and how bounds and rows are computed.

:class:`PythonKernel` is the reference (Pinocchio/Coal bindings and NumPy); :class:`CompiledKernel`
runs the same operations in ``ccbf_manip_native`` and checks each of them against the reference
the first time its output is used. A mismatch or an exception makes it warn once
(:class:`~ccbf_manip.exceptions.PerformanceWarning`) and hand its term a :class:`PythonKernel`
for good. :func:`choose_kernel` is the one place that picks. Design and measurements: docs/terms.md.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Callable
from typing import Any

import numpy as np
import pinocchio as pin

from ..exceptions import PerformanceWarning
from . import coal_results as native
from ._common import LIFT_POWER, ValueMap, _cross
from .culling import SEEDS, CapsuleBounds, staged_query

__all__ = ["CompiledKernel", "PythonKernel", "choose_kernel", "reference_pair_rows"]

#: the compiled kernels, by the name a first-use check and a warning use
KERNELS = ("query", "read", "lower_bounds", "culled_query", "pair_rows")

Query = Callable[[np.ndarray], np.ndarray]


def reference_pair_rows(
    J: np.ndarray, pts: np.ndarray, d: np.ndarray, masks: np.ndarray, coincident: float
) -> tuple[int, np.ndarray, np.ndarray, float, float]:
    """(status, rows, n, max |‖n‖ − 1|, max |‖n‖ − 1|·|d|) of ∇d rows from witnesses ``pts`` = [p₁; p₂].

    n = (p₂ − p₁)/d and row = ([n; p₁ × n]ᵀ J) ⊙ mask; status 1 when some |d| < ``coincident``
    (Coal's normal needed), 2 when a value is not finite, 0 otherwise. The NumPy reference of
    ``ccbf_manip_native.pair_rows``.
    """
    k = d.size
    if not bool((np.abs(d) >= coincident).all()):
        return 1, np.zeros((0, J.shape[1])), np.zeros((0, 3)), 0.0, 0.0
    p1 = pts[:k]
    n = (pts[k:] - p1) / d[:, None]
    rows = (np.concatenate((n, _cross(p1, n)), axis=1) @ J) * masks
    err = np.abs(np.sqrt((n * n).sum(axis=1)) - 1.0)
    finite = bool(np.isfinite(err).all() and np.isfinite(p1).all())
    e, g = (float(err.max()), float((err * np.abs(d)).max())) if k else (0.0, 0.0)
    return (0 if finite else 2), rows, n, e, g


class PythonKernel:
    """The reference strategy: Pinocchio/Coal through their Python bindings, bounds in NumPy.

    Args:
        geometry_model: The pairs' geometry model.
        geometry_data: Its data (placements updated by the caller before each query).
    """

    compiled = False

    def __init__(self, geometry_model: pin.GeometryModel, geometry_data: pin.GeometryData) -> None:
        self.geometry_model = geometry_model
        self.geometry_data = geometry_data
        #: the pairs' ``coal.DistanceResult`` objects (Coal writes every query into them)
        self.results = list(geometry_data.distanceResults)
        self.n_pairs = len(self.results)
        self.all_pairs = np.arange(self.n_pairs, dtype=np.int64)
        self._all_active = True

    def query(self, idx: np.ndarray | None = None) -> np.ndarray:
        """Signed distances of the pairs ``idx`` (``None``: all); a failed pair reports ≥ 1e300 or NaN."""
        gd = self.geometry_data
        if idx is None:
            if not self._all_active:
                for k in range(self.n_pairs):
                    gd.activateCollisionPair(k)
                self._all_active = True
            if self.n_pairs:
                pin.computeDistances(self.geometry_model, gd)
            return np.fromiter((r.min_distance for r in self.results), float, self.n_pairs)
        gd.deactivateAllCollisionPairs()
        self._all_active = False
        activate = gd.activateCollisionPair
        sel = idx.tolist()
        # (de)activating pairs and one computeDistances beat one pinocchio.computeDistance call
        # per pair (A/B in one process: K = 100 obstacles 712 vs 743 µs, K = 300 1454 vs 1558 µs)
        for k in sel:
            activate(k)
        pin.computeDistances(self.geometry_model, gd)
        res = self.results
        return np.fromiter((res[k].min_distance for k in sel), float, len(sel))

    def query_all(self) -> tuple[np.ndarray, float, float]:
        """(d, min d, max |d|) of every pair: :meth:`query` and the two reductions (NaN if a d is NaN)."""
        d = self.query(None)
        if not d.size:
            return d, math.inf, 0.0
        return d, float(d.min()), float(np.abs(d).max())

    def witnesses(self, idx: np.ndarray, *, normals: bool) -> tuple[np.ndarray, np.ndarray | None]:
        """Witness points [p₁; p₂] (2k × 3) and, if ``normals``, Coal's normals (k × 3) of ``idx``."""
        sel = [self.results[k] for k in idx.tolist()]
        pts = np.array([r.getNearestPoint1() for r in sel] + [r.getNearestPoint2() for r in sel]).reshape(-1, 3)
        n = np.array([r.normal for r in sel]).reshape(-1, 3) if normals else None
        return pts, n

    def refresh(self, idx: np.ndarray) -> None:
        """Take over results re-queried outside :meth:`query` (nothing to do: they are read live)."""

    def lower_bounds(self, state: Any, bounds: CapsuleBounds) -> np.ndarray:
        """Culling lower bounds d̲ ≤ d of every pair (NumPy)."""
        return bounds.numpy(state)

    def culled_query(
        self, state: Any, bounds: CapsuleBounds, to_values: ValueMap, bound: float, slack: float, query: Query
    ) -> tuple[np.ndarray, np.ndarray, int]:
        """(d, computed, pairs queried) of the staged culled query, ``query`` giving checked distances."""
        d, computed = staged_query(self.lower_bounds(state, bounds), to_values, bound, slack, query)
        return d, computed, int(computed.sum())

    def pair_rows(
        self, data: pin.Data, idx: np.ndarray, d: np.ndarray, masks: np.ndarray, coincident: float
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, float, float] | None:
        """No separate fast path here: ``None`` sends the caller to the general (reference) path."""
        return None


class CompiledKernel(PythonKernel):
    """The same operations in ``ccbf_manip_native``, each checked on first use (module doc).

    Args:
        geometry_model: The pairs' geometry model.
        geometry_data: Its data.
        on_swap: Called with the :class:`PythonKernel` that replaces this one after a failed check.
    """

    compiled = True

    def __init__(
        self,
        geometry_model: pin.GeometryModel,
        geometry_data: pin.GeometryData,
        on_swap: Callable[[PythonKernel], None] | None = None,
    ) -> None:
        super().__init__(geometry_model, geometry_data)
        #: the (P × 10) result table [d, p₁, p₂, n] the compiled query writes
        self.table = np.full((self.n_pairs, native.COLUMNS), np.nan)
        self.unchecked = set(KERNELS)
        #: why this kernel handed over to the Python one (``None``: it did not)
        self.swapped: str | None = None
        self._on_swap = on_swap
        self._python: PythonKernel | None = None
        #: the query that also returns min d and max |d| (absent from older builds)
        self._query_distances = native.compiled_attribute("query_distances")

    # ------------------------------------------------------------------ checks and the swap
    @property
    def python(self) -> PythonKernel:
        """The reference on the same geometry data (built on first need)."""
        if self._python is None:
            self._python = PythonKernel(self.geometry_model, self.geometry_data)
        return self._python

    def _swap(self, what: str, why: str) -> PythonKernel:
        """Warn once, hand the term the Python kernel, and return it (for the current call)."""
        if self.swapped is None:
            self.swapped = f"{what}: {why}"
            warnings.warn(
                f"ccbf_manip_native.{what} {why}: this collision-pair term uses the Python path from now on "
                "(same results, slower)",
                PerformanceWarning,
                stacklevel=4,
            )
            if self._on_swap is not None:
                self._on_swap(self.python)
        return self.python

    def _mismatch(self, what: str) -> PythonKernel:
        return self._swap(
            what,
            "returned other results than its Python reference (a build that does not match the installed libraries?)",
        )

    def _raised(self, what: str, exc: Exception) -> PythonKernel:
        return self._swap(what, f"raised {type(exc).__name__}: {exc}")

    # ------------------------------------------------------------------ kernels
    def query(self, idx: np.ndarray | None = None) -> np.ndarray:
        """:meth:`PythonKernel.query` in one compiled call; the first is checked field by field."""
        if self.swapped:
            return self.python.query(idx)
        sel = self.all_pairs if idx is None else np.ascontiguousarray(idx, dtype=np.int64)
        try:
            native.query(self.geometry_model, self.geometry_data, sel, self.table)
        except Exception as exc:
            return self._raised("query", exc).query(idx)
        if "query" in self.unchecked:
            self.unchecked.discard("query")
            if not np.array_equal(self.table[sel], native.bindings_table(self.results, sel), equal_nan=True):
                return self._mismatch("query").query(idx)  # this table cannot be trusted either
        return self.table[:, 0].copy() if idx is None else self.table[sel, 0]

    def query_all(self) -> tuple[np.ndarray, float, float]:
        """:meth:`PythonKernel.query_all` in one compiled call (``query_distances``).

        Until the compiled query has passed its first-use check, and with a module without
        ``query_distances`` (an older build), :meth:`query` and NumPy answer.
        """
        query_distances = self._query_distances
        if self.swapped or query_distances is None or "query" in self.unchecked or not self.n_pairs:
            return super().query_all()
        d = np.empty(self.n_pairs)
        try:
            low, high = query_distances(self.geometry_model, self.geometry_data, self.all_pairs, self.table, d)
        except Exception as exc:
            return self._raised("query_distances", exc).query_all()
        return d, float(low), float(high)

    def witnesses(self, idx: np.ndarray, *, normals: bool) -> tuple[np.ndarray, np.ndarray | None]:
        """Witness points and normals: a gather from the table of the last queries."""
        if self.swapped:
            return self.python.witnesses(idx, normals=normals)
        rows = self.table[idx]
        return np.concatenate((rows[:, 1:4], rows[:, 4:7])), rows[:, 7:10]

    def refresh(self, idx: np.ndarray) -> None:
        """Copy results re-queried outside :meth:`query` (retries) into the table."""
        if self.swapped or not idx.size:
            return
        sel = np.ascontiguousarray(idx, dtype=np.int64)
        try:
            native.read(self.geometry_data, sel, self.table)
        except Exception as exc:
            self._raised("read", exc)
            return
        if "read" in self.unchecked:
            self.unchecked.discard("read")
            if not np.array_equal(self.table[sel], native.bindings_table(self.results, sel), equal_nan=True):
                self._mismatch("read")

    def lower_bounds(self, state: Any, bounds: CapsuleBounds) -> np.ndarray:
        """The bounds in one compiled pass; the first call is compared with NumPy (1e-12 m)."""
        if self.swapped:
            return self.python.lower_bounds(state, bounds)
        out = np.empty(bounds.n_pairs)
        try:
            native.lower_bounds(state.data, bounds.pack, out)
        except Exception as exc:
            return self._raised("lower_bounds", exc).lower_bounds(state, bounds)
        if "lower_bounds" in self.unchecked:
            self.unchecked.discard("lower_bounds")
            ref = bounds.numpy(state)
            # both ≤ 1e-12 m apart, far inside BOUND_SLACK = 1e-9 m (docs/terms.md)
            if not np.allclose(out, ref, rtol=0.0, atol=1e-12):
                self._mismatch("lower_bounds")
                return ref
        return out

    def culled_query(
        self, state: Any, bounds: CapsuleBounds, to_values: ValueMap, bound: float, slack: float, query: Query
    ) -> tuple[np.ndarray, np.ndarray, int]:
        """The staged culled query in one compiled call; the first is replayed by the reference.

        A failed Coal query stops the compiled call; the staged path then runs with ``query``,
        which retries it (not a kernel failure).
        """
        if self.swapped:
            return self.python.culled_query(state, bounds, to_values, bound, slack, query)
        if "lower_bounds" in self.unchecked:  # the compiled call computes them inside: check them first
            self.lower_bounds(state, bounds)
            if self.swapped:
                return self.python.culled_query(state, bounds, to_values, bound, slack, query)
        n = bounds.n_pairs
        d, computed = np.empty(n), np.empty(n, dtype=bool)
        vm = to_values
        try:
            n_queried, failed = native.culled_query(
                self.geometry_model, self.geometry_data, state.data, bounds.pack, vm.squared, vm.scale, vm.factor,
                vm.lift, vm.peak, float(LIFT_POWER), bound, slack, SEEDS, d, computed, self.table,
            )  # fmt: skip
        except Exception as exc:
            return self._raised("culled_query", exc).culled_query(state, bounds, to_values, bound, slack, query)
        if failed:
            return super().culled_query(state, bounds, to_values, bound, slack, query)
        if "culled_query" in self.unchecked:
            self.unchecked.discard("culled_query")
            if not self._replay(state, bounds, to_values, bound, slack, d, computed, n_queried):
                # the reference (same pairs, same geometry data) answers this call
                return self._mismatch("culled_query").culled_query(state, bounds, to_values, bound, slack, query)
        return d, computed, n_queried

    def _replay(self, state: Any, bounds: CapsuleBounds, to_values: ValueMap, bound: float, slack: float,
                d: np.ndarray, computed: np.ndarray, n_queried: int) -> bool:  # fmt: skip
        """Whether the staged reference, on NumPy bounds and the distances Coal stored, picks the same pairs."""
        results = self.results

        def stored(idx: np.ndarray) -> np.ndarray:
            return np.fromiter((results[k].min_distance for k in idx.tolist()), float, idx.size)

        lower = bounds.numpy(state)
        ref_d, ref_computed = staged_query(lower, to_values, bound, slack, stored)
        sel = np.flatnonzero(computed).astype(np.int64)
        return (
            np.array_equal(computed, ref_computed)
            and n_queried == sel.size
            and np.array_equal(d[sel], ref_d[sel], equal_nan=True)
            and np.allclose(d[~computed], lower[~computed], rtol=0.0, atol=1e-12)
            and np.array_equal(self.table[sel], native.bindings_table(results, sel), equal_nan=True)
        )

    def pair_rows(
        self, data: pin.Data, idx: np.ndarray, d: np.ndarray, masks: np.ndarray, coincident: float
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, float, float] | None:
        """(rows, n, pts, max |‖n‖ − 1|, max gap) in one compiled pass, or ``None`` (general path).

        ``None`` also when a row is (nearly) touching or not finite (status 1, 2). The first
        rows it gives are compared with :func:`reference_pair_rows` (rows to 1e-12 relative).
        """
        if self.swapped:
            return None
        k = idx.size
        rows = np.empty((k, masks.shape[1]))
        n, pts = np.empty((k, 3)), np.empty((2 * k, 3))
        try:
            status, err, gap = native.pair_rows(data, self.table, idx, d, masks, coincident, rows, n, pts)
        except Exception as exc:
            self._raised("pair_rows", exc)
            return None
        if status != 0:
            return None
        if "pair_rows" in self.unchecked:
            self.unchecked.discard("pair_rows")
            ref_pts, _ = self.python.witnesses(idx, normals=False)
            s, ref_rows, ref_n, ref_err, ref_gap = reference_pair_rows(data.J, ref_pts, d, masks[idx], coincident)
            scale = float(np.abs(ref_rows).max()) if ref_rows.size else 0.0
            same = (
                s == 0
                and np.array_equal(pts, ref_pts)
                and np.allclose(rows, ref_rows, rtol=1e-12, atol=1e-14 * scale)
                and np.allclose(n, ref_n, rtol=0.0, atol=1e-15)
                and abs(err - ref_err) <= 1e-15
                and abs(gap - ref_gap) <= 1e-15
            )
            if not same:
                self._mismatch("pair_rows")
                return None
        return rows, n, pts, err, gap


def choose_kernel(
    geometry_model: pin.GeometryModel,
    geometry_data: pin.GeometryData,
    *,
    compiled: bool | None = None,
    on_swap: Callable[[PythonKernel], None] | None = None,
) -> PythonKernel:
    """The kernel strategy of one pairs term: compiled when available (``compiled=None``) or as asked.

    ``compiled=True`` raises :class:`RuntimeError` naming why when the compiled part cannot be used.
    """
    if compiled is None:
        compiled = native.has_kernel()
    if compiled and not native.has_kernel():
        raise RuntimeError(f"the compiled Coal kernels are not available: {native.compiled_status()}")
    if compiled:
        return CompiledKernel(geometry_model, geometry_data, on_swap)
    return PythonKernel(geometry_model, geometry_data)
