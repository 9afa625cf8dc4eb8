"""Loading the compiled part, ``ccbf_manip_native`` (``pip install ./native``; optional).

The module is used only when its ``KERNEL_ABI`` is :data:`KERNEL_ABI` and it was built for the
running Pinocchio and Coal versions (else the import warns once and says why);
``CCBF_MANIP_COMPILED=0`` in the environment forces the Python path. A leaf module: the
consumers (the Coal kernels, :mod:`ccbf_manip.terms.coal_results`; the fold; a point cloud's
voxels) ask it for the functions they call by name (:func:`compiled_attribute`).
"""

from __future__ import annotations

import importlib
import os
import warnings
from typing import Any

import coal
import pinocchio as pin

from .exceptions import PerformanceWarning

__all__ = ["KERNEL_ABI", "compiled_attribute", "compiled_status", "has_kernel"]

#: the kernel interface this module calls; ``ccbf_manip_native.KERNEL_ABI`` must equal it
KERNEL_ABI = 2  # 2: culled_query takes the per-pair value map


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
    """Whether the compiled kernels (:func:`ccbf_manip.terms.coal_results.lower_bounds`) can be used."""
    return _COMPILED is not None


def compiled_status() -> str:
    """Which kernels :func:`ccbf_manip.terms.kernels.choose_kernel` gives by default, and why (``inspect``, benchmarks)."""
    return _STATUS


def compiled_attribute(name: str) -> Any:
    """The attribute ``name`` of the compiled module (a class, a constant), or None (absent, unusable or older)."""
    return getattr(_COMPILED, name, None) if _COMPILED is not None else None
