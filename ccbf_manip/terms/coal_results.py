"""Coal results of many collision pairs as arrays (issue 10): one query, one table.

A :class:`~ccbf_manip.terms.collision.CollisionPairs` step asks Coal for a set of pairs (all of
them, or the ones culling keeps) and then needs, per pair, the signed distance d and, for the
rows of ∇D, the witness points p₁, p₂ and the normal n. Two interchangeable readers serve it:

* :class:`CompiledResults` — ``ccbf_manip_native`` (``native/coal_reader.cpp``, the
  optional ``ccbf-manip-native`` distribution, pinned to the libraries it was built against):
  one call runs ``pinocchio::computeDistance`` on each requested pair (the function
  ``pinocchio.computeDistances`` runs on every active pair, so the results are bitwise the
  same) and writes row ``pair`` of a (P × 10) table [d, p₁, p₂, n]; reading rows is a NumPy
  gather. The same module holds the kernels :func:`lower_bounds`, :func:`culled_query` and
  :func:`pair_rows`, each with a Python reference it is tested (and first checked) against.
* :class:`PythonResults` — the same through the Python bindings: (de)activate the pairs, one
  ``computeDistances``, d read pair by pair, witnesses by ``getNearestPoint1/2`` (~0.4 µs a
  call) for the rows that are asked for.

Measured (panda bench scene, 92 pairs, one process): query + all witnesses 50.4 µs compiled,
50.2 µs for ``computeDistances`` alone plus 57 µs to read the witnesses through Python.

The compiled reader is used only when its ``KERNEL_ABI`` is this module's and it was built
for the running Pinocchio and Coal versions (else the import warns once and says why), and
each instance checks its first query against the Python bindings (every field of every
queried pair, exactly); any mismatch makes it warn once and fall back to
:class:`PythonResults`. ``CCBF_MANIP_COMPILED=0`` in the environment forces the Python reader.
"""

from __future__ import annotations

import importlib
import os
import warnings
from typing import Any

import coal
import numpy as np
import pinocchio as pin

from ..exceptions import PerformanceWarning
from ._common import COAL_FAILED

__all__ = [
    "COLUMNS",
    "KERNEL_ABI",
    "CompiledResults",
    "PythonResults",
    "bindings_table",
    "compiled_status",
    "culled_query",
    "has_kernel",
    "lower_bounds",
    "make_results",
    "pair_rows",
    "warn_fallback",
]

#: table columns: d, p₁ (3), p₂ (3), n (3)
COLUMNS = 10


#: the kernel interface this module calls; ``ccbf_manip_native.KERNEL_ABI`` must equal it
KERNEL_ABI = 1


def _load_compiled() -> tuple[Any, str]:
    """(module or None, a sentence saying which reader is used and why).

    An absent ``ccbf_manip_native`` (not installed) is quiet; one that is installed but cannot
    be used (it fails to import, or was built for another kernel interface or other library
    versions) warns once with a :class:`PerformanceWarning` that says why.
    """
    if os.environ.get("CCBF_MANIP_COMPILED", "1").strip() == "0":
        return None, "Python reader (CCBF_MANIP_COMPILED=0)"
    try:
        module = importlib.import_module("ccbf_manip_native")  # pip install ./native (optional)
    except ModuleNotFoundError as exc:
        if exc.name == "ccbf_manip_native":
            return None, "Python reader (ccbf_manip_native is not installed: pip install ./native)"
        problem = f"ccbf_manip_native is installed but does not import: {exc}"
    except ImportError as exc:  # e.g. a library of another version: undefined symbol
        problem = f"ccbf_manip_native is installed but does not import: {exc}"
    else:
        built = (getattr(module, "PINOCCHIO_VERSION", "?"), getattr(module, "COAL_VERSION", "?"))
        running = (pin.__version__, coal.__version__)
        abi = getattr(module, "KERNEL_ABI", None)
        if abi != KERNEL_ABI:
            problem = f"ccbf_manip_native has kernel interface {abi}, this ccbf_manip needs {KERNEL_ABI}"
        elif built != running:
            problem = (
                f"ccbf_manip_native was built for pinocchio {built[0]} / coal {built[1]}, "
                f"running {running[0]} / {running[1]}"
            )
        else:
            return module, f"compiled reader (pinocchio {built[0]}, coal {built[1]})"
    warnings.warn(
        f"{problem}: using the Python reader (same results, slower); reinstall it with `pip install ./native`",
        PerformanceWarning,
        stacklevel=2,
    )
    return None, f"Python reader ({problem})"


_COMPILED, _STATUS = _load_compiled()


def warn_fallback(what: str) -> None:
    """Warn that a compiled kernel disagreed with its Python reference and is not used."""
    warnings.warn(
        f"ccbf_manip_native.{what} returned other results than its Python reference "
        "(a build that does not match the installed libraries?): using the Python path",
        PerformanceWarning,
        stacklevel=4,
    )


def has_kernel() -> bool:
    """Whether the compiled kernels (:func:`lower_bounds`) can be used."""
    return _COMPILED is not None


def lower_bounds(data: pin.Data, bounds: tuple, out: np.ndarray) -> None:
    """The culling lower bounds of every pair, compiled (``ccbf_manip_native.lower_bounds``).

    Geometry g is the capsule [A_g, B_g] of radius r_g (its local ends placed by ``data.oMi``
    of its joint). A robot–obstacle pair k gets ‖c − π_[A,B](c)‖ − reach_k (c: the obstacle's
    bounding-sphere centre, reach_k = r_g + R_o + slack); a self pair (a, b) the distance from
    the centre of b's segment to a's segment minus r_a + r_b + slack + ‖B_b − A_b‖/2. The
    ``bounds`` packs the arrays of :meth:`~.culling.CullingMixin._build_bounds`; ``out`` is filled.
    """
    _COMPILED.lower_bounds(data, bounds, out)


def pair_rows(
    data: pin.Data,
    table: np.ndarray,
    idx: np.ndarray,
    d: np.ndarray,
    masks: np.ndarray,
    coincident: float,
    rows: np.ndarray,
    n: np.ndarray,
    pts: np.ndarray,
) -> tuple[int, float, float]:
    """∇d rows of the pairs ``idx`` from the table's witnesses, compiled
    (``ccbf_manip_native.pair_rows``; math: :mod:`ccbf_manip.terms.collision`).

    n = (p₂ − p₁)/d and row = ([n; p₁ × n]ᵀ J) ⊙ (s_b − s_a), J = ``data.J``; fills ``rows``
    (k × nv), ``n`` (k × 3) and ``pts`` (2k × 3: p₁ rows then p₂ rows). Returns (status,
    max |‖n‖ − 1|, max |‖n‖ − 1|·|d|), status 1 when some |d| < ``coincident`` (nothing filled),
    2 when a value is not finite, 0 otherwise.
    """
    status, err, gap = _COMPILED.pair_rows(data, table, idx, d, masks, coincident, rows, n, pts)
    return int(status), float(err), float(gap)


def culled_query(
    geometry_model: pin.GeometryModel,
    geometry_data: pin.GeometryData,
    data: pin.Data,
    bounds: tuple,
    squared: bool,
    scale: float,
    bound: float,
    slack: float,
    seeds: int,
    d: np.ndarray,
    computed: np.ndarray,
    table: np.ndarray,
) -> tuple[int, bool]:
    """The staged culled query of :class:`~.culling.CullingMixin`, compiled
    (``ccbf_manip_native.culled_query``; math: :mod:`ccbf_manip.terms.collision`, "Culling").

    Lower bounds d̲ of every pair (:func:`lower_bounds`); Coal for the ``seeds`` pairs of smallest
    F(d̲), whose smallest F, or ``bound`` if lower, is an upper bound F̄ ≥ min F; then for every
    pair with F(d̲) < F̄ + ``slack``; then for every pair with d̲ below the smallest computed
    distance. Fills ``d`` (distances, d̲ where not queried), ``computed`` and the queried rows of
    ``table``. Returns (pairs queried, whether a query failed: then stop and retry elsewhere).
    """
    n, failed = _COMPILED.culled_query(
        geometry_model, geometry_data, data, bounds, squared, scale, bound, slack, seeds, COAL_FAILED, table, d,
        computed,
    )  # fmt: skip
    return int(n), bool(failed)


def compiled_status() -> str:
    """Which reader :func:`make_results` gives, and why (for ``inspect`` and the benchmarks)."""
    return _STATUS


def bindings_table(results: list[Any], idx: np.ndarray) -> np.ndarray:
    """Rows [d, p₁, p₂, n] of the pairs ``idx``, read from ``coal.DistanceResult`` objects through
    the Python bindings (the reference the compiled table is checked against)."""
    res = [results[k] for k in idx.tolist()]
    return np.array([[r.min_distance, *r.getNearestPoint1(), *r.getNearestPoint2(), *r.normal] for r in res]).reshape(
        -1, COLUMNS
    )


class PythonResults:
    """Coal queries and reads through the Python bindings (module doc).

    Parameters
    ----------
    geometry_model, geometry_data:
        The pairs' Pinocchio geometry model and data (placements already updated by the caller).
    """

    compiled = False
    #: True once a compiled reader has fallen back to this one
    fallback = False
    #: the (P × 10) result table [d, p₁, p₂, n] (compiled reader only)
    table: np.ndarray

    def __init__(self, geometry_model: pin.GeometryModel, geometry_data: pin.GeometryData) -> None:
        self.geometry_model = geometry_model
        self.geometry_data = geometry_data
        self.results = list(geometry_data.distanceResults)
        self.n_pairs = len(self.results)
        self.all_pairs = np.arange(self.n_pairs, dtype=np.int64)
        self._all_active = True

    def query(self, idx: np.ndarray | None = None) -> np.ndarray:
        """Query Coal for the pairs ``idx`` (``None``: all) and return their signed distances.

        A pair whose query failed reports |d| ≥ ``COAL_FAILED`` or NaN (the caller retries it).
        """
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

    def witnesses(self, idx: np.ndarray, *, normals: bool) -> tuple[np.ndarray, np.ndarray | None]:
        """Witness points [p₁; p₂] (2k × 3) of the pairs ``idx`` and, if ``normals``, Coal's
        normals (k × 3), from the last query of each pair."""
        sel = [self.results[k] for k in idx.tolist()]
        pts = np.array([r.getNearestPoint1() for r in sel] + [r.getNearestPoint2() for r in sel]).reshape(-1, 3)
        n = np.array([r.normal for r in sel]).reshape(-1, 3) if normals else None
        return pts, n

    def refresh(self, idx: np.ndarray) -> None:
        """Take over results that were re-queried outside :meth:`query` (nothing to do here)."""


class CompiledResults(PythonResults):
    """The same through ``ccbf_manip_native``: one compiled call per query (module doc)."""

    compiled = True

    def __init__(self, geometry_model: pin.GeometryModel, geometry_data: pin.GeometryData) -> None:
        super().__init__(geometry_model, geometry_data)
        self.table = np.full((self.n_pairs, COLUMNS), np.nan)
        self._verified = False
        self.fallback = False

    def query(self, idx: np.ndarray | None = None) -> np.ndarray:
        if self.fallback:
            return super().query(idx)
        sel = self.all_pairs if idx is None else np.ascontiguousarray(idx, dtype=np.int64)
        _COMPILED.query(self.geometry_model, self.geometry_data, sel, self.table)
        if not self._verified:
            self._verify(sel)
            if self.fallback:  # this query's table cannot be trusted either
                return super().query(idx)
        return self.table[:, 0].copy() if idx is None else self.table[sel, 0]

    def _verify(self, sel: np.ndarray) -> None:
        """Compare the first query with the Python bindings, field by field (module doc)."""
        self._verified = True
        if not np.array_equal(self.table[sel], bindings_table(self.results, sel), equal_nan=True):
            warn_fallback("query")
            self.fallback = True

    def witnesses(self, idx: np.ndarray, *, normals: bool) -> tuple[np.ndarray, np.ndarray | None]:
        if self.fallback:
            return super().witnesses(idx, normals=normals)
        rows = self.table[idx]
        return np.concatenate((rows[:, 1:4], rows[:, 4:7])), rows[:, 7:10]

    def refresh(self, idx: np.ndarray) -> None:
        if not self.fallback and idx.size:
            _COMPILED.read(self.geometry_data, np.ascontiguousarray(idx, dtype=np.int64), self.table)


def make_results(
    geometry_model: pin.GeometryModel, geometry_data: pin.GeometryData, *, compiled: bool | None = None
) -> PythonResults:
    """The reader for these pairs: compiled when available (``compiled=None``, the default),
    or as asked (``compiled=True`` raises when the compiled reader cannot be used)."""
    if compiled is None:
        compiled = _COMPILED is not None
    if compiled and _COMPILED is None:
        raise RuntimeError(f"the compiled Coal reader is not available: {_STATUS}")
    return (CompiledResults if compiled else PythonResults)(geometry_model, geometry_data)
