"""Exact witnesses of cylinder pairs (ccbf_manip/terms/refine.py).

* the refined normal equals the gradient of the distance with respect to a translation of the
  second shape (envelope theorem: ∂d/∂t₂ = n), from Richardson central differences of Coal's
  distance, for a cylinder against every partner type and in both query orders, where Coal's own
  normal is off by up to ~3e-5;
* rim–rim contact of two cylinders against a brute-force minimisation over the two rim angles
  (the differences of Coal's cylinder–cylinder distance are too noisy there);
* the guard: a start on the far side of the cylinder never returns another local minimum;
* the term: d (hence F) is unchanged, only the witnesses and ∇F rows move.
"""

from __future__ import annotations

import coal
import numpy as np
import pinocchio as pin
import pytest

from ccbf_manip import DistanceField
from ccbf_manip.scene import Box, ConvexMesh, Cylinder, Scene
from ccbf_manip.terms import refine
from ccbf_manip.terms.term import KinematicState


def _query(g1, M1, g2, M2, tol=1e-10):
    req = coal.DistanceRequest()
    req.gjk_tolerance = tol
    res = coal.DistanceResult()
    d = coal.distance(g1, coal.Transform3s(M1), g2, coal.Transform3s(M2), req, res)
    return d, np.array(res.getNearestPoint1()), np.array(res.getNearestPoint2())


def _fd_normal(g1, M1, g2, M2, h):
    """∂d/∂t₂ by Richardson-extrapolated central differences (tolerance 1e-12 distances)."""
    n = np.zeros(3)
    for k in range(3):
        e = np.zeros(3)

        def f(s, e=e, k=k):
            e[k] = s
            return _query(g1, M1, g2, pin.SE3(M2.rotation, M2.translation + e), 1e-12)[0]

        n[k] = (4 * (f(h) - f(-h)) / (2 * h) - (f(2 * h) - f(-2 * h)) / (4 * h)) / 3
    return n


def _partners(rng):
    rounded = coal.Box(*rng.uniform(0.1, 0.3, 3))
    rounded.setSweptSphereRadius(0.02)
    hull = ConvexMesh.from_points("m", rng.normal(size=(30, 3)) * 0.08).geometry()
    return {
        "box": coal.Box(*rng.uniform(0.05, 0.3, 3)),
        "rounded box": rounded,
        "capsule": coal.Capsule(rng.uniform(0.03, 0.1), rng.uniform(0.1, 0.4)),
        "hull": hull,
        "cylinder": coal.Cylinder(rng.uniform(0.03, 0.1), rng.uniform(0.1, 0.4)),
    }


def _pose(rng, spread=0.3):
    return pin.SE3(pin.rpy.rpyToMatrix(*rng.uniform(-np.pi, np.pi, 3)), rng.uniform(-spread, spread, 3))


@pytest.mark.parametrize("order", ["cylinder first", "cylinder second"])
def test_refined_normal_is_the_distance_gradient(order):
    rng = np.random.default_rng(4)
    worst: dict[str, list[float]] = {}
    for _ in range(12):
        cyl, Mc = coal.Cylinder(rng.uniform(0.03, 0.1), rng.uniform(0.1, 0.4)), _pose(rng)
        for kind, other in _partners(rng).items():
            Mo = _pose(rng)
            G, M = ((cyl, other), (Mc, Mo)) if order == "cylinder first" else ((other, cyl), (Mo, Mc))
            d, p1, p2 = _query(G[0], M[0], G[1], M[1])
            if d < 2e-3:
                continue
            # the reference, where its two step sizes agree (a rim–rim contact makes Coal's own
            # cylinder–cylinder distance too noisy to differentiate: skipped, tested below)
            n1, n2 = _fd_normal(G[0], M[0], G[1], M[1], 1e-4), _fd_normal(G[0], M[0], G[1], M[1], 3e-4)
            if np.linalg.norm(n1 - n2) > 1e-7:
                continue
            out = refine.refine_pair(G, M, p1, p2, d, tolerance=1e-10)
            assert out is not None, (kind, d)
            q1, q2, n = out
            np.testing.assert_allclose(np.linalg.norm(q2 - q1), d, atol=2e-10 * (1 + d))
            coal_n = (p2 - p1) / d
            worst.setdefault(kind, [0.0, 0.0])
            worst[kind][0] = max(worst[kind][0], float(np.linalg.norm(n - n1)))
            worst[kind][1] = max(worst[kind][1], float(np.linalg.norm(coal_n - n1)))
    assert set(worst) == {"box", "rounded box", "capsule", "hull", "cylinder"}, worst
    for kind, (refined, coal_err) in worst.items():
        assert refined < 1e-6, (kind, refined)
        assert coal_err > 10 * refined, (kind, refined, coal_err)  # the test can tell the two apart


def test_rim_rim_contact_against_brute_force():
    """Two rims: the closest points (θ_A, θ_B) by dense search + golden refinement of |p_A − p_B|."""
    rng = np.random.default_rng(0)
    A, B, MA = coal.Cylinder(0.07, 0.22), coal.Cylinder(0.1, 0.3), pin.SE3.Identity()

    def on_rim(cyl, M, p):
        loc = M.actInv(p)
        return abs(abs(loc[2]) - cyl.halfLength) < 1e-12 and abs(np.hypot(loc[0], loc[1]) - cyl.radius) < 1e-12

    for _ in range(500):  # a random pose whose closest points are on both rims
        MB = _pose(rng, 0.4)
        d, p1, p2 = _query(A, MA, B, MB)
        out = refine.refine_pair((A, B), (MA, MB), p1, p2, d, tolerance=1e-10) if d > 2e-3 else None
        if out is not None and on_rim(A, MA, out[0]) and on_rim(B, MB, out[1]):
            break
    else:
        pytest.fail("no rim-rim pose found")
    q1, q2, n = out
    la, lb = MA.actInv(q1), MB.actInv(q2)

    def rim(M, r, z, t):
        return M.act(np.array([r * np.cos(t), r * np.sin(t), z]))

    def dist(ta, tb):
        return np.linalg.norm(rim(MA, A.radius, la[2], ta) - rim(MB, B.radius, lb[2], tb))

    ta, tb = np.arctan2(la[1], la[0]), np.arctan2(lb[1], lb[0])
    for width in (1e-2, 1e-4, 1e-6, 1e-8):  # coordinate search on shrinking grids
        for _ in range(3):
            grid = np.linspace(-width, width, 41)
            ta += grid[np.argmin([dist(ta + s, tb) for s in grid])]
            tb += grid[np.argmin([dist(ta, tb + s) for s in grid])]
    a, b = rim(MA, A.radius, la[2], ta), rim(MB, B.radius, lb[2], tb)
    n_ref = (b - a) / np.linalg.norm(b - a)
    assert np.linalg.norm(n - n_ref) < 1e-7
    assert np.linalg.norm((p2 - p1) / d - n_ref) > 10 * np.linalg.norm(n - n_ref)


def test_guard_keeps_coal_when_started_elsewhere():
    rng = np.random.default_rng(9)
    for _ in range(30):
        cyl, Mc = coal.Cylinder(0.08, 0.3), _pose(rng, 0.05)
        box, Mb = coal.Box(0.2, 0.2, 0.2), pin.SE3(np.eye(3), Mc.translation + rng.normal(size=3) * 0.3)
        d, p1, p2 = _query(cyl, Mc, box, Mb)
        if d < 2e-3:
            continue
        far = Mc.act(-Mc.actInv(p1))  # the antipode on the cylinder surface
        out = refine.refine_pair((cyl, box), (Mc, Mb), far, p2, d, tolerance=1e-10)
        if out is not None:  # converged back to the minimum, or gave up: never another point
            assert abs(np.linalg.norm(out[1] - out[0]) - d) <= 2e-10 * (1 + d)


def test_term_keeps_distances_and_refines_rows(get_robot):
    robot = get_robot("panda")
    rng = np.random.default_rng(2)
    scene = Scene(
        [
            Cylinder("c", 0.06, 0.4, pose=pin.SE3(np.eye(3), np.array([0.45, 0.1, 0.5]))),
            Box("b", (0.1, 0.1, 0.1), pose=pin.SE3(np.eye(3), np.array([-0.4, 0.3, 0.4]))),
        ]
    )
    field = DistanceField(robot, scene, joint_limits=False)
    q = robot.random_configuration(rng)
    ev = field.evaluate(q)
    refined = field.pairs.refined
    assert refined.any() and not refined.all()  # the cylinder's pairs only
    assert all(" | c" in lab for lab, r in zip(field.pairs.labels, refined, strict=True) if r)
    pairs = field.pairs
    state = KinematicState.compute(robot.model, robot.model.createData(), q)
    rec = pairs.evaluate(state)
    coal_rows = pairs.gradients(state, rec, np.arange(refined.size), exact_below=-np.inf).rows  # Coal's witnesses
    np.testing.assert_array_equal(ev.values, rec.values)  # d itself is Coal's in both
    # (the compiled rows kernel may serve coal_rows: summation order, ~1e-17)
    np.testing.assert_allclose(ev.jacobian[~refined], coal_rows[~refined], rtol=1e-12, atol=1e-15)
    separated = refined & (ev.values[: refined.size] > 2e-3)
    assert np.abs(ev.jacobian[separated] - coal_rows[separated]).max() > 1e-9
