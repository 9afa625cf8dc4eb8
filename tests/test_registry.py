"""Robot registry: every name loads; unknown names list the known ones.

Loading times measured on the dev box (convex hulls built with qhull): planar_4dof,
point_2d, drones5 < 0.01 s; talos_left_arm 0.25 s; so100 0.5 s; xarm7 0.6 s; ur10, ur5,
ur3, panda, panda_collision 0.7–0.85 s; kinova 1.2 s; z1 2.1 s; so101 4.5 s (≈ 13 s in
all). The default run loads a representative subset (one per family plus our own
robots); the rest are marked ``slow`` (``pytest --runslow``).
"""

from __future__ import annotations

import time

import coal
import numpy as np
import pytest

from ccbf_manip import DistanceField, RobotLoadError, load_robot, registry, robot_names

SLOW = {"kinova", "z1", "so101", "ur3", "ur10", "panda_collision"}
REQUIRED = {
    "panda",
    "ur3",
    "ur5",
    "ur10",
    "kinova",
    "z1",
    "so100",
    "so101",
    "xarm7",
    "talos_left_arm",
    "point_2d",
    "planar_4dof",
    "drones5",
}


def _params():
    return [pytest.param(n, marks=pytest.mark.slow) if n in SLOW else n for n in robot_names()]


def test_names_cover_the_issue_list():
    assert REQUIRED <= set(robot_names())
    assert robot_names() == sorted(robot_names())
    for name in robot_names():
        spec = registry.robot_spec(name)
        assert spec.description


@pytest.mark.parametrize("name", _params())
def test_every_registered_robot_loads(get_robot, name):
    t0 = time.perf_counter()
    robot = get_robot(name)
    elapsed = time.perf_counter() - t0
    assert elapsed < 30.0, f"{name} took {elapsed:.1f} s to load"
    assert robot.name == name
    assert robot.nq == robot.model.nq and robot.nv == robot.model.nv and robot.nv > 0
    assert robot.q0.shape == (robot.nq,) and np.all(np.isfinite(robot.q0))
    lo, hi = robot.lower, robot.upper
    finite = np.isfinite(lo) & np.isfinite(hi)
    assert np.all((robot.q0[finite] >= lo[finite] - 1e-9) & (robot.q0[finite] <= hi[finite] + 1e-9))
    assert len(robot.collision_model.geometryObjects) > 0
    for locked in registry.robot_spec(name).locked_joints:
        assert locked not in robot.joint_names
    # convex-hull treatment by default: no triangle soup left
    for go in robot.collision_model.geometryObjects:
        assert not isinstance(go.geometry, coal.BVHModelBase), f"{name}: {go.name} is still a mesh"
    # and the distance field works at q0
    ev = DistanceField(robot, None, self_collision=True)(robot.q0)
    assert np.isfinite(ev.D) and np.all(np.isfinite(ev.gradient))


def test_registered_files_exist():
    for name in robot_names():
        urdf, srdf, pkgs = registry.resolve_paths(name)
        assert urdf.is_file(), urdf
        assert srdf is None or srdf.is_file(), srdf
        assert all(p.is_dir() for p in pkgs)


def test_example_robot_data_located_from_wheel():
    share = registry.erd_share_dir()
    assert (share / "example-robot-data" / "robots").is_dir()


def test_unknown_name_lists_known_names():
    with pytest.raises(RobotLoadError) as exc:
        load_robot("no_such_robot")
    msg = str(exc.value)
    assert "no_such_robot" in msg
    for name in ("panda", "ur5", "planar_4dof", "point_2d"):
        assert name in msg
    with pytest.raises(KeyError, match="Known robots: .*panda"):
        registry.robot_spec("no_such_robot")
    assert not registry.is_registered("no_such_robot")
