"""Checked Coal distances (ccbf_manip/terms/checks.py and the repair ladder, terms/repair.py).

* consistency: the Kinova case (an off-manifold q) is flagged by the checker, the two query orders
  disagree there and agree (to the tolerance) on valid configurations; the field rejects such a q;
* repair: a corrupted result is re-queried and fixed, an unfixable one becomes NaN with one warning;
* support test: witness points are support points for every primitive and a hull;
* finite-difference contract: every ∇F_i (obstacle pairs against random scenes of every primitive
  and a ConvexMesh, and self pairs) against Richardson-extrapolated central differences.
"""

from __future__ import annotations

import warnings

import coal
import numpy as np
import pinocchio as pin
import pytest
from conftest import random_scene
from contract.fd import central_differences

from ccbf_manip import DistanceField, load_robot, registry
from ccbf_manip.exceptions import ConfigurationError
from ccbf_manip.scene import ConvexMesh, Scene, Sphere
from ccbf_manip.terms import checks

pytestmark = pytest.mark.filterwarnings("ignore::DeprecationWarning")


def _placements(robot, q):
    data = robot.model.createData()
    pin.framesForwardKinematics(robot.model, data, q)
    gd = pin.GeometryData(robot.collision_model)
    pin.updateGeometryPlacements(robot.model, data, robot.collision_model, gd)
    return gd.oMg


def _query(g1, M1, g2, M2, tol=1e-6):
    req = coal.DistanceRequest()
    req.gjk_tolerance = tol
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


def _flag(r):
    d, p1, p2, n = r
    return bool(
        checks.inconsistent(np.array([d]), p1[None], p2[None], n[None], checks.PairCheck.for_tolerance(1e-6))[0]
    )


# ------------------------------------------------------------------ the Kinova case
def test_kinova_off_manifold_result_is_flagged_and_query_orders_disagree(get_robot):
    robot = get_robot("kinova")
    rng = np.random.default_rng(3)
    # what a new user does: uniform between the limits; the (cos, sin) pairs of the continuous joints are then not unit
    q = rng.uniform(robot.lower, robot.upper)
    oMg = _placements(robot, q)
    hand = robot.collision_model.geometryObjects[6].geometry
    ball, M_ball = coal.Sphere(0.05), pin.SE3(np.eye(3), oMg[6].translation + np.array([0.15, 0.1, 0.05]))
    first = _query(hand, oMg[6], ball, M_ball)
    swapped = _query(ball, M_ball, hand, oMg[6])
    assert _flag(first), "the checker must flag the self-contradicting result"
    assert not _flag(swapped)
    assert abs(first[0] - swapped[0]) > 1e-3  # the bug: the query order changes the answer
    with pytest.raises(ConfigurationError, match="j2s6s200_joint_1"):
        DistanceField(robot, Scene([Sphere("s", 0.05, pose=M_ball)]))(q)
    DistanceField(robot, Scene([Sphere("s", 0.05, pose=M_ball)]))(pin.normalize(robot.model, q))


@pytest.mark.parametrize("name", ["kinova", "panda", "ur5", "z1"])
def test_query_order_swap_agrees_on_valid_configurations(get_robot, name):
    robot = get_robot(name)
    rng = np.random.default_rng(7)
    check = checks.PairCheck.for_tolerance(1e-6)
    for _ in range(3):
        q = robot.random_configuration(rng)
        oMg = _placements(robot, q)
        centre = np.mean([M.translation for M in oMg], axis=0)
        scene = random_scene(rng, centre, 0.4)
        for obs in scene:
            M = pin.SE3(obs.pose)
            for i, go in enumerate(robot.collision_model.geometryObjects):
                a = _query(go.geometry, oMg[i], obs.geometry(), M)
                b = _query(obs.geometry(), M, go.geometry, oMg[i])
                assert not checks.inconsistent(np.array([a[0]]), a[1][None], a[2][None], a[3][None], check)[0]
                if a[0] > 0 and b[0] > 0:  # EPA depths differ by up to its tolerance: compare separated pairs
                    assert abs(a[0] - b[0]) <= 1e-5, (go.name, obs.name, a[0], b[0])


# ------------------------------------------------------------------ repair
def _stored(field):
    """(d, p₁, p₂, n) of every pair as Coal stored them in the last query."""
    res = field.pairs.kernel.results
    d = np.array([r.min_distance for r in res])
    p1 = np.array([r.getNearestPoint1() for r in res])
    p2 = np.array([r.getNearestPoint2() for r in res])
    n = np.array([r.normal for r in res])
    return d, p1, p2, n


def test_repair_fixes_a_corrupted_result_and_marks_an_unfixable_one(get_robot):
    robot = get_robot("panda")
    scene = Scene([Sphere("ball", 0.08, pose=pin.SE3(np.eye(3), np.array([0.4, 0.0, 0.6])))])
    field = DistanceField(robot, scene)
    field(robot.q0)
    ladder = field.pairs.ladder
    k = len(field.pairs.labels)
    idx = np.arange(k)
    d, p1, p2, n = _stored(field)
    check = ladder.check
    assert not checks.inconsistent(d, p1, p2, n, check).any()
    good = d.copy()
    d[0] += 0.05  # corrupted: the distance no longer matches the witness points
    n[1] *= 0.45  # corrupted normal (the Kinova signature)
    assert checks.inconsistent(d, p1, p2, n, check).tolist() == [True, True] + [False] * (k - 2)
    before = check.repaired
    n_out, pts = ladder.repair(idx, d, n, np.concatenate((p1, p2)))
    np.testing.assert_allclose(d, good, atol=1e-6)
    assert check.repaired - before == 2 and check.failed == 0
    assert not checks.inconsistent(d, pts[:k], pts[k:], n_out, check).any()

    # unfixable: the geometry placement itself is broken (NaN) -> NaN, one warning per pair label
    gd = field.geometry_data
    gid = int(field.pairs.pair_geoms[2][0])
    gd.oMg[gid] = pin.SE3(np.eye(3), np.full(3, np.nan))
    d2, n2, p2b = d.copy(), n_out.copy(), pts.copy()
    n2[2] *= 0.45
    with pytest.warns(RuntimeWarning, match=field.pairs.labels[2]):
        n3, _ = ladder.repair(idx, d2, n2, p2b)
    assert np.isnan(d2[2]) and np.isnan(n3[2]).all() and check.failed == 1
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # the same label is not reported twice
        ladder.repair(idx, d2, n3, p2b)
    assert check.failed == 2


def test_failed_witnesses_and_inconsistent_results_climb_the_same_ladder(get_robot):
    """A non-finite witness (Coal's NaN case) and an inconsistent normal in one call: both repaired
    by the same rungs, the consistent rows untouched."""
    robot = get_robot("panda")
    scene = Scene([Sphere("ball", 0.08, pose=pin.SE3(np.eye(3), np.array([0.4, 0.0, 0.6])))])
    field = DistanceField(robot, scene)
    field(robot.q0)
    ladder = field.pairs.ladder
    d, p1, p2, n = _stored(field)
    k = d.size
    good = d.copy()
    p1[0] = np.nan
    n[3] *= 0.45
    pts = np.concatenate((p1, p2))
    assert ladder.suspect(d, n, pts, derived=False)
    n_out, pts_out = ladder.repair(np.arange(k), d, n, pts)
    assert np.all(np.isfinite(pts_out)) and np.all(np.isfinite(n_out))
    np.testing.assert_allclose(d, good, atol=1e-6)
    untouched = np.setdiff1d(np.arange(k), [0, 3])
    np.testing.assert_array_equal(pts_out[untouched], p1[untouched])
    np.testing.assert_array_equal(n_out[untouched], n[untouched])
    assert ladder.check.repaired >= 2


def test_field_hook_repairs_inside_evaluate(get_robot):
    """A result corrupted between Coal and the gradient rows is re-queried by the term's ladder."""
    robot = get_robot("panda")
    scene = Scene([Sphere("ball", 0.08, pose=pin.SE3(np.eye(3), np.array([0.4, 0.0, 0.6])))])
    field = DistanceField(robot, scene)
    ref = field(robot.q0)
    k = len(field.pairs.labels)
    d = field.pair_distances(robot.q0)[:k]
    _, p1, p2, _ = _stored(field)
    pts = np.concatenate((p1, p2))
    n = (pts[k:] - pts[:k]) / d[:, None]
    n[3] *= 0.45
    d_in = d.copy()
    n_out, _ = field.pairs.ladder.repair(np.arange(k), d_in, n, pts)
    np.testing.assert_allclose(np.linalg.norm(n_out, axis=1), 1.0, atol=1e-9)
    np.testing.assert_allclose(d_in, ref.values[:k], atol=1e-9)


# ------------------------------------------------------------------ support test
def test_witness_points_are_support_points_for_every_primitive(get_robot):
    robot = get_robot("ur5")
    rng = np.random.default_rng(11)
    q = robot.random_configuration(rng)
    oMg = _placements(robot, q)
    centre = np.mean([M.translation for M in oMg], axis=0)
    scene = random_scene(rng, centre, 0.4)
    scene.add(ConvexMesh.from_points("mesh", rng.normal(size=(30, 3)) * 0.08, pose=pin.SE3(np.eye(3), centre + 0.3)))
    worst = 0.0
    for obs in scene:
        M = pin.SE3(obs.pose)
        for i, go in enumerate(robot.collision_model.geometryObjects):
            d, p1, p2, n = _query(go.geometry, oMg[i], obs.geometry(), M, tol=1e-10)
            if d > 1e-3:
                err = checks.off_support((go.geometry, obs.geometry()), (oMg[i], M), p1, p2, n, tol=1e-10)
                assert np.isfinite(err)
                worst = max(worst, err)
    assert worst < 1e-6
    # a point that is not a support point is caught
    g, M = coal.Box(0.2, 0.2, 0.2), pin.SE3.Identity()
    u = np.array([1.0, 0.0, 0.0])
    assert checks.support_value(g, M, u) == pytest.approx(0.1)
    err = checks.off_support(
        (g, coal.Sphere(0.1)),
        (M, pin.SE3(np.eye(3), np.array([1.0, 0, 0]))),
        np.array([0.05, 0, 0]),
        np.array([0.9, 0, 0]),
        u,
        tol=1e-9,
    )
    assert err == pytest.approx(0.05)


# ------------------------------------------------------------------ finite-difference contract
def _scene_around(robot, q, rng):
    oMg = _placements(robot, q)
    P = np.array([M.translation for M in oMg])
    centre, half = P.mean(0), np.ptp(P, 0) / 2 + 0.1
    scale = min(1.0, max(0.2, float(np.ptp(P, 0).max())))
    scene = random_scene(rng, centre, half, scale=scale)
    R = pin.rpy.rpyToMatrix(*rng.uniform(-np.pi, np.pi, 3))
    pts = rng.normal(size=(30, 3)) * 0.08 * scale
    scene.add(ConvexMesh.from_points("obs_mesh", pts, pose=pin.SE3(R, centre + rng.uniform(-half, half))))
    return scene


def _fd(field, model, q, h):
    return central_differences(lambda x: field(x).values, q, h, model)


#: Relative error allowed on every ∇F_i of a separated pair. Cylinder pairs included: their witnesses
#: are refined exactly (ccbf_manip/terms/refine.py; before: 1e-4..6e-3 at tolerance 1e-10).
RTOL = 1e-5


def _richardson(field, model, q, h):
    """O(h⁴) central differences from steps h and 2h (the 2h set is returned for reuse)."""
    J1, J2 = _fd(field, model, q, h), _fd(field, model, q, 2 * h)
    return (4 * J1 - J2) / 3, J2


def fd_contract(robot, *, samples: int = 2, seed: int = 0, tolerance: float | None = None):
    """Every ∇F_i of separated pairs (d > 2 mm) against Richardson central differences of a 1e-12 field.

    Entries where a feature switch (the closest features change) lies within the stencil are not
    differentiable there and are skipped: they are found by comparing three extrapolations, from
    steps (h, 2h), (2h, 4h) and (h/4, h/2). The third set is needed: measured on so101 (seed 1, third
    sample), an entry of ``lower_arm_link_0 | obs_sphere`` (a hull whose closest feature to the sphere
    changes inside the stencil) had the (h, 2h) and (2h, 4h) sets agreeing to 9.5e-7 yet 2.3e-5 away
    from ∇F, which the (h/4, h/2) set matches to 3e-13: an artefact of the stencil, not of ∇F.
    """
    rng = np.random.default_rng(seed)
    kw = {} if tolerance is None else {"tolerance": tolerance}
    worst = {"exact": 0.0, "curved": 0.0}
    for _ in range(samples):
        q = robot.random_configuration(rng)
        scene = _scene_around(robot, q, rng)
        field = DistanceField(robot, scene, self_collision=True, joint_limits=False, **kw)
        ref = DistanceField(robot, scene, self_collision=True, joint_limits=False, tolerance=1e-12)
        ev = field(q)
        assert np.isfinite(ev.jacobian).all()
        h = 5e-4
        R1, J2 = _richardson(ref, robot.model, q, h)
        R2 = (4 * J2 - _fd(ref, robot.model, q, 4 * h)) / 3
        R3, _ = _richardson(ref, robot.model, q, h / 4)
        scale = np.maximum(np.abs(R1).max(axis=1, keepdims=True), 1e-3)
        # the (h/4, h/2) set carries 4x the rounding noise of the ref distances (~1e-12 / h): 3e-6 there
        smooth = (np.abs(R1 - R2) <= 1e-6 * scale) & (np.abs(R1 - R3) <= 3e-6 * scale)
        assert smooth.mean() >= 0.7, f"too many non-smooth entries ({(~smooth).sum()} of {smooth.size})"
        gos = field.geometry_model.geometryObjects
        curved = np.array(
            [any(isinstance(gos[int(g)].geometry, coal.Cylinder) for g in pg) for pg in field.pairs.pair_geoms]
        )
        rel = np.where(smooth & (ev.values > 2e-3)[:, None], np.abs(ev.jacobian - R1) / scale, 0.0).max(axis=1)
        for kind, mask in (("exact", ~curved), ("curved", curved)):
            if mask.any():
                worst[kind] = max(worst[kind], float(rel[mask].max()))
        bad = np.flatnonzero(rel > RTOL)
        assert bad.size == 0, [(field.labels[i], rel[i]) for i in bad[:5]]
    return worst


FAST = ["ur5", "kinova", "so101", "planar_4dof", "point_2d", "panda_collision"]
SLOW = sorted(set(registry.robot_names()) - set(FAST) - {"drones5"})


@pytest.mark.parametrize("name", FAST)
def test_fd_contract_registry(get_robot, name):
    fd_contract(get_robot(name), samples=1)


@pytest.mark.slow
@pytest.mark.parametrize("name", SLOW + FAST)
def test_fd_contract_registry_slow(get_robot, name):
    fd_contract(get_robot(name), samples=3, seed=1)


#: example-robot-data URDFs outside the registry (floating bases are bolted to the world: fine here)
ERD = {
    "tiago": ("tiago_description/robots/tiago.urdf", {}),
    "anymal": ("anymal_b_simple_description/robots/anymal.urdf", {}),
    "baxter": ("baxter_description/urdf/baxter.urdf", {}),
    "solo12": ("solo_description/robots/solo12.urdf", {}),
    "pr2": ("pr2_description/urdf/pr2.urdf", {}),
}


@pytest.mark.slow
@pytest.mark.parametrize("name", sorted(ERD))
def test_fd_contract_example_robot_data(name):
    share = registry.erd_share_dir()
    path, kw = ERD[name]
    robot = load_robot(share / "example-robot-data" / "robots" / path, package_dirs=[share], **kw)
    fd_contract(robot, samples=1)


def test_degenerate_contact_is_repaired_by_a_tiny_shift():
    """A sphere centred exactly on a cylinder link's cap centre (found by hypothesis): Coal
    returns a zero normal and coincident witness points; the repair's shifted query gives a
    consistent, finite result instead of NaN."""
    from strategies import ChainSpec, LinkSpec, load_urdf_text, make_obstacles, serial_chain_urdf

    link = dict(joint="revolute", axis=(0.0, 0.0, 1.0), length=0.5, size=0.03125, rpy=(0.0, 0.0, 0.0))
    chain = ChainSpec(links=(LinkSpec(shape="cylinder", **link), LinkSpec(shape="box", **link)))
    from ccbf_manip.terms import CollisionPairs, KinematicState

    robot = load_urdf_text(serial_chain_urdf(chain))
    scene = make_obstacles([("sphere", (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), (0.25,))])
    # the cylinder spins on its own axis through the sphere: a constant overlap, out of D
    field = DistanceField(robot, scene)
    assert [e.reason for e in field.constant_overlaps] == ["invariant"]

    class KeepAll(CollisionPairs):  # keep the pair, to reach Coal's degenerate answer
        def keeps_fixed_pairs(self, obstacle):
            return True

    pairs = KeepAll(robot, scene)
    q = robot.random_configuration(np.random.default_rng(0))
    state = KinematicState.compute(robot.model, robot.model.createData(), q)
    pairs.pair_distances(state)
    assert np.linalg.norm(np.asarray(pairs.kernel.results[0].normal)) == 0.0  # the degenerate Coal answer
    values = pairs.evaluate(state)
    idx = np.arange(values.values.size)
    rows = pairs.gradients(state, values, idx)
    f = rows.revised.values if rows.revised is not None else values.values
    assert np.all(np.isfinite(f)) and np.all(np.isfinite(rows.rows))
    assert f[0] < 0 and abs(np.linalg.norm(np.diff(rows.witnesses[0], axis=0)) - abs(f[0])) < 1e-9


def test_slightly_off_manifold_q_is_normalised_not_nan(get_robot):
    """A continuous joint's (cos θ, sin θ) rounded to 6 decimals (norm 1 ± 1e-6, e.g. a q read
    from a file) is projected back: every pair stays consistent and D matches the exact q."""
    robot = get_robot("kinova")
    q = robot.random_configuration(np.random.default_rng(4))
    rounded = np.round(q, 6)
    field = DistanceField(robot, None, self_collision=True)
    exact, near = field.evaluate(q), field.evaluate(rounded)
    assert np.isfinite(near.D) and np.all(np.isfinite(near.values))
    assert abs(near.D - exact.D) < 1e-5
