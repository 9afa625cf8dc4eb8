"""OMPL solvability oracle (ccbf_manip.escape.oracle), on the real OMPL wheel."""

from __future__ import annotations

import itertools
import math

from ccbf_manip.escape import oracle, suites


def _boxed_goal_spec() -> suites.SceneSpec:
    """The point robot; goal (1, 0) inside a closed square of four walls, start outside."""
    walls = []
    half, t = 0.35, 0.05
    for name, pos, size in (
        ("north", (1.0, half, 0.0), (2 * half + t, t, 2.0)),
        ("south", (1.0, -half, 0.0), (2 * half + t, t, 2.0)),
        ("east", (1.0 + half, 0.0, 0.0), (t, 2 * half + t, 2.0)),
        ("west", (1.0 - half, 0.0, 0.0), (t, 2 * half + t, 2.0)),
    ):
        walls.append({"type": "box", "name": name, "size": list(size), "position": list(pos)})
    return suites.SceneSpec("point_2d", "single", 0, 0, [-1.5, 0.2], [1.0, 0.0], walls, 10.0)


def test_finds_path_on_generated_scene():
    res = oracle.solvable(suites.generate_scene("point_2d", "single", seed=0, index=0), time_limit=2.0)
    assert res.start_valid and res.goal_valid
    assert res.found and res.time < 2.0
    assert math.isfinite(res.path_length) and res.path_length > 0


def test_reports_no_path_to_enclosed_goal():
    spec = _boxed_goal_spec()
    prob = suites.build_problem(spec)
    assert prob.field(prob.goal).D > 0 and prob.field(prob.start).D > 0  # both ends are free
    res = oracle.solvable(spec, time_limit=0.5)
    assert res.start_valid and res.goal_valid
    assert not res.found and math.isnan(res.path_length)
    assert res.checks > 100  # it did search


def test_open_box_is_solvable():
    spec = _boxed_goal_spec()
    spec.obstacles = [w for w in spec.obstacles if w["name"] != "west"]  # open the side facing the start
    assert oracle.solvable(spec, time_limit=2.0).found


def test_pair_rates_bound_every_pair_distance_change():
    """|Δd_p| ≤ rates_p·|Δq| for every pair (robot–obstacle and self) on random moves (panda)."""
    import numpy as np

    import ccbf_manip as cm
    from ccbf_manip.escape.motion_check import joint_reach, pair_rates

    robot = cm.load_robot("panda")
    box = {"type": "box", "name": "b", "size": [0.3, 0.3, 0.3], "position": [0.5, 0.0, 0.4]}
    field = cm.DistanceField(robot, cm.Scene.from_dict({"obstacle": [box]}), self_collision=True)
    r = joint_reach(robot.model, robot.collision_model)
    assert r is not None and r.shape == (robot.nv,) and np.all(r > 0)
    assert r[0] > 0.8  # the base joint carries the whole arm (≈ 1.1 m reach with the hand)
    rates = pair_rates(field, robot.model)
    assert rates is not None and rates.shape == (len(field.pairs.pair_set.pairs), robot.nv)
    own = field.pairs.pair_set.pair_obstacle < 0
    assert np.any(own) and np.any(~own)
    assert np.all(rates[~own, 0] > 0) and np.all(rates <= r[None, :] + 1e-12)  # joint 1 moves every link
    gos = field.pairs.pair_set.geometry_model.geometryObjects
    on_arm = np.array(
        [min(gos[int(a)].parentJoint, gos[int(b)].parentJoint) >= 1 for a, b in field.pairs.pair_set.pair_geoms]
    )
    assert np.any(own & on_arm) and np.all(rates[own & on_arm, 0] == 0)  # it moves both links of these rigidly
    rng = np.random.default_rng(0)
    worst = 0.0
    for _ in range(60):
        q = robot.random_configuration(rng)
        dq = rng.normal(size=robot.nv) * 0.05
        d0, d1 = field.pair_distances(q), field.pair_distances(robot.integrate(q, dq))
        bound = rates @ np.abs(dq)
        both = (d0 > 0) & (d1 > 0) & (bound > 0)  # the bound is on separation distances
        assert np.all(np.abs(d1 - d0)[(d0 > 0) & (d1 > 0) & (bound == 0)] < 1e-6)
        worst = max(worst, float(np.max(np.abs(d1 - d0)[both] / bound[both])))
    assert 0.05 < worst <= 1.0 + 1e-6


def test_joint_reach_refuses_other_joint_types():
    import pinocchio as pin

    from ccbf_manip.escape.motion_check import joint_reach

    model = pin.Model()
    model.addJoint(0, pin.JointModelFreeFlyer(), pin.SE3.Identity(), "root")
    assert joint_reach(model, pin.GeometryModel()) is None


def test_advance_check_is_exact_on_a_ball_and_skips_far_from_it():
    """A 1-Lipschitz slack (distance to a ball): misses no crossing, certifies long steps far away."""
    import numpy as np

    from ccbf_manip.escape.motion_check import advance_check

    centre, radius = np.array([0.0, 0.0]), 0.02  # two resolution steps wide: the discrete check sees it too
    calls = []

    def slack(v):
        calls.append(v)
        return np.array([np.linalg.norm(v - centre) - radius])

    reach = np.ones(2)
    assert not advance_check(slack, np.array([-1.0, 0.0]), np.array([1.0, 0.0]), reach, 0.01)
    calls.clear()
    assert advance_check(slack, np.array([-1.0, 0.5]), np.array([1.0, 0.5]), reach, 0.01)
    assert len(calls) < 20  # the discrete check at 0.01 takes 200
    assert not advance_check(slack, np.array([-1.0, 0.0]), np.array([-0.01, 0.0]), reach, 0.01)  # ends inside
    assert not advance_check(lambda v: None, np.zeros(2), np.zeros(2), reach, 0.01)


def test_certified_edges_find_a_path_that_a_dense_check_confirms():
    import numpy as np
    import pinocchio as pin

    prob = suites.build_problem(suites.generate_scene("point_2d", "single", seed=0, index=0))
    res, path = oracle.plan_path(prob, time_limit=2.0, certified_edges=True)
    assert res.found and path is not None
    res_d, _ = oracle.plan_path(prob, time_limit=2.0, certified_edges=False)
    assert res_d.found
    model = prob.robot.model
    for a, b in itertools.pairwise(path):
        for s in np.linspace(0.0, 1.0, 200):
            q = pin.interpolate(model, a, b, float(s))
            assert np.min(prob.field.pair_distances(q)) > suites.CLEARANCE - 1e-9


def test_geometry_reach_counts_prismatic_travel():
    """A revolute joint carrying a prismatic one: the bound about its axis includes the slide's travel."""
    import coal
    import numpy as np
    import pinocchio as pin

    from ccbf_manip.escape.motion_check import geometry_reach

    model = pin.Model()
    j1 = model.addJoint(0, pin.JointModelRZ(), pin.SE3.Identity(), "turn")
    j2 = model.addJoint(j1, pin.JointModelPX(), pin.SE3(np.eye(3), np.array([0.2, 0.0, 0.0])), "slide")
    model.lowerPositionLimit = np.array([-np.pi, 0.0])
    model.upperPositionLimit = np.array([np.pi, 0.5])
    gm = pin.GeometryModel()
    gm.addGeometryObject(
        pin.GeometryObject("ball", j2, 0, pin.SE3(np.eye(3), np.array([0.1, 0.0, 0.0])), coal.Sphere(0.05))
    )
    r = geometry_reach(model, gm, 0)
    assert r is not None and r[1] == 1.0
    assert r[0] >= 0.2 + 0.5 + 0.1 + 0.05 - 1e-9  # at full travel the ball's far side is 0.85 m from the axis
    model.upperPositionLimit = np.array([np.pi, np.inf])
    assert geometry_reach(model, gm, 0) is None  # an unbounded slide has no bound
