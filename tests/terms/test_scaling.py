"""ccbf_manip.terms.scaling: always-close self pairs and short joint ranges do not cap D."""

from __future__ import annotations

import numpy as np

import ccbf_manip as cm
from ccbf_manip.registry import erd_share_dir
from ccbf_manip.terms.scaling import CLOSE, REFERENCE, joint_limit_gains


def _free_panda():
    share = erd_share_dir()
    urdf = share / "example-robot-data/robots/panda_description/urdf/panda.urdf"
    return cm.load_robot(urdf, package_dirs=share, grippers="free")


def test_short_joint_ranges_get_a_gain_that_lifts_them():
    robot = _free_panda()
    gains = joint_limit_gains(robot.model)
    names = [n for n in robot.joint_names]  # every joint is 1-DoF with limits here
    finger = names.index("panda_finger_joint1")
    assert gains[finger] == REFERENCE / 0.02  # range 0–0.04 m: 0.1 at mid-range on both rows
    assert np.all(np.delete(gains, finger) == 1.0)  # the arm's joints: g = 1 as before
    field = cm.DistanceField(robot, None)
    mid = robot.q0.copy()
    mid[robot.model.idx_qs[robot.model.getJointId("panda_finger_joint1")]] = 0.02
    ev = field.evaluate(mid)
    rows = [k for k, lab in enumerate(field.labels) if lab.startswith("panda_finger_joint1")]
    assert np.allclose(ev.values[rows], REFERENCE)
    # the rows' gradients are the gain (finite differences agree with ±g)
    assert np.allclose(np.abs(ev.jacobian[rows]).sum(axis=1), REFERENCE / 0.02)


def test_always_close_self_pairs_are_scaled_and_keep_their_sign(get_robot):
    """Scales only the pairs that never exceed the band edge; F = s·d keeps the sign of d."""
    robot = _free_panda()
    field = cm.DistanceField(robot, None, self_collision=True, plateau_lift=False)
    plain = cm.DistanceField(robot, None, self_collision=True, self_pair_scale=False, plateau_lift=False)
    scale = field.pairs.pair_scale
    assert scale is not None and np.all(scale >= 1.0)
    lifted = np.flatnonzero(scale > 1.0)
    assert lifted.size  # the free fingers' pairs with the hand and link 7 stay within 5 cm
    dmax = robot.__dict__["_self_pair_max_distance"]  # the sampled largest distances (cached)
    for k in range(len(scale)):
        d = dmax[tuple(int(g) for g in field.pairs.pair_geoms[k])]
        assert scale[k] == (min(REFERENCE / d, 20.0) if d < CLOSE else 1.0)
    rng = np.random.default_rng(0)
    for _ in range(20):
        q = robot.random_configuration(rng)
        a, b = field.evaluate(q), plain.evaluate(q)
        n = len(scale)
        assert np.allclose(a.values[:n], scale * b.values[:n]) and np.all(
            np.sign(a.values[:n]) == np.sign(b.values[:n])
        )
        assert np.allclose(a.jacobian[:n], scale[:, None] * b.jacobian[:n])
    # the registry robots are untouched: none of their pairs stays within the band edge
    assert cm.DistanceField(get_robot("ur5"), None, self_collision=True).pairs.pair_scale is None
    assert CLOSE == 0.05


# ------------------------------------------------------------------ plateau pairs
def _table_scene():
    return cm.Scene([cm.Box("table", (1.5, 1.5, 0.1), pose=np.array([0.0, 0.0, -0.055]))])


def test_value_map_lift_keeps_sign_and_is_differentiated():
    """g(d) = d + a·(d⁺/m)^p: g(0) = 0, g' ≥ 1, the rows' factor is g' (×2|g| when squared)."""
    from ccbf_manip.terms._common import LIFT_POWER, ValueMap

    d = np.linspace(-0.1, 0.3, 81)
    lift, peak = np.full(d.size, 1.7), np.full(d.size, 0.25)
    for squared in (False, True):
        vm = ValueMap(squared, 1.0, None, lift, peak)
        f = vm(d)
        assert np.all(np.sign(f) == np.sign(d)) and np.all(np.diff(f) > 0)
        plain = ValueMap(squared, 1.0)(d)
        half = d <= 0.5 * 0.25  # below half the peak the lift is under 1.6e-5·a (d|d| moves by twice |d| that)
        assert np.allclose(f[half], plain[half], rtol=0.0, atol=1.6e-5 * 1.7 * (2 * 0.125 if squared else 1.0))
        g_peak = 0.25 + 1.7
        assert np.isclose(vm(np.full(d.size, 0.25))[0], g_peak * (g_peak if squared else 1.0))
        eps = 1e-7
        fd = (vm(d + eps) - vm(d - eps)) / (2 * eps)
        rows = vm.scale_rows(np.ones((d.size, 1)), d)[:, 0]
        assert np.allclose(rows, fd, rtol=1e-5, atol=1e-6)
    assert LIFT_POWER >= 8
    assert not ValueMap(False, 1.0, None, lift, peak).uniform and ValueMap(False, 1.0).uniform


def test_plateau_pairs_are_lifted_and_no_longer_flatten_grad_d(get_robot):
    """README table scene, registry panda: link 2's hub keeps its height over an open set of q."""
    from ccbf_manip.terms.scaling import PLATEAU_REFERENCE

    robot = get_robot("panda")
    field = cm.DistanceField(robot, _table_scene())
    plain = cm.DistanceField(robot, _table_scene(), plateau_lift=False)
    assert "panda_link2_0 | table" in field.pairs.plateau_pairs
    lifted = np.array([lab in field.pairs.plateau_pairs for lab in field.labels])
    n_pairs = len(field.pairs.labels)
    peak = field.pairs.value_map.peak
    rng = np.random.default_rng(1)
    flat = {"lift": 0, "plain": 0}
    kept = 0
    for _ in range(120):
        q = robot.random_configuration(rng)
        a, b = field.evaluate(q), plain.evaluate(q)
        if b.min_distance <= 0:
            continue
        kept += 1
        flat["lift"] += float(np.linalg.norm(a.gradient)) < 1e-3
        flat["plain"] += float(np.linalg.norm(b.gradient)) < 1e-3
        assert np.array_equal(a.values[~lifted], b.values[~lifted])
        assert np.all(np.sign(a.values[:n_pairs]) == np.sign(b.values[:n_pairs]))
        d = b.values[:n_pairs]
        low = lifted[:n_pairs] & (d <= 0.5 * peak)
        assert np.allclose(a.values[:n_pairs][low], d[low], rtol=0.0, atol=1.6e-5 * PLATEAU_REFERENCE)
        at_peak = lifted[:n_pairs] & (np.abs(d - peak) < 1e-8)
        assert np.allclose(a.values[:n_pairs][at_peak], PLATEAU_REFERENCE, rtol=1e-5)
    assert kept > 60
    assert flat["plain"] / kept > 0.05  # the plateau flattens ∇D without the lift...
    assert flat["lift"] / kept <= 0.02  # ...and not with it


def test_lifted_rows_match_finite_differences(get_robot):
    from contract.fd import central_differences

    robot = get_robot("panda")
    field = cm.DistanceField(robot, _table_scene())
    rows = [k for k, lab in enumerate(field.labels) if lab in field.pairs.plateau_pairs]
    peak = field.pairs.value_map.peak
    rng = np.random.default_rng(2)
    checked = 0
    for _ in range(200):
        q = robot.random_configuration(rng)
        ev = field.evaluate(q)
        near = [k for k in rows if 0.7 * peak[k] < ev.values[k] < 1.5]  # on the lift's steep flank
        if not near or ev.min_distance <= 0:
            continue
        fd = central_differences(lambda x, rows=near: field.evaluate(x).values[rows], q, 1e-6, robot.model)
        assert np.allclose(ev.jacobian[near], fd, rtol=1e-4, atol=1e-5)
        checked += 1
    assert checked >= 3


def test_moving_an_obstacle_drops_its_lifts(get_robot):
    """A plateau found at one pose may not be one at the next: the lifts go (F = d again)."""
    robot = get_robot("panda")
    scene = cm.Scene([cm.Box("wall", (0.1, 1.5, 1.5), pose=np.array([0.45, 0.0, 0.5]))])
    field = cm.DistanceField(robot, scene)
    assert field.pairs.plateau_pairs == ["panda_link1_0 | wall"]  # its round side faces the wall over ~1/4 turn
    assert not field.pairs.invariant_obstacles  # (moving such an obstacle rebuilds: tested below)
    scene.set_pose("wall", np.array([0.5, 0.0, 0.5]))
    plain = cm.DistanceField(robot, scene, plateau_lift=False)
    rng = np.random.default_rng(3)
    for q in [robot.q0] + [robot.random_configuration(rng) for _ in range(5)]:
        assert np.array_equal(field.evaluate(q).values, plain.evaluate(q).values)
    assert field.pairs.plateau_pairs == []


def test_moving_an_obstacle_with_invariant_pairs_finds_its_plateaus_again(get_robot):
    robot = get_robot("panda")
    scene = _table_scene()  # link 1 turns about z above it: an invariant pair, re-tested on a move
    field = cm.DistanceField(robot, scene)
    assert "panda_link2_0 | table" in field.pairs.plateau_pairs
    scene.set_pose("table", np.array([0.0, 0.0, -0.08]))
    field.evaluate(robot.q0)
    assert "panda_link2_0 | table" in field.pairs.plateau_pairs
