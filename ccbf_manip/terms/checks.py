"""Self-consistency of Coal pair results, and the support-function test of witness points.

A correct result satisfies | ‖p₂ − p₁‖ − |d| | ≤ τ_c and | ‖n‖ − 1 | ≤ τ_n (:func:`inconsistent`,
the hot-path test); :func:`off_support` tests the witness points against the shapes' support
functions. The identities, the per-primitive support functions and the off-manifold case that
motivated the test are in docs/terms.md, "Consistency".
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass, field

import coal
import numpy as np
import pinocchio as pin

__all__ = ["PairCheck", "inconsistent", "off_support", "support_value"]


# ---------------------------------------------------------------- pair-result consistency
@dataclass
class PairCheck:
    """Tolerances of the consistency test, and what the repair ladder did so far.

    Attributes:
        gap_tol: τ_c on | ‖p₂ − p₁‖ − |d| | (metres).
        normal_tol: τ_n on | ‖n‖ − 1 |.
        repaired, failed: Counters: results fixed by a re-query, and results marked NaN.
        warned: Pair labels already reported (one warning per label).
    """

    gap_tol: float
    normal_tol: float = 1e-6
    repaired: int = 0
    failed: int = 0
    warned: set[str] = field(default_factory=set)

    @classmethod
    def for_tolerance(cls, tolerance: float) -> PairCheck:
        """Tolerances for Coal queries run at GJK/EPA tolerance ``tolerance``.

        Coal's GJK output satisfies ‖p₂ − p₁‖ = d‖n‖ to rounding (it builds p₁,₂ from d and n),
        EPA's to its tolerance; measured on every registry robot with random scenes: gap ≤ 3e-16 m
        and | ‖n‖ − 1 | ≤ 3e-16 on consistent results, 1e-2..1e-1 on the Kinova case. τ_c =
        max(10·tolerance, 1e-9) and τ_n = 1e-6 are far from both.
        """
        return cls(gap_tol=max(10.0 * tolerance, 1e-9))


def inconsistent(d: np.ndarray, p1: np.ndarray, p2: np.ndarray, n: np.ndarray, check: PairCheck) -> np.ndarray:
    """Mask of the pair results that contradict themselves (or are not finite).

    Args:
        d: Signed distances, shape (k,).
        p1: Witness points on geometry 1, shape (k, 3) (world frame).
        p2: Witness points on geometry 2, shape (k, 3).
        n: Normals, shape (k, 3).
        check: The tolerances.

    Returns:
        Boolean (k,): True where | ‖p₂ − p₁‖ − |d| | > τ_c or | ‖n‖ − 1 | > τ_n or anything is NaN.
    """
    gap = np.abs(np.sqrt(np.einsum("ij,ij->i", p2 - p1, p2 - p1)) - np.abs(d))
    unit = np.abs(np.sqrt(np.einsum("ij,ij->i", n, n)) - 1.0)
    return ~((gap <= check.gap_tol) & (unit <= check.normal_tol))


# ---------------------------------------------------------------- support functions
def support_value(geometry: coal.CollisionGeometry, placement: pin.SE3, u: np.ndarray) -> float:
    """h(u) = max over the shape of uᵀx (world frame); NaN for shape types not covered (module doc)."""
    R, c = placement.rotation, placement.translation
    ul = R.T @ u
    rho = (
        geometry.getSweptSphereRadius() * float(np.linalg.norm(u)) if hasattr(geometry, "getSweptSphereRadius") else 0.0
    )
    base = float(c @ u) + rho
    if isinstance(geometry, coal.Sphere):
        return base + geometry.radius * float(np.linalg.norm(u))
    if isinstance(geometry, coal.Box):
        return base + float(np.abs(ul) @ geometry.halfSide)
    if isinstance(geometry, coal.Capsule):
        return base + geometry.halfLength * abs(ul[2]) + geometry.radius * float(np.linalg.norm(u))
    if isinstance(geometry, coal.Cylinder):
        return base + geometry.halfLength * abs(ul[2]) + geometry.radius * math.hypot(ul[0], ul[1])
    if isinstance(geometry, coal.ConvexBase):
        V = _vertices(geometry)
        return base + float((V @ ul).max())
    return math.nan


def _vertices(geometry: coal.ConvexBase) -> np.ndarray:
    cached = getattr(geometry, "_ccbf_vertices", None)
    if cached is not None:
        return cached
    with warnings.catch_warnings():  # Convex.points(i) is deprecated in Coal 3 but the only accessor
        warnings.simplefilter("ignore", DeprecationWarning)
        V = np.array([geometry.points(i) for i in range(geometry.num_points)], dtype=float)
    try:
        geometry._ccbf_vertices = V  # Boost.Python objects accept attributes
    except AttributeError:
        pass
    return V


def off_support(
    geometries: tuple[coal.CollisionGeometry, coal.CollisionGeometry],
    placements: tuple[pin.SE3, pin.SE3],
    p1: np.ndarray,
    p2: np.ndarray,
    n: np.ndarray,
    *,
    tol: float,
) -> float:
    """max(|nᵀp₁ − h₁(n)|, |−nᵀp₂ − h₂(−n)|): how far the witness points are from being support points.

    NaN when a shape type is not covered (module doc). A correct result gives ≤ the query
    tolerance; a result stopped at a local maximum of the support search gives the error of d.
    """
    e1 = abs(float(n @ p1) - support_value(geometries[0], placements[0], n))
    e2 = abs(float(-n @ p2) - support_value(geometries[1], placements[1], -n))
    return max(e1, e2) if not (math.isnan(e1) or math.isnan(e2)) else math.nan
