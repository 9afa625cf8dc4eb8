"""Self-collision matrix (MoveIt-style sampling), its SRDF, the q0 warning of load_robot, ``ccbf-manip srdf``.

The toy arm below is built so that every reason occurs: base–link1 are joined by a joint
(Adjacent), link2–link3 through the geometry-less ``spacer`` (Adjacent), the ``post`` fixed on
the base overlaps link2 at q0 = 0 (Default, a self-collision candidate, but only ~3 % of the
samples), the ``plate`` under link1's root overlaps it at every angle (Default too, fraction 1;
not a candidate: base and link1 are joint neighbours), link2 (j2 ∈ [−1, 1]) never reaches the
base (Never), and link3 (j3 up to ±2.9) hits the post in ~1 % of the samples (kept).
"""

from __future__ import annotations

import warnings

import numpy as np
import pytest

from ccbf_manip import DistanceField, load_robot, registry
from ccbf_manip.cli import main
from ccbf_manip.collision_matrix import (
    SelfCollisionWarning,
    compute_collision_matrix,
    pairs_in_collision,
    sample_configurations,
)
from ccbf_manip.urdf_check import parse_srdf

ARM = """<?xml version="1.0"?>
<robot name="toy_arm">
  <link name="base"><collision><geometry><box size="0.2 0.2 0.1"/></geometry></collision></link>
  <link name="plate"><collision><geometry><cylinder radius="0.3" length="0.02"/></geometry></collision></link>
  <joint name="plate_fix" type="fixed"><parent link="base"/><child link="plate"/></joint>
  <link name="link1"><collision><origin xyz="0.5 0 0"/><geometry><box size="0.8 0.1 0.1"/></geometry></collision></link>
  <joint name="j1" type="revolute"><parent link="base"/><child link="link1"/><axis xyz="0 0 1"/>
    <limit lower="-3.14" upper="3.14" velocity="1" effort="1"/></joint>
  <link name="post"><collision><geometry><box size="0.1 0.1 0.1"/></geometry></collision></link>
  <joint name="post_fix" type="fixed"><parent link="base"/><child link="post"/><origin xyz="1.5 0 0"/></joint>
  <link name="link2"><collision><origin xyz="0.5 0 0"/><geometry><box size="0.8 0.1 0.1"/></geometry></collision></link>
  <joint name="j2" type="revolute"><parent link="link1"/><child link="link2"/><origin xyz="1 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-1" upper="1" velocity="1" effort="1"/></joint>
  <link name="spacer"/>
  <joint name="spacer_fix" type="fixed"><parent link="link2"/><child link="spacer"/><origin xyz="1 0 0"/></joint>
  <link name="link3"><collision><origin xyz="0.5 0 0"/><geometry><box size="0.8 0.1 0.1"/></geometry></collision></link>
  <joint name="j3" type="revolute"><parent link="spacer"/><child link="link3"/><axis xyz="0 0 1"/>
    <limit lower="-2.9" upper="2.9" velocity="1" effort="1"/></joint>
</robot>
"""

#: every registry arm (``ccbf-manip robots``); the slow-loading ones as in test_registry
ARMS = ("panda", "panda_collision", "ur3", "ur5", "ur10", "kinova", "z1", "so100", "so101", "xarm7", "talos_left_arm")
SLOW = {"panda_collision", "ur3", "ur10", "kinova", "so101"}


@pytest.fixture
def toy_urdf(tmp_path):
    path = tmp_path / "toy_arm.urdf"
    path.write_text(ARM)
    return path


@pytest.fixture
def toy(toy_urdf):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", SelfCollisionWarning)
        return load_robot(toy_urdf)


def _reasons(cm):
    return {tuple(sorted(k)): r for k, r in cm.disabled().items()}


def test_reasons_on_the_toy_arm(toy):
    cm = compute_collision_matrix(toy, samples=2000, seed=0)
    reasons = _reasons(cm)
    assert reasons[("base", "link1")] == "Adjacent"
    assert reasons[("base", "post")] == "Adjacent"  # fixed joint
    assert reasons[("link2", "link3")] == "Adjacent"  # through the geometry-less spacer
    assert reasons[("link2", "post")] == "Default"
    assert reasons[("link1", "plate")] == "Default"  # decided before 'Always' (MoveIt's order)
    assert reasons[("base", "link2")] == "Never"
    assert ("link3", "post") not in reasons  # seen in collision: kept
    by = {(p.link1, p.link2): p for p in cm.pairs}
    assert 0 < by[("link3", "post")].fraction < 0.05
    assert 0 < by[("link2", "post")].fraction < 0.1 and by[("link2", "post")].in_collision_at_q0
    assert by[("link1", "plate")].fraction == 1.0
    assert np.isnan(by[("base", "link1")].fraction)
    counts = cm.counts()
    assert counts["total"] == 15 and sum(counts[r] for r in ("Adjacent", "Default", "Always", "Never", "enabled")) == 15


def test_always_threshold_and_explicit_q0(toy):
    # with q0 away from the post (j1 = 1) link2–post is not 'Default'; at a 1.5 % threshold it is 'Always'
    q0 = np.array([1.0, 0.0, 0.0])
    cm = compute_collision_matrix(toy, samples=2000, seed=1, q0=q0, always_fraction=0.015)
    reasons = _reasons(cm)
    assert reasons[("link2", "post")] == "Always"
    assert reasons[("link1", "plate")] == "Default"
    strict = compute_collision_matrix(toy, samples=2000, seed=1, q0=q0, always_fraction=0.95)
    assert ("link2", "post") not in _reasons(strict)


def test_seeded_and_reproducible(toy):
    a = compute_collision_matrix(toy, samples=500, seed=3)
    b = compute_collision_matrix(toy, samples=500, seed=3)
    c = compute_collision_matrix(toy, samples=500, seed=4)
    fa, fb, fc = ([p.fraction for p in m.pairs if p.reason != "Adjacent"] for m in (a, b, c))
    assert fa == fb and fa != fc
    assert a.to_srdf() == b.to_srdf()


def test_samples_within_limits(toy):
    q = sample_configurations(toy.model, 4000, np.random.default_rng(0))
    assert q.shape == (4000, 3)
    assert np.all(q >= toy.lower) and np.all(q <= toy.upper)
    assert np.all(q.max(axis=0) - q.min(axis=0) > 0.9 * (toy.upper - toy.lower))


def test_options_are_checked(toy):
    with pytest.raises(ValueError, match="samples"):
        compute_collision_matrix(toy, samples=0)
    with pytest.raises(ValueError, match="always_fraction"):
        compute_collision_matrix(toy, samples=10, always_fraction=1.5)
    with pytest.raises(ValueError, match="q0"):
        compute_collision_matrix(toy, samples=10, q0=np.zeros(2))


def test_srdf_round_trips_through_parse_srdf_and_load_robot(toy, toy_urdf, tmp_path):
    cm = compute_collision_matrix(toy, samples=1000, seed=0)
    out = cm.write_srdf(tmp_path / "sub" / "toy.srdf")
    info = parse_srdf(out, link_names=cm.link_names)
    assert info.disabled_pairs == set(cm.disabled())
    with warnings.catch_warnings():
        warnings.simplefilter("error", SelfCollisionWarning)  # the SRDF fixes q0: no warning
        robot = load_robot(toy_urdf, srdf=out)
    assert robot.disabled_pairs == set(cm.disabled())
    assert pairs_in_collision(robot) == []
    assert DistanceField(robot, None, self_collision=True, joint_limits=False)(robot.q0).D > 0


def test_base_srdf_content_is_kept(toy, tmp_path):
    base = tmp_path / "base.srdf"
    base.write_text(
        '<robot name="toy_arm"><!-- hand-written -->'
        '<group_state name="default" group="arm"><joint name="j2" value="1.0"/></group_state>'
        '<disable_collisions link1="link3" link2="post" reason="User"/>'
        '<disable_collisions link1="link1" link2="gripper_of_a_bigger_robot" reason="Never"/></robot>'
    )
    cm = compute_collision_matrix(toy, samples=300, seed=0)
    text = cm.to_srdf(base=base)
    assert "hand-written" in text and "gripper_of_a_bigger_robot" not in text
    assert text.count("generated by ccbf-manip srdf") == 1
    out = tmp_path / "merged.srdf"
    out.write_text(text)
    info = parse_srdf(out, link_names=cm.link_names)  # strict: the unknown link was dropped
    assert info.postures["default"] == {"j2": [1.0]}
    assert info.disabled_pairs == set(cm.disabled()) | {frozenset(("link3", "post"))}
    # regenerating from its own output changes nothing
    again = cm.to_srdf(base=out)
    assert again == text


def test_load_robot_warns_when_q0_is_in_self_collision(toy_urdf):
    with pytest.warns(SelfCollisionWarning) as rec:
        robot = load_robot(toy_urdf)
    msg = str(rec[0].message)
    assert "1 self-collision link pair(s)" in msg and "link2–post (100.0 mm)" in msg and "no SRDF was given" in msg
    assert "plate" not in msg  # in collision too, but base and link1 are joint neighbours: not a candidate
    assert f"ccbf-manip srdf {toy_urdf} -o toy_arm.srdf" in msg
    assert rec[0].filename == __file__  # points at the caller
    # the 0.1 m post sits inside link2's 0.1 m thick box: 0.1 m to push it out sideways
    assert pairs_in_collision(robot) == [("link2", "post", pytest.approx(0.1, abs=1e-6))]


def test_load_robot_warns_when_the_srdf_leaves_pairs_in_collision(toy_urdf, tmp_path):
    srdf = tmp_path / "partial.srdf"
    srdf.write_text('<robot name="toy_arm"><disable_collisions link1="link3" link2="post" reason="Never"/></robot>')
    with pytest.warns(SelfCollisionWarning, match=r"the SRDF .*partial.srdf leaves 1 .*link2–post"):
        load_robot(toy_urdf, srdf=srdf)


def test_cli_srdf_writes_a_loadable_file(toy_urdf, tmp_path, capsys):
    out = tmp_path / "toy.srdf"
    assert main(["srdf", str(toy_urdf), "-o", str(out), "--samples", "300", "--quiet"]) == 0
    text = capsys.readouterr().out
    for word in ("Adjacent", "Default", "Always", "Never", "enabled", "link2–post is in collision at q0"):
        assert word in text
    robot = load_robot(toy_urdf, srdf=out)
    assert pairs_in_collision(robot) == []
    assert main(["srdf", str(toy_urdf), "-o", str(out), "--samples", "0"]) == 2
    assert "samples must be an integer >= 1" in capsys.readouterr().err


def test_cli_inspect_reports_q0_and_always_pairs(toy_urdf, capsys):
    assert main(["inspect", str(toy_urdf)]) == 0
    out = capsys.readouterr().out
    assert "in collision at q0: link2–post (100.0 mm)" in out
    # link1–plate collides always, but is not a self-collision candidate (joint neighbours)
    assert "always in collision (≥ 0.95 of 500 random samples): none" in out
    assert f"ccbf-manip srdf {toy_urdf} -o toy_arm.srdf" in out


def test_drones_are_not_adjacent_through_the_world(get_robot):
    robot = get_robot("drones5")
    cm = compute_collision_matrix(robot, samples=2000, seed=0)
    assert cm.counts()["enabled"] == 10 and cm.counts()["Adjacent"] == 0
    assert pairs_in_collision(robot) == []  # the shipped SRDF's default posture spreads them out


@pytest.mark.parametrize("name", [pytest.param(n, marks=pytest.mark.slow) if n in SLOW else n for n in ARMS])
def test_registry_arm_self_collision_at_q0(get_robot, name):
    robot = get_robot(name)
    assert pairs_in_collision(robot) == []
    ev = DistanceField(robot, None, self_collision=True)(robot.q0)
    assert ev.D > 0, f"{name}: D(q0) = {ev.D:.4f}, closest {ev.closest}"
    live = {frozenset((robot.geometry_link(i), robot.geometry_link(j))) for i, j in robot.self_collision_pairs()}
    cm = compute_collision_matrix(robot, samples=300, seed=0)
    always = [(p.link1, p.link2, p.fraction) for p in cm.pairs if p.key in live and p.fraction >= cm.always_fraction]
    assert always == []


def _shipped():
    return [n for n in registry.robot_names() if registry.robot_spec(n).srdf_source == "ccbf_manip"] + ["drones5"]


@pytest.mark.slow
@pytest.mark.parametrize("name", _shipped())
def test_shipped_srdfs_are_what_the_generator_writes(get_robot, name):
    """Regenerating with the defaults (10000 samples, seed 0) disables the same pairs."""
    robot = get_robot(name)
    shipped = parse_srdf(robot.srdf_path, link_names=[f.name for f in robot.model.frames])
    cm = compute_collision_matrix(robot, samples=10000, seed=0)
    assert set(cm.disabled()) == shipped.disabled_pairs
