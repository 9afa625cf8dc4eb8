r"""Exact witness points and normals for pairs involving a cylinder (issue 9: ∇F_i to 1e-5).

Why. GJK's stopping test (Coal's default criterion) bounds the *distance* error by the tolerance τ,
‖x_k‖ − ‖x*‖ ≤ τ(1 + ‖x_k‖), x being the closest point of the Minkowski difference C = A − B to
the origin. On a curved patch of ∂C (a cylinder's side or rim; radius of curvature ρ) the iterate x_k
lies on a chord, and the distance error only bounds the *position* error by ‖x_k − x*‖ ≈ √(2ρτ): the
normal n = x_k/‖x_k‖, hence ∇F_i, is wrong by ~√(2ρτ)/d. Measured at τ = 1e-10 (random scenes of
every primitive, d > 2 mm): cylinder pairs 1e-4…4e-3 relative ∇F error, against ≤ 2.3e-5 for
polytopes, spheres and capsules (Coal treats the last two as a point / a segment plus a radius, so
C has no curved patch). A tighter τ does not help: even the duality-gap criterion at τ = 1e-14 only
gives ‖x_k − x*‖ ≤ 1e-7, i.e. a normal error of 5e-5 at d = 2 mm, and smaller τ is below the
rounding of ‖x_k‖².

How (exact geometry, no approximation). A cylinder of radius r and half length ℓ (axis z of its
frame, centre c) is the union over φ of the planar half-sections

.. math::

    Q(φ) = \{c + R\,(ρ\cos φ, ρ\sin φ, z) : 0 ≤ ρ ≤ r,\ |z| ≤ ℓ\},

each a rectangle: a polytope, on which GJK terminates exactly. Since Q(φ) ⊂ A and the closest point
of A to B lies in Q(φ*) for its own angle φ*,

.. math::

    d(A, B) = \min_φ f(φ), \qquad f(φ) = d(Q(φ), B),

and the minimiser's Coal query returns the exact witness points and normal. f is smooth near φ*
and, by the envelope theorem (Q(φ) rotates rigidly about the axis a through c),
f'(φ) = −n·(a × (p₁ − c)) with p₁, n the witness point and normal of the query at φ (+n·(a × (p₂ − c))
for a cylinder that is geometry 2). Starting from Coal's own witness point (φ₀ = its polar angle,
error ~1e-4 rad), Newton steps with a forward-difference f'' converge quadratically; a
cylinder–cylinder pair is the same with (φ_A, φ_B) and a 2 × 2 Hessian (least squares: a flat
direction, e.g. a cap face lying on the other shape, is left alone). Coal's swept-sphere radius of
either shape is kept (the rectangle gets the cylinder's; the other shape is queried as is).

Guard: the refined distance is an upper bound of d* (Q(φ) ⊂ A) and Coal's lies within τ(1 + d) above
d*, so a refinement that moves d by more than 2τ(1 + d) (another local minimum, a failed query) is
discarded and Coal's answer kept. The distance d itself is never replaced (F stays Coal's value).
"""

from __future__ import annotations

import math

import coal
import numpy as np

__all__ = ["REFINABLE_PARTNERS", "refinable", "refine_pair"]

#: Partner shapes of a cylinder whose slab queries are exact (polytopes ⊕ swept sphere, and
#: cylinders through their own slabs). A Sphere partner is left out: Coal's point-vs-cylinder GJK
#: already gives normals exact to 1e-11 (measured), so refining it would only cost time.
REFINABLE_PARTNERS = (coal.Box, coal.Capsule, coal.Cylinder, coal.ConvexBase)

#: GJK tolerance of the slab queries: polytope–polytope GJK terminates on the exact simplex,
#: the tolerance only has to be below the rounding of the distance.
_SLAB_REQUEST = coal.DistanceRequest()
_SLAB_REQUEST.gjk_tolerance = 1e-14
_SLAB_REQUEST.gjk_initial_guess = coal.GJKInitialGuess.DefaultGuess

#: Forward-difference step (rad) of f''; Newton iterations; stop below this step (rad).
_H = 1e-6
_ITERATIONS = 4
_STEP_TOL = 1e-11


def refinable(g1: coal.CollisionGeometry, g2: coal.CollisionGeometry) -> bool:
    """Whether the pair (g1, g2) gets the slab refinement: a cylinder and a refinable partner."""
    c1, c2 = type(g1) is coal.Cylinder, type(g2) is coal.Cylinder
    return (c1 and isinstance(g2, REFINABLE_PARTNERS)) or (c2 and isinstance(g1, REFINABLE_PARTNERS))


def _slab(cylinder: coal.Cylinder) -> coal.Box:
    """Q(0) in the cylinder frame: a zero-thickness box of sides r × 0 × 2ℓ (centred at x = r/2)."""
    slab = getattr(cylinder, "_ccbf_slab", None)
    if slab is None:
        slab = coal.Box(cylinder.radius, 0.0, 2.0 * cylinder.halfLength)
        slab.setSweptSphereRadius(cylinder.getSweptSphereRadius())
        try:
            cylinder._ccbf_slab = slab  # Boost.Python objects accept attributes
        except AttributeError:
            pass
    return slab


def _triple(a: np.ndarray, b: np.ndarray, c: np.ndarray) -> float:
    """a · (b × c) (scalar: np.cross costs ~10 µs on 3-vectors)."""
    return float(
        a[0] * (b[1] * c[2] - b[2] * c[1]) + a[1] * (b[2] * c[0] - b[0] * c[2]) + a[2] * (b[0] * c[1] - b[1] * c[0])
    )


class _SlabProblem:
    """f(φ) = d(Q_A(φ_A) or A, Q_B(φ_B) or B) for the cylinders among (A, B), with its gradient."""

    def __init__(self, geometries, rotations, translations) -> None:
        self.cyl = [type(g) is coal.Cylinder for g in geometries]
        self.var = [i for i in (0, 1) if self.cyl[i]]
        self.geometries = geometries
        self.shapes = [_slab(g) if c else g for g, c in zip(geometries, self.cyl, strict=True)]
        self.R, self.c = rotations, translations
        self.result = coal.DistanceResult()

    def transform(self, i: int, phi: float) -> coal.Transform3s:
        """Placement of Q_i(φ) (or of shape i itself when it is not a cylinder)."""
        if not self.cyl[i]:
            return coal.Transform3s(self.R[i], self.c[i])
        cs, sn = math.cos(phi), math.sin(phi)
        Ri = self.R[i] @ np.array([[cs, -sn, 0.0], [sn, cs, 0.0], [0.0, 0.0, 1.0]])
        return coal.Transform3s(Ri, self.c[i] + Ri[:, 0] * (0.5 * self.geometries[i].radius))

    def evaluate(
        self, T: list[coal.Transform3s]
    ) -> tuple[np.ndarray, tuple[float, np.ndarray, np.ndarray, np.ndarray]]:
        """(∇_φ f, (d, p₁, p₂, n)) at placements T; f'_A = −n·(a_A × (p₁ − c_A)), f'_B = n·(a_B × (p₂ − c_B))."""
        res = self.result
        res.clear()  # a DistanceResult keeps the minimum over the queries it has seen
        d = coal.distance(self.shapes[0], T[0], self.shapes[1], T[1], _SLAB_REQUEST, res)
        p1, p2 = np.array(res.getNearestPoint1()), np.array(res.getNearestPoint2())
        n = (p2 - p1) / d
        g = []
        if self.cyl[0]:
            g.append(-_triple(n, self.R[0][:, 2], p1 - self.c[0]))
        if self.cyl[1]:
            g.append(_triple(n, self.R[1][:, 2], p2 - self.c[1]))
        return np.array(g), (d, p1, p2, n)

    def initial_angles(self, points: tuple[np.ndarray, np.ndarray]) -> np.ndarray:
        """φ₀ of each cylinder: the polar angle of Coal's witness point in its frame."""
        phi = np.zeros(2)
        for i in self.var:
            loc = self.R[i].T @ (points[i] - self.c[i])
            phi[i] = math.atan2(loc[1], loc[0])
        return phi


def refine_pair(
    geometries: tuple[coal.CollisionGeometry, coal.CollisionGeometry],
    rotations: tuple[np.ndarray, np.ndarray],
    translations: tuple[np.ndarray, np.ndarray],
    p1: np.ndarray,
    p2: np.ndarray,
    d: float,
    *,
    tolerance: float,
) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
    """Exact (p₁, p₂, n) of a separated cylinder pair by Newton on the slab angles (module doc).

    Parameters
    ----------
    geometries, rotations, translations:
        The two shapes and their world placements (geometry 1 first).
    p1, p2, d:
        Coal's witness points and distance (the starting point, and the guard's reference).
    tolerance:
        Coal's GJK tolerance τ of (p1, p2, d).

    Returns
    -------
    (p₁, p₂, n) with ‖p₂ − p₁‖ the slab distance, or ``None`` when the refinement moved the distance
    by more than 2τ(1 + d) or failed (Coal's answer is then kept by the caller).
    """
    prob = _SlabProblem(geometries, rotations, translations)
    phi = prob.initial_angles((p1, p2))
    T = [prob.transform(0, phi[0]), prob.transform(1, phi[1])]
    g, out = prob.evaluate(T)
    for _ in range(_ITERATIONS):
        H = np.empty((g.size, g.size))
        for j, i in enumerate(prob.var):
            Th = list(T)
            Th[i] = prob.transform(i, phi[i] + _H)
            H[:, j] = (prob.evaluate(Th)[0] - g) / _H
        if not (np.isfinite(H).all() and np.isfinite(g).all()):  # a slab query failed (touching, EPA)
            return None
        step = -np.linalg.lstsq(0.5 * (H + H.T), g, rcond=1e-8)[0]
        for j, i in enumerate(prob.var):
            phi[i] += step[j]
            T[i] = prob.transform(i, phi[i])
        g, out = prob.evaluate(T)
        if float(np.abs(step).max()) < _STEP_TOL:
            break
    dr, q1, q2, n = out
    ok = math.isfinite(dr) and abs(dr - d) <= 2.0 * tolerance * (1.0 + abs(d)) + 1e-12 and np.isfinite(n).all()
    return (q1, q2, n) if ok else None
