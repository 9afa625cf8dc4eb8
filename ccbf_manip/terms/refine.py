"""Exact witness points and normals for separated pairs involving a cylinder (∇F_i to 1e-5).

GJK's witnesses on a cylinder's curved support are off by ~√(2ρτ); Newton over the cylinder's
planar half-sections (each an exact polytope query) makes them exact. Why and how, with the
measurements: docs/terms.md, "Exact witnesses of cylinder pairs".
"""

from __future__ import annotations

import math

import coal
import numpy as np
import pinocchio as pin

__all__ = ["REFINABLE_PARTNERS", "refinable", "refine_pair"]

#: Partner shapes of a cylinder whose slab queries are exact (polytopes ⊕ swept sphere, and
#: cylinders through their own slabs). A Sphere partner is left out: Coal's point-vs-cylinder GJK
#: already gives normals exact to 1e-11 (measured), so refining it would only cost time.
REFINABLE_PARTNERS = (coal.Box, coal.Capsule, coal.Cylinder, coal.ConvexBase)

#: GJK tolerance of the slab queries: polytope–polytope GJK stops on the exact simplex well before
#: the criterion binds. Not lower: at 1e-14 Coal returns d = 0 for separated slab–hull pairs
#: (measured on baxter: 17 of 61 angles around a rim contact at d = 0.13 mm; none at 1e-12, 1e-13).
_SLAB_REQUEST = coal.DistanceRequest()
_SLAB_REQUEST.gjk_tolerance = 1e-12
_SLAB_REQUEST.gjk_initial_guess = coal.GJKInitialGuess.DefaultGuess

#: Forward-difference step (rad) of f''; most Newton steps; stop once the predicted next step Δφ
#: bounds the relative normal error Δφ·L/d below this (the ∇F target is 1e-5).
_H = 1e-6
_ITERATIONS = 4
_STEP_TOL = 1e-8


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


def _triple(a: list[float], b: list[float], c: list[float]) -> float:
    """The triple product a · (b × c) on Python floats (np.cross costs ~10 µs on 3-vectors)."""
    return a[0] * (b[1] * c[2] - b[2] * c[1]) + a[1] * (b[2] * c[0] - b[0] * c[2]) + a[2] * (b[0] * c[1] - b[1] * c[0])


def _solve_sym(H: list[list[float]], g: list[float]) -> list[float] | None:
    """The step x = −H⁺ g for a symmetric 1 × 1 or 2 × 2 H (pseudo-inverse: a flat direction gets no step).

    ``None`` when H is not positive on the directions it keeps (not at a minimum: the caller stops).
    """
    if len(g) == 1:
        h = H[0][0]
        return [-g[0] / h] if h > 0.0 else None
    a, b, c = H[0][0], 0.5 * (H[0][1] + H[1][0]), H[1][1]
    # eigen-decomposition of [[a, b], [b, c]]: λ± = m ± r, eigenvector (cos t, sin t) of λ+
    m, r = 0.5 * (a + c), math.hypot(0.5 * (a - c), b)
    t = 0.5 * math.atan2(2.0 * b, a - c)
    vecs = ((math.cos(t), math.sin(t)), (-math.sin(t), math.cos(t)))
    x = [0.0, 0.0]
    for lam, v in zip((m + r, m - r), vecs, strict=True):
        if abs(lam) <= 1e-8 * (abs(m) + r):
            continue  # flat direction (e.g. a cap face lying on the other shape): left alone
        if lam < 0.0:
            return None
        coef = -(v[0] * g[0] + v[1] * g[1]) / lam
        x[0] += coef * v[0]
        x[1] += coef * v[1]
    return x


class _SlabProblem:
    """f(φ) = d(Q_0(φ_0), Q_1(φ_1) or shape 1) in the frame of a cylinder "0", with its gradient.

    Shape 0 is a cylinder (the caller's geometry ``k0``); shape 1 is the other geometry, placed
    by M₀₁ in shape 0's frame. In that frame a = e_z and c = 0, so
    f'_0 = −n·(e_z × p₀) = n_x p₀_y − n_y p₀_x (n from shape 0 to shape 1, p₀ its witness point).
    Placements are built with Pinocchio's SE3 (C++) and mutated in place: ~1 µs per query
    besides Coal's own ~0.7 µs.
    """

    def __init__(self, g0: coal.Cylinder, g1: coal.CollisionGeometry, M01: pin.SE3) -> None:
        self.cyl1 = type(g1) is coal.Cylinder
        self.shapes = (_slab(g0), _slab(g1) if self.cyl1 else g1)
        self.hr0 = 0.5 * g0.radius
        self.M01 = M01
        self.T0 = coal.Transform3s()
        self.T1 = coal.Transform3s(M01)
        if self.cyl1:
            self.hr1 = 0.5 * g1.radius
            self.axis1, self.centre1 = M01.rotation[:, 2].tolist(), M01.translation.tolist()
        self.result = _RESULT

    def place0(self, phi: float, T: coal.Transform3s) -> None:
        """T ← placement of Q_0(φ) in its own frame: R_z(φ), centre (r/2)(cos φ, sin φ, 0)."""
        T.setRotation(pin.utils.rotate("z", phi))
        T.setTranslation(np.array([self.hr0 * math.cos(phi), self.hr0 * math.sin(phi), 0.0]))

    def place1(self, phi: float, T: coal.Transform3s) -> None:
        """T ← placement of Q_1(φ) = M₀₁ · (R_z(φ), (r/2)(cos φ, sin φ, 0)) (cylinder 1 only)."""
        local = pin.SE3(pin.utils.rotate("z", phi), np.array([self.hr1 * math.cos(phi), self.hr1 * math.sin(phi), 0.0]))
        M = self.M01 * local
        T.setRotation(M.rotation)
        T.setTranslation(M.translation)

    def evaluate(self, T0: coal.Transform3s, T1: coal.Transform3s) -> tuple[list[float], tuple]:
        """(∇_φ f, (d, p₀, p₁)) at placements (T0, T1); f'_1 = n·(a₁ × (p₁ − c₁)) for a cylinder 1."""
        res = self.result
        res.clear()  # a DistanceResult keeps the minimum over the queries it has seen
        d = coal.distance(self.shapes[0], T0, self.shapes[1], T1, _SLAB_REQUEST, res)
        P0, P1 = res.getNearestPoint1(), res.getNearestPoint2()
        if not d > 0.0:  # touching or failed (seen: 0 on baxter): the caller gives up on NaN
            return [math.nan] * (1 + self.cyl1), (d, P0, P1)
        a, b = P0.tolist(), P1.tolist()
        n = [(b[0] - a[0]) / d, (b[1] - a[1]) / d, (b[2] - a[2]) / d]
        g = [n[0] * a[1] - n[1] * a[0]]
        if self.cyl1:
            c = self.centre1
            g.append(_triple(n, self.axis1, [b[0] - c[0], b[1] - c[1], b[2] - c[2]]))
        return g, (d, P0, P1)

    def hessian(self, phi: list[float], g: list[float]) -> list[list[float]]:
        """H[row][col] = ∂g_row/∂φ_col by forward differences of step ``_H`` (one query per cylinder)."""
        T = coal.Transform3s()
        self.place0(phi[0] + _H, T)
        cols = [[(x - y) / _H for x, y in zip(self.evaluate(T, self.T1)[0], g, strict=True)]]
        if self.cyl1:
            self.place1(phi[1] + _H, T)
            cols.append([(x - y) / _H for x, y in zip(self.evaluate(self.T0, T)[0], g, strict=True)])
        return [list(row) for row in zip(*cols, strict=True)]


_RESULT = coal.DistanceResult()


def refine_pair(
    geometries: tuple[coal.CollisionGeometry, coal.CollisionGeometry],
    placements: tuple[pin.SE3, pin.SE3],
    p1: np.ndarray,
    p2: np.ndarray,
    d: float,
    *,
    tolerance: float,
) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
    """Exact (p₁, p₂, n) of a separated cylinder pair by Newton on the slab angles (module doc).

    Chord-Newton in the frame of the (first) cylinder: f'' by one forward difference at φ₀ (one
    query per cylinder), then steps φ ← φ − f''⁻¹ f'(φ) (one query each) until the predicted next
    step bounds the relative normal error below ``_STEP_TOL``. From Coal's φ₀ (error ~1e-4 rad)
    that is one step (measured on random scenes: 3 slab queries against a polytope, 4 for two
    cylinders).

    Args:
        geometries: The two shapes (geometry 1 first).
        placements: Their world placements.
        p1: Coal's witness point on geometry 1 (the starting point).
        p2: Coal's witness point on geometry 2.
        d: Coal's distance (the guard's reference).
        tolerance: Coal's GJK tolerance τ of (p1, p2, d).

    Returns:
        (p₁, p₂, n) with ‖p₂ − p₁‖ the slab distance, or ``None`` when the refinement moved the distance
        by more than 2τ(1 + d), did not converge or failed (Coal's answer is then kept by the caller).
    """
    k0 = 0 if type(geometries[0]) is coal.Cylinder else 1
    k1 = 1 - k0
    M0 = placements[k0]
    prob = _SlabProblem(geometries[k0], geometries[k1], M0.actInv(placements[k1]))
    pts = (p1, p2)
    a = M0.actInv(pts[k0])
    phi = [math.atan2(a[1], a[0]), 0.0]
    prob.place0(phi[0], prob.T0)
    if prob.cyl1:
        b = placements[k1].actInv(pts[k1])
        phi[1] = math.atan2(b[1], b[0])
        prob.place1(phi[1], prob.T1)
    g, out = prob.evaluate(prob.T0, prob.T1)
    H = prob.hessian(phi, g)
    # the relative normal error is ≲ |Δφ|·L/d (L = largest cylinder dimension): stop once the next
    # Newton step predicts less than _STEP_TOL of it, without taking that step
    L = max(geometries[k0].radius, geometries[k0].halfLength)
    if prob.cyl1:
        L = max(L, geometries[k1].radius, geometries[k1].halfLength)
    lever = L / max(d, 1e-9)
    for it in range(_ITERATIONS + 1):
        if not all(math.isfinite(x) for row in H for x in row + g):  # a slab query failed (touching, EPA)
            return None
        step = _solve_sym(H, g)
        if step is None:
            return None
        if max(abs(s) for s in step) * lever < _STEP_TOL:
            break
        if it == _ITERATIONS:
            return None  # not converged: keep Coal's answer
        phi[0] += step[0]
        prob.place0(phi[0], prob.T0)
        if prob.cyl1:
            phi[1] += step[1]
            prob.place1(phi[1], prob.T1)
        g, out = prob.evaluate(prob.T0, prob.T1)
    dr, P0, P1 = out
    if not (math.isfinite(dr) and dr > 0.0 and abs(dr - d) <= 2.0 * tolerance * (1.0 + abs(d)) + 1e-12):
        return None
    w0, w1 = M0.act(np.asarray(P0)), M0.act(np.asarray(P1))  # back to the world frame
    q1, q2 = (w0, w1) if k0 == 0 else (w1, w0)
    return q1, q2, (q2 - q1) / dr
