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


# ---- the compiled voxelisation (ccbf_manip_native.voxelize) against its NumPy reference ----------
from ccbf_manip.scene import cloud as cloud_module  # noqa: E402

needs_compiled_voxels = pytest.mark.skipif(
    not isinstance(cloud_module.choose_voxels(), cloud_module.CompiledVoxels),
    reason="ccbf_manip_native without voxelize",
)


@needs_compiled_voxels
def test_compiled_voxels_equal_the_reference_bitwise():
    rng = np.random.default_rng(7)
    voxelize = cloud_module.choose_voxels()
    h = 0.02 / math.sqrt(3.0)
    for trial in range(12):
        n = int(rng.integers(1, 30000))
        pts = rng.normal(size=(n, 3)) * rng.uniform(0.01, 2.0) + rng.uniform(-3, 3, 3)
        if trial % 3 == 0:  # dropouts
            pts[rng.integers(0, n, 1 + n // 50)] = np.nan
        if trial % 4 == 1:  # points exactly on voxel faces, and negative coordinates
            pts[: n // 2] = np.round(pts[: n // 2] / h) * h
        got, ref = voxelize._compiled(pts, h), cloud_module.voxels_at(pts, h)
        assert got is not None
        for a, b in zip(got, ref, strict=True):
            assert a.shape == b.shape and a.dtype == b.dtype and np.array_equal(a, b), trial
    assert voxelize.swapped is None


@needs_compiled_voxels
def test_compiled_voxels_decline_what_the_reference_handles():
    voxelize = cloud_module.choose_voxels()
    h = 0.01
    assert voxelize._compiled(np.array([[0.0, 0.0, np.inf]]), h) is None  # the reference names the row
    assert voxelize._compiled(np.array([[np.nan, 0.0, 0.0]]), h) is None  # no finite row
    wide = np.array([[0.0, 0.0, 0.0], [1e5, 0.0, 0.0]])  # 10⁷ voxels apart: one block per voxel
    assert voxelize._compiled(wide, h) is None
    cloud = PointCloud("w", wide, resolution=0.01)
    assert cloud.centres.shape == (2, 3) and cloud.block_start.tolist() == [0, 1]
    with pytest.raises(ObstacleError, match=r"infinite coordinates \(row 1\)"):
        PointCloud("c", [[0.0, 0.0, 1.0], [np.nan, np.inf, 0.0]])


def test_a_wrong_compiled_voxelisation_hands_over_to_the_reference():
    from ccbf_manip.exceptions import PerformanceWarning

    def wrong(points, h, centres, block_start, block_centre, block_radius):
        centres[:] = 0.0
        block_start[:] = 0
        block_centre[:] = 0.0
        block_radius[:] = 0.0
        return 1, 1, 0

    pts = np.random.default_rng(3).uniform(0.0, 0.3, (400, 3))
    checked = cloud_module.CompiledVoxels(wrong)
    with pytest.warns(PerformanceWarning, match="other results than its NumPy reference"):
        got = checked(pts, 0.01)
    ref = cloud_module.voxels_at(pts, 0.01)
    assert all(np.array_equal(a, b) for a, b in zip(got, ref, strict=True)) and checked.swapped
