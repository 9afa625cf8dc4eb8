"""The one finite-difference helper of the tests: central differences in the tangent space."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np
import pinocchio as pin


def central_differences(fun: Callable[[np.ndarray], Any], q: np.ndarray, step: float, model: Any = None) -> np.ndarray:
    """∂fun/∂v at q by central differences along each tangent direction, shape (*fun's shape, nv).

    With a Pinocchio ``model`` the points are ``pin.integrate(model, q, ±step·e_k)`` (the
    tangent space, nv directions); without one, q ± step·e_k. ``fun``'s result is copied (a
    term may hand out its own buffer).
    """
    q = np.asarray(q, dtype=float)
    nv = model.nv if model is not None else q.size
    cols = []
    for k in range(nv):
        e = np.zeros(nv)
        e[k] = step
        plus_q, minus_q = (
            (pin.integrate(model, q, e), pin.integrate(model, q, -e)) if model is not None else (q + e, q - e)
        )
        plus = np.array(fun(plus_q), dtype=float)
        minus = np.array(fun(minus_q), dtype=float)
        cols.append((plus - minus) / (2 * step))
    return np.moveaxis(np.array(cols), 0, -1)
