"""terms/collision.py: fixed pairs left out of D and mimic-joint rows.

A robot on a table (top 5 mm under its base): the base–table pair cannot move (zero support
mask), so it is excluded and reported with its distance; ∇D is then driven by pairs that
move, and an arm pushed into the table stops above it.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
from contract.fd import central_differences

from ccbf_manip import CCBFController, DistanceField, GoalPotential, load_robot, simulate
from ccbf_manip.scene import Box, Scene, Sphere
from ccbf_manip.terms import CollisionPairs, KinematicState

ARMS = ("panda", "ur5", "xarm7", "kinova")


def table_scene() -> Scene:
    """A 1.5 m × 1.5 m table whose top is 5 mm under the robot's base (z = 0)."""
    return Scene([Box("table", (1.5, 1.5, 0.1), pose=np.array([0.0, 0.0, -0.055]))])


@pytest.mark.parametrize("name", ARMS)
def test_base_table_pair_is_excluded_and_reported(get_robot, name):
    robot = get_robot(name)
    field = DistanceField(robot, table_scene())
    base = [go.name for go in robot.collision_model.geometryObjects if go.parentJoint == 0]
    assert base, f"{name} has no geometry fixed to the world"
    excluded = {e.label: e for e in field.excluded_pairs if e.reason == "fixed"}
    assert set(excluded) == {f"{g} | table" for g in base}
    assert not any(e.label in field.labels for e in field.excluded_pairs)
    for e in excluded.values():
        assert 0.0 < e.distance < 0.05 and not e.penetrating  # the table is 5 mm under the base plane
    # the first link turns about the table's normal: its distance to the table is invariant
    first = {go.name for go in robot.collision_model.geometryObjects if go.parentJoint == 1}
    invariant = [e for e in field.excluded_pairs if e.reason == "invariant"]
    assert invariant and all(e.label.split(" | ")[0] in first and e.label.endswith("| table") for e in invariant)
    assert not any(e.constant_overlap for e in field.excluded_pairs)
    # m counts only pairs whose distance moves: one pair per other geometry, plus the joint limits
    n_moving = len(robot.collision_model.geometryObjects) - len(base) - len(invariant)
    assert field.m == n_moving + len(field.limits.labels)


@pytest.mark.parametrize("name", ARMS)
def test_gradient_meaningful_on_a_table(get_robot, name):
    """On random collision-free configurations the filter sees a real gradient.

    The first link rotates about the table's normal, so its distance to the (large) table
    is invariant: that pair is excluded (terms/invariance.py), and ‖∇D‖ ≥ 1e-3 but where the
    closest pair's distance is at a stationary point.
    """
    robot = get_robot(name)
    field = DistanceField(robot, table_scene())
    ctl = CCBFController(field)
    rng = np.random.default_rng(3)
    statuses, n, small = [], 0, 0
    while n < 20:
        q = robot.random_configuration(rng)
        ev = field.evaluate(q)
        if ev.D <= 0:
            continue
        n += 1
        _, info = ctl.filter(q, rng.normal(0.0, 0.5, robot.nv))
        statuses.append(info.status)
        small += np.linalg.norm(ev.gradient) < 1e-3
    # left: plateaus of a pair's distance (not invariant: it dips elsewhere) — ur5's upper arm,
    # whose shoulder end is a cylinder about its own joint axis, keeps 3.4 cm to the table
    # while the elbow is up; kinova's link 2 keeps 0.2393 m on ~90 % of q and reaches -0.04
    assert small <= (12 if name == "kinova" else 4), small
    assert statuses.count("degenerate_gradient") <= 1, statuses  # before the exclusions: 45–57 %


@pytest.mark.parametrize("name", ARMS)
def test_arm_driven_into_the_table_stops_above_it(get_robot, name):
    """u_d = −∇V towards a goal whose last link is 20 cm inside the table: never reached."""
    robot = get_robot(name)
    field = DistanceField(robot, table_scene())
    model, data = robot.model, robot.model.createData()
    last, rng = model.njoints - 1, np.random.default_rng(0)
    while True:  # a goal with the last link inside the table, above its footprint
        goal = robot.random_configuration(rng)
        pin.forwardKinematics(model, data, goal)
        p = data.oMi[last].translation
        if p[2] < -0.2 and max(abs(p[0]), abs(p[1])) < 0.6:
            break
    assert np.min(field.pair_distances(goal)) < 0  # the nominal alone would go through the table
    with pytest.warns(RuntimeWarning, match="beta"):  # the goal is unsafe: D(goal) < 0
        tr = simulate(CCBFController(field), GoalPotential(goal, robot=robot), robot.q0, duration=3.0, dt=0.01)
    assert np.min(tr.min_distance) > 0.0  # stopped above the table
    assert np.min(tr.D) > -1e-6
    assert tr.status != "reached"


def test_fixed_pairs_excluded_even_for_moving_obstacles(get_robot):
    """∇_q F = 0 for a world-fixed geometry whatever the obstacle does (no command can act
    on it); the pair is excluded, and a subclass can keep it through the hook."""
    robot = get_robot("panda")
    table = Box("table", (1.5, 1.5, 0.1), pose=np.array([0.0, 0.0, -0.055]))
    scene = Scene([table])
    scene.set_velocity("table", (0.0, 0.0, 0.1))
    pairs = CollisionPairs(robot, scene)
    assert [e.label for e in pairs.excluded] == ["panda_link0_0 | table"]

    class KeepAll(CollisionPairs):
        def keeps_fixed_pairs(self, obstacle):
            return True

    kept = KeepAll(robot, scene)
    assert kept.excluded == [] and "panda_link0_0 | table" in kept.labels


def test_no_fixed_pairs_on_a_free_base(get_robot):
    robot = get_robot("planar_4dof")
    field = DistanceField(robot, Scene([Sphere("s", 0.1, pose=np.array([0.5, 0.5, 0.0]))]))
    assert len(field.excluded_pairs) == len([go for go in robot.collision_model.geometryObjects if go.parentJoint == 0])


MIMIC_URDF = """<robot name="mimic">
 <link name="base"/>
 <link name="a"><collision><geometry><box size="0.1 0.1 0.1"/></geometry></collision></link>
 <link name="b"><collision><geometry><sphere radius="0.05"/></geometry></collision></link>
 <link name="c"><collision><geometry><sphere radius="0.05"/></geometry></collision></link>
 <joint name="j1" type="revolute"><parent link="base"/><child link="a"/><axis xyz="0 0 1"/>
  <limit lower="-2" upper="2" effort="1" velocity="1"/></joint>
 <joint name="j2" type="prismatic"><parent link="a"/><child link="b"/><origin xyz="0.3 0.1 0"/>
  <axis xyz="0 1 0"/><limit lower="0" upper="0.2" effort="1" velocity="1"/></joint>
 <joint name="j3" type="prismatic"><parent link="a"/><child link="c"/><origin xyz="0.3 -0.1 0"/>
  <axis xyz="0 1 0"/><limit lower="-0.4" upper="0" effort="1" velocity="1"/>
  <mimic joint="j2" multiplier="-2" offset="0.05"/></joint>
</robot>
"""


def test_mimic_rows_match_finite_differences(tmp_path):
    """Pairs on a mimic joint: ∇F on the nv independent velocities (chain rule through E)."""
    path = tmp_path / "mimic.urdf"
    path.write_text(MIMIC_URDF)
    robot = load_robot(path, grippers="free")
    assert (robot.nq, robot.nv) == (2, 2) and robot.mimic_joints == {"j3": ("j2", -2.0, 0.05)}
    scene = Scene([Sphere("s", 0.05, pose=np.array([0.25, -0.45, 0.02]))])
    pairs = CollisionPairs(robot, scene, self_collision=True, tolerance=1e-10)
    model, data = robot.model, robot.model.createData()
    q = np.array([0.3, 0.05])
    state = KinematicState.compute(model, data, q)
    pairs.values(state)
    rows = pairs.rows(state, np.arange(len(pairs.labels)))
    fd = central_differences(lambda x: pairs.values(KinematicState.compute(model, data, x)), q, 1e-6)
    assert rows.shape == (len(pairs.labels), 2)
    np.testing.assert_allclose(rows, fd, atol=1e-6)
    assert np.abs(rows[pairs.labels.index("c_0 | s"), 1]) > 0.5  # c moves through j2 (×−2)
