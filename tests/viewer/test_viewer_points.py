"""The viewer draws point clouds as meshcat points and follows Scene.set_points."""

from __future__ import annotations

import numpy as np
import pytest
import umsgpack
from meshcat.servers.tree import find_node

from ccbf_manip import PointCloud, Scene
from ccbf_manip.viewer import Viewer


@pytest.fixture(scope="module")
def arm(get_robot):
    return get_robot("planar_4dof")


def _points_of(v: Viewer, name: str) -> np.ndarray:
    node = find_node(v.window.tree, ["meshcat", "ccbf", "obstacles", name, "shape"])
    obj = umsgpack.unpackb(node.object)
    assert obj["object"]["object"]["type"] == "Points"
    position = obj["object"]["geometries"][0]["data"]["attributes"]["position"]
    return np.frombuffer(position["array"].data, dtype=np.float32).reshape(-1, 3)  # a msgpack Ext (typed array)


def test_points_are_drawn_and_follow_set_points(arm):
    scene = Scene([PointCloud("camera", [[1.0, 1.0, 0.0], [1.2, 1.0, 0.0]], resolution=0.05)])
    v = Viewer(arm, scene, server=False)
    first = _points_of(v, "camera")
    np.testing.assert_allclose(np.sort(first, axis=0), np.sort(scene["camera"].centres, axis=0), atol=1e-6)
    scene.set_points("camera", np.random.default_rng(0).uniform(0.5, 1.5, (300, 3)))
    v.display(np.zeros(4))
    assert _points_of(v, "camera").shape[0] == scene["camera"].centres.shape[0] > 2
