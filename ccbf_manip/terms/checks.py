"""Checked Coal distances: self-consistency of every pair result, repair, report (issue 9, item 1).

A Coal distance query returns d, witness points p₁ (on geometry 1), p₂ (on geometry 2) and a
normal n from 1 to 2. A correct result satisfies ::

    | ‖p₂ − p₁‖ − |d| | ≤ τ_c,    | ‖n‖ − 1 | ≤ τ_n,

(and p₂ − p₁ = d·n, which Coal's GJK output satisfies by construction: it writes
p₁,₂ = p̄ ∓ ½ d n). The gradient row ∇d = (nᵀJ_v + (p₁×n)ᵀJ_ω)⊙(s_b − s_a) (module
:mod:`ccbf_manip.distance`) uses n and p₁ directly, so a result violating either identity gives a
wrong ∇F_i even when d looks plausible. :func:`inconsistent` is the hot-path test (a handful of
vectorised NumPy operations on arrays the field already holds); :func:`repair` re-queries the
flagged pairs and marks the ones it cannot fix as NaN, so that D and ∇D are NaN and the controller
returns its fallback — a contradictory result is never used as is.

Optionally (:func:`off_support`) the witness points are tested against the shapes' support
functions: for both signs of d, p₁ is a support point of shape 1 in direction n and p₂ one of
shape 2 in direction −n, i.e. nᵀp₁ = h₁(n) and −nᵀp₂ = h₂(−n) with h(u) = max_{x∈S} uᵀx. Per
primitive (world frame, centre c, rotation R, Coal's swept-sphere radius ρ added to every shape):

* Sphere (radius r): h(u) = cᵀu + r;
* Box (half sides a): h(u) = cᵀu + Σ_i a_i |(Rᵀu)_i|;
* Capsule (radius r, half length ℓ, axis z): h(u) = cᵀu + ℓ|(Rᵀu)_z| + r;
* Cylinder (radius r, half length ℓ): h(u) = cᵀu + ℓ|(Rᵀu)_z| + r‖(Rᵀu)_{xy}‖;
* Convex (vertices V): h(u) = max_k (R v_k + c)ᵀu — exact, by brute force over the vertex
  array, i.e. independent of Coal's hill-climbing support search;
* anything else (BVH meshes, cones, ellipsoids, ...): not tested (reported as "unchecked").

It is not run on every step (it costs one matrix–vector product per hull, ~2 µs), but by the tests
and by :func:`repair` to decide between two candidate answers.

Root cause of the Kinova case (issue 9). Kinova's joints 1, 4 and 6 are *continuous* joints
(Pinocchio ``JointModelRUBZ``): each takes two configuration entries (cos θ, sin θ), whose
Pinocchio limits are ±1.01. A configuration drawn uniformly between ``robot.lower`` and
``robot.upper`` (what a new user does, and what the measurement in the issue did) has
(cos θ, sin θ) pairs of norm ≠ 1. Pinocchio does not normalise them: the joint "rotation" is
then a rotation times ‖(c, s)‖, so every geometry placement after that joint carries a
non-orthonormal matrix (hand: singular values 0.92, 0.75, 0.69 in our reproduction). Coal
assumes orthonormal rotations (it inverts with Rᵀ): the query with the hand as geometry 1
computes in the hand's frame with a wrong inverse and returns a distance inconsistent with its
own witness points, and a normal of norm ≠ 1 (reproduced: d = 0.0175 m, ‖p₂−p₁‖ = 0.0144 m,
‖n‖ = 0.82, swapped order 0.0438 m = brute-force distance to the transformed vertices 0.0439 m;
the issue's figures 0.186 / 0.083 / 0.45 / 0.590 fit the same pattern, ‖p₂−p₁‖ = d·‖n‖). The
Jacobians are then wrong too (Pinocchio's kinematics of an off-manifold q), hence the 43 %
error. Ruled out by measurement: the hull itself (qhull output, 1252 vertices; its neighbour graph
is symmetric and connected, and hill climbing from vertex 0 reaches the brute-force maximum on
2000 random directions for all 11 Kinova hulls), multi-mesh Collada (the hull's vertices match
the mesh), query order and GJK tolerance (3000 random sphere queries per hull with a unit-norm
configuration: both orders agree to 1e-6, witness gap and ‖n‖ exact to 1e-15), and copying or
pickling the model (the neighbour lists survive). The fix is therefore not in the hull
construction (``robot._convexify`` is unchanged): :func:`check_manifold` rejects configurations
off the manifold (naming the joint and the remedy ``pinocchio.normalize``), and the consistency
check catches any other self-contradicting Coal answer.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass, field

import coal
import numpy as np
import pinocchio as pin

from ..exceptions import ConfigurationError

__all__ = [
    "ManifoldBlocks",
    "PairCheck",
    "check_manifold",
    "checked",
    "inconsistent",
    "manifold_blocks",
    "off_support",
    "repair",
    "support_value",
]

#: | ‖(c, s)‖ − 1 | (continuous joints) or | ‖quaternion‖ − 1 | accepted in a configuration.
#: pinocchio.integrate keeps these norms to ~1e-16 per step, so 1e-6 leaves room for ~1e9 steps.
MANIFOLD_TOLERANCE = 1e-6


# ---------------------------------------------------------------- configuration manifold
@dataclass(frozen=True)
class ManifoldBlocks:
    """Configuration entries that must have unit norm: one (start, size, joint name) per joint."""

    starts: np.ndarray
    sizes: np.ndarray
    names: tuple[str, ...]
    #: flat indices of the entries, and the block of each entry (for a vectorised norm)
    index: np.ndarray = field(repr=False)
    block: np.ndarray = field(repr=False)


def manifold_blocks(model: pin.Model) -> ManifoldBlocks:
    """The unit-norm blocks of ``model``'s configuration (continuous joints, free-flyer/spherical quaternions).

    A continuous revolute joint (``JointModelRUB*``) stores (cos θ, sin θ); a free-flyer,
    spherical or planar joint stores a unit quaternion / (cos θ, sin θ) in its last entries.
    """
    blocks: list[tuple[int, int, str]] = []
    for j in range(1, model.njoints):
        short = model.joints[j].shortname()
        iq, nq = model.idx_qs[j], model.nqs[j]
        if short.startswith("JointModelRUB"):
            blocks.append((iq, 2, model.names[j]))
        elif short in ("JointModelFreeFlyer", "JointModelSpherical"):
            blocks.append((iq + nq - 4, 4, model.names[j]))
        elif short == "JointModelPlanar":
            blocks.append((iq + 2, 2, model.names[j]))
    starts = [b[0] for b in blocks]
    sizes = [b[1] for b in blocks]
    names = [b[2] for b in blocks]
    s, n = np.array(starts, dtype=int), np.array(sizes, dtype=int)
    index = np.concatenate([np.arange(a, a + b) for a, b in zip(s, n, strict=True)]) if s.size else np.zeros(0, int)
    block = np.repeat(np.arange(s.size), n)
    return ManifoldBlocks(s, n, tuple(names), index, block)


def check_manifold(q: np.ndarray, blocks: ManifoldBlocks, *, name: str = "q") -> np.ndarray:
    """q with its unit-norm blocks checked, and projected onto the unit sphere when needed.

    Kinematics of an off-manifold q use non-orthonormal "rotations", on which Coal's distances
    contradict themselves (module docstring). A block whose norm is off by more than
    ``MANIFOLD_TOLERANCE`` (1e-6) raises :class:`ConfigurationError`; a smaller error (rounded
    or integrated q: seen, a kinova start rounded to 6 decimals had norm 1 + 5e-7, and every
    self pair contradicted itself at tolerance 1e-10) is removed by normalising the block,
    on a copy, when it exceeds 1e-12. Cost: ~3 µs when the model has such joints, nothing otherwise.
    """
    if blocks.index.size == 0:
        return q
    sq = np.bincount(blocks.block, weights=q[blocks.index] ** 2, minlength=blocks.starts.size)
    norm = np.sqrt(sq)
    err = np.abs(norm - 1.0)
    if np.all(err <= 1e-12):
        return q
    if np.all(err <= MANIFOLD_TOLERANCE):  # NaN fails this test too
        q = q.copy()
        q[blocks.index] /= norm[blocks.block]
        return q
    bad = np.flatnonzero(~(err <= MANIFOLD_TOLERANCE))
    detail = ", ".join(
        f"joint '{blocks.names[b]}' entries {blocks.starts[b]}..{blocks.starts[b] + blocks.sizes[b] - 1} "
        f"have norm {math.sqrt(sq[b]):.6g}"
        for b in bad[:3]
    )
    raise ConfigurationError(
        f"{name} is not a valid configuration: {detail} (must be 1: (cos θ, sin θ) of a continuous joint "
        "or a unit quaternion). Use robot.random_configuration, robot.integrate or pinocchio.normalize(model, q)."
    )


# ---------------------------------------------------------------- pair-result consistency
@dataclass
class PairCheck:
    """Tolerances of the consistency test, and what :func:`repair` did so far.

    Attributes
    ----------
    gap_tol:
        τ_c on | ‖p₂ − p₁‖ − |d| | (metres).
    normal_tol:
        τ_n on | ‖n‖ − 1 |.
    repaired, failed:
        Counters: results fixed by a re-query, and results marked NaN.
    warned:
        Pair labels already reported (one warning per label).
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

    Parameters
    ----------
    d:
        Signed distances, shape (k,).
    p1, p2, n:
        Witness points on geometry 1 and 2, and the normal, shape (k, 3) each (world frame).

    Returns
    -------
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


# ---------------------------------------------------------------- repair
def _query(g1, M1: pin.SE3, g2, M2: pin.SE3, tol: float, epa_tol: float):
    """One fresh Coal query (new solver: no support hint or guess carried over)."""
    req = coal.DistanceRequest()
    req.gjk_tolerance, req.epa_tolerance = tol, epa_tol
    res = coal.DistanceResult()
    coal.distance(
        g1, coal.Transform3s(M1.rotation, M1.translation), g2, coal.Transform3s(M2.rotation, M2.translation), req, res
    )
    return (
        res.min_distance,
        np.asarray(res.getNearestPoint1()),
        np.asarray(res.getNearestPoint2()),
        np.asarray(res.normal),
    )


#: Shifts of the second geometry tried for a degenerate contact (see :func:`_shifted`).
SHIFTS = (1e-9, 1e-8, 1e-7, 1e-6)
_SHIFT_DIRECTION = np.array([0.5773502691896258, 0.5773502691896258, 0.5773502691896258])


def _shifted(G, M, check: PairCheck, tol: float, epa_tol: float):
    """(score, result) of the query with geometry 2 shifted by s ∈ ``SHIFTS`` m, or None.

    A singular contact feature makes Coal return a zero normal and coincident witness points
    (seen: a sphere whose centre is exactly a cylinder's cap centre, in penetration: 1e-9 and
    1e-8 m still give a zero normal, 1e-7 m a consistent result). Moving one body by s along a
    fixed generic direction makes the contact regular; the distance changes by at most s, which
    is below EPA's own tolerance (≥ 1e-6). The witness points are mapped back (p₂ = p₁ + d n).
    """
    for s in SHIFTS:
        step = s * _SHIFT_DIRECTION
        M2 = pin.SE3(M[1].rotation, M[1].translation + step)
        ds, q1, _, ns = _query(G[0], M[0], G[1], M2, tol, max(tol, epa_tol))
        q2 = q1 + ds * ns
        if not inconsistent(np.array([ds]), q1[None], q2[None], ns[None], check)[0]:
            return 0.0, (ds, q1, q2, ns)
    return None


def repair(
    bad: np.ndarray,
    d: np.ndarray,
    p1: np.ndarray,
    p2: np.ndarray,
    n: np.ndarray,
    *,
    geometry_model: pin.GeometryModel,
    geometry_data: pin.GeometryData,
    pair_geoms: np.ndarray,
    labels: list[str],
    check: PairCheck,
    tolerance: float,
    epa_tolerance: float,
) -> None:
    """Re-query the flagged pairs in place; those still inconsistent become NaN (and are reported once).

    For each k with ``bad[k]``: (1) the same query with the two geometries swapped (results mapped
    back: p₁ ↔ p₂, n → −n), (2) the original order with a fresh solver, (3) both again at 100×
    the tolerance, (4) geometry 2 shifted by 1e-9…1e-6 m (:func:`_shifted`, a degenerate contact). The first consistent answer is kept — among consistent answers the one whose
    witness points pass the support test (:func:`off_support`) best. If none is consistent, d, p₁,
    p₂ and n become NaN (D and ∇D are then NaN and the controller returns its fallback) and a
    warning names the pair the first time; ``check.repaired`` / ``check.failed`` count.

    Parameters
    ----------
    bad:
        Mask (k,) from :func:`inconsistent`.
    d, p1, p2, n:
        The k results, modified in place.
    pair_geoms:
        (k, 2) geometry indices of the k pairs.
    labels:
        (k,) pair labels, for the report.
    """
    gos, oMg = geometry_model.geometryObjects, geometry_data.oMg
    for k in np.flatnonzero(bad):
        ga, gb = (int(x) for x in pair_geoms[k])
        G, M = (gos[ga].geometry, gos[gb].geometry), (oMg[ga], oMg[gb])
        best = None
        for tol in (tolerance, 100.0 * tolerance):
            ds, q2, q1, ns = _query(G[1], M[1], G[0], M[0], tol, max(tol, epa_tolerance))
            cands = [(ds, q1, q2, -ns), _query(G[0], M[0], G[1], M[1], tol, max(tol, epa_tolerance))]
            for c in cands:
                if inconsistent(np.array([c[0]]), c[1][None], c[2][None], c[3][None], check)[0]:
                    continue
                score = off_support(G, M, c[1], c[2], c[3], tol=tol)
                score = 0.0 if math.isnan(score) else score
                if best is None or score < best[0]:
                    best = (score, c)
            if best is not None:
                break
        if best is None:
            best = _shifted(G, M, check, tolerance, epa_tolerance)
        if best is not None:
            d[k], p1[k], p2[k], n[k] = best[1]
            check.repaired += 1
            continue
        d[k] = math.nan
        p1[k] = p2[k] = n[k] = math.nan
        check.failed += 1
        if labels[k] not in check.warned:
            check.warned.add(labels[k])
            warnings.warn(
                f"Coal returned a self-contradicting distance for pair '{labels[k]}' in both query orders; "
                "the pair is NaN (the controller falls back) — check the configuration and the geometry",
                RuntimeWarning,
                stacklevel=3,
            )


def checked(pairs, idx: np.ndarray, d: np.ndarray, n: np.ndarray, pts: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The hook of :class:`~ccbf_manip.terms.collision.CollisionPairs`: check rows ``idx``, repair the bad ones.

    ``d`` (k,) is repaired in place; returns (n, pts) with ``pts`` = [p₁; p₂] (2k, 3) as read by the
    term. On consistent rows (every step, in practice) this is :func:`inconsistent` and one ``any``.
    """
    k = idx.size
    bad = inconsistent(d, pts[:k], pts[k:], n, pairs.pair_check)
    if not bad.any():
        return n, pts
    n, p1, p2 = n.copy(), pts[:k].copy(), pts[k:].copy()
    repair(
        bad,
        d,
        p1,
        p2,
        n,
        geometry_model=pairs.geometry_model,
        geometry_data=pairs.geometry_data,
        pair_geoms=pairs.pair_geoms[idx],
        labels=[pairs.labels[i] for i in idx],
        check=pairs.pair_check,
        tolerance=pairs.tolerance,
        epa_tolerance=pairs.epa_tolerance,
    )
    return n, np.concatenate((p1, p2))
