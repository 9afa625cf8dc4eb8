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
    field = cm.DistanceField(robot, None, self_collision=True)
    plain = cm.DistanceField(robot, None, self_collision=True, self_pair_scale=False)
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
