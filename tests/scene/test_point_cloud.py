"""PointCloud obstacles: validation, voxelisation, set_points, scene files."""

from __future__ import annotations

import math

import numpy as np
import pytest

from ccbf_manip.scene import ObstacleError, PointCloud, Scene, SceneFormatError, Sphere


def test_voxel_spheres_cover_every_point():
    rng = np.random.default_rng(0)
    pts = rng.uniform(-1.0, 1.0, (5000, 3))
    cloud = PointCloud("c", pts, resolution=0.05, pose=[0.1, 0.2, 0.3])
    assert cloud.voxel_size == pytest.approx(0.05 / math.sqrt(3.0)) and cloud.radius == 0.025
    assert cloud.centres.shape[0] < pts.shape[0]
    world = pts + [0.1, 0.2, 0.3]
    d, _ = cloud.tree().query(world)
    assert d.max() <= cloud.radius + 1e-12  # every sensed point is in its voxel's sphere
    np.testing.assert_allclose(cloud.world_centres(), cloud.centres + [0.1, 0.2, 0.3])


def test_nan_rows_are_dropped_and_bad_points_named():
    cloud = PointCloud("c", [[0.0, 0.0, 0.0], [np.nan, 0.0, 0.0]])
    assert cloud.points.shape == (1, 3)
    with pytest.raises(ObstacleError, match=r"PointCloud 'c'.*shape \(N, 3\)"):
        PointCloud("c", [[0.0, 1.0]])
    with pytest.raises(ObstacleError, match="infinite"):
        PointCloud("c", [[0.0, np.inf, 1.0]])
    with pytest.raises(ObstacleError, match="resolution must be > 0"):
        PointCloud("c", [], resolution=0.0)


def test_set_points_replaces_without_structure_change():
    scene = Scene([PointCloud("c", []), Sphere("s", radius=0.1)])
    structure, version = scene.structure_version, scene.version
    scene.set_points("c", np.ones((10, 3)), stamp=42)
    assert scene.structure_version == structure and scene.version == version + 1
    assert scene["c"].stamp == 42 and scene["c"].revision == 2 and scene["c"].points.shape == (10, 3)
    assert scene.changed_since(version) == []  # no pose changed
    with pytest.raises(TypeError, match="'s' is a Sphere, not a PointCloud"):
        scene.set_points("s", np.ones((1, 3)))
    with pytest.raises(KeyError):
        scene.set_points("nope", np.ones((1, 3)))
    with pytest.raises(ObstacleError, match="shape"):
        scene.set_points("c", np.ones((3, 2)))


def test_scene_file_round_trip_and_point_file(tmp_path):
    pts = np.random.default_rng(1).uniform(size=(20, 3))
    np.save(tmp_path / "pts.npy", pts)
    (tmp_path / "scene.toml").write_text(
        '[[obstacle]]\ntype = "points"\nname = "cam"\npath = "pts.npy"\nresolution = 0.03\nposition = [1, 0, 0]\n'
        '[[obstacle]]\ntype = "points"\nname = "inline"\npoints = [[0, 0, 0], [0.1, 0, 0]]\n'
    )
    scene = Scene.from_file(tmp_path / "scene.toml")
    np.testing.assert_allclose(scene["cam"].points, pts)
    assert scene["cam"].resolution == 0.03 and scene["inline"].points.shape == (2, 3)
    again = Scene.from_dict(scene.to_dict(), base_dir=tmp_path)
    np.testing.assert_allclose(again["cam"].points, pts)
    (tmp_path / "bad.toml").write_text('[[obstacle]]\ntype = "points"\nname = "x"\npath = "missing.npy"\n')
    with pytest.raises(SceneFormatError, match="missing.npy"):
        Scene.from_file(tmp_path / "bad.toml")


def test_geometry_is_an_octree_and_drawing_points():
    cloud = PointCloud("c", [[0.0, 0.0, 0.0], [0.5, 0.0, 0.0]])
    assert type(cloud.geometry()).__name__ == "OcTree"
    spec = cloud.drawing()
    assert spec.primitive == "points" and spec.params["points"].shape == (2, 3)
