"""The compiled Coal kernels (``ccbf_manip_native``): loading, and thin typed wrappers.

Which kernel strategy a pairs term uses, and the first-use checks against the Python
references, live in :mod:`.kernels`. The module is used only when its ``KERNEL_ABI`` is this
module's and it was built for the running Pinocchio and Coal versions (else the import warns
once and says why). The measurements behind the design are in docs/terms.md.
``CCBF_MANIP_COMPILED=0`` in the environment forces the Python path.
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
    "bindings_table",
    "compiled_attribute",
    "compiled_status",
    "culled_query",
    "has_kernel",
    "lower_bounds",
    "pair_rows",
    "query",
    "read",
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


def has_kernel() -> bool:
    """Whether the compiled kernels (:func:`lower_bounds`) can be used."""
    return _COMPILED is not None


def query(
    geometry_model: pin.GeometryModel, geometry_data: pin.GeometryData, idx: np.ndarray, table: np.ndarray
) -> None:
    """Run Coal on the pairs ``idx`` (int64) and write their rows [d, p₁, p₂, n] of ``table``."""
    _COMPILED.query(geometry_model, geometry_data, idx, table)


def read(geometry_data: pin.GeometryData, idx: np.ndarray, table: np.ndarray) -> None:
    """Copy the stored Coal results of the pairs ``idx`` (int64) into their rows of ``table``."""
    _COMPILED.read(geometry_data, idx, table)


def lower_bounds(data: pin.Data, bounds: tuple, out: np.ndarray) -> None:
    """The culling lower bounds of every pair, compiled (``ccbf_manip_native.lower_bounds``).

    Geometry g is the capsule [A_g, B_g] of radius r_g (its local ends placed by ``data.oMi``
    of its joint). A robot–obstacle pair k gets ‖c − π_[A,B](c)‖ − reach_k (c: the obstacle's
    bounding-sphere centre, reach_k = r_g + R_o + slack); a self pair (a, b) the distance from
    the centre of b's segment to a's segment minus r_a + r_b + slack + ‖B_b − A_b‖/2. The
    ``bounds`` is :attr:`.culling.CapsuleBounds.pack`; ``out`` is filled.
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
    """∇d rows of the pairs ``idx`` from the table's witnesses (``ccbf_manip_native.pair_rows``).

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
    """The staged culled query of :func:`.culling.staged_query` in one call (``ccbf_manip_native.culled_query``).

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
    """Which kernels :func:`.kernels.choose_kernel` gives by default, and why (``inspect``, benchmarks)."""
    return _STATUS


def bindings_table(results: list[Any], idx: np.ndarray) -> np.ndarray:
    """Rows [d, p₁, p₂, n] of the pairs ``idx``, read from ``coal.DistanceResult`` objects.

    Read through the Python bindings: the reference the compiled table is checked against.
    """
    res = [results[k] for k in idx.tolist()]
    return np.array([[r.min_distance, *r.getNearestPoint1(), *r.getNearestPoint2(), *r.normal] for r in res]).reshape(
        -1, COLUMNS
    )


def compiled_attribute(name: str) -> Any:
    """The attribute ``name`` of the compiled module (a class, a constant), or None (absent, unusable or older)."""
    return getattr(_COMPILED, name, None) if _COMPILED is not None else None
