"""Tests for ccbf_manip.viewer without a browser: recording, streaming, moving obstacles,
static HTML, the localhost-only server and attaching to it (the browser checks are in
tests/viewer/test_browser.py)."""

from __future__ import annotations

import re
import socket

import numpy as np
import pinocchio as pin
import pytest
import umsgpack
from meshcat.servers.tree import find_node

from ccbf_manip import Box, CCBFController, DistanceField, GoalPotential, Scene, Sphere, simulate
from ccbf_manip.viewer import Viewer
from ccbf_manip.viewer.recording import RecordingWindow


@pytest.fixture(scope="module")
def arm(get_robot):
    return get_robot("planar_4dof")


def _scene():
    return Scene(
        [
            Sphere("ball", 0.3, pose=[1.5, 1.3, 0.0], color=(0.9, 0.1, 0.1, 1.0)),
            Box("crate", (0.3, 0.3, 0.3), pose=[-1.0, 1.0, 0.0]),
        ]
    )


def _node(v: Viewer, path: str):
    return find_node(v.window.tree, [p for p in ("meshcat/" + path).split("/") if p])


def _matrix(packed: bytes) -> np.ndarray:
    return np.array(umsgpack.unpackb(packed)["matrix"], dtype=float).reshape(4, 4).T


def test_offline_viewer_draws_robot_and_obstacles(arm):
    v = Viewer(arm, _scene(), server=False)
    assert v.url is None and v.server is None and not v.connected
    names = [go.name for go in arm.visual_model.geometryObjects]
    for n in names:
        assert _node(v, f"ccbf/robot/visuals/{n}").object is not None
    for obs in ("ball", "crate"):
        node = _node(v, f"ccbf/obstacles/{obs}")
        assert node["shape"].object is not None
    M = _matrix(_node(v, "ccbf/obstacles/ball").transform)
    np.testing.assert_allclose(M[:3, 3], [1.5, 1.3, 0.0])
    obj = umsgpack.unpackb(_node(v, "ccbf/obstacles/ball")["shape"].object)
    assert obj["object"]["materials"][0]["color"] == 0xE61A1A  # the obstacle's own colour


def test_display_streams_pose_trail_and_closest_pair(arm):
    scene = _scene()
    v = Viewer(arm, scene, server=False, max_rate=1e6)
    field = DistanceField(arm, scene, joint_limits=False)
    q = np.zeros(4)
    for _ in range(5):
        q = q + 0.05
        v.display(q)
    # the last visual link is where Pinocchio puts it
    data = arm.model.createData()
    gdata = pin.GeometryData(arm.visual_model)
    pin.forwardKinematics(arm.model, data, q)
    pin.updateGeometryPlacements(arm.model, data, arm.visual_model, gdata)
    go = arm.visual_model.geometryObjects[-1]
    M = _matrix(_node(v, f"ccbf/robot/visuals/{go.name}").transform)
    np.testing.assert_allclose(M, gdata.oMg[len(arm.visual_model.geometryObjects) - 1].homogeneous, atol=1e-9)
    # trail: one vertex per displayed configuration
    trail = umsgpack.unpackb(_node(v, "ccbf/robot_marks/trail").object)
    pos = trail["object"]["geometries"][0]["data"]["attributes"]["position"]
    assert pos["itemSize"] == 3 and len(pos["array"].data) // (3 * 4) == 5  # float32 x, y, z
    # closest pair: a segment between the witness points, as long as the true distance
    ev = field(q)
    line = _matrix(_node(v, "ccbf/robot_marks/closest/line").transform)
    length = np.linalg.norm(line[:3, 0])
    assert length == pytest.approx(ev.min_distance, abs=1e-6)
    p1 = _matrix(_node(v, "ccbf/robot_marks/closest/p1").transform)[:3, 3]
    p2 = _matrix(_node(v, "ccbf/robot_marks/closest/p2").transform)[:3, 3]
    assert np.linalg.norm(p2 - p1) == pytest.approx(ev.min_distance, abs=1e-6)
    np.testing.assert_allclose(line[:3, 3], p1)


def test_display_uses_filter_info(arm):
    scene = _scene()
    field = DistanceField(arm, scene)
    ctrl = CCBFController(field, velocity_limit=1.0, beta=lambda D: 0.5 - 4 * D)
    v = Viewer(arm, scene, server=False)
    q = np.array([0.3, 0.2, 0.1, 0.0])
    u, info = ctrl.filter(q, np.ones(4))
    v.display(q, info)
    lab = _node(v, "ccbf/robot_marks/label/0").object
    assert lab is not None
    texts = re.findall(rb"D = [+-]\d\.\d{3}", lab)
    assert texts and float(texts[0][4:]) == pytest.approx(info.D, abs=1e-3)


def test_moving_and_added_obstacles_follow_the_scene(arm):
    scene = _scene()
    v = Viewer(arm, scene, server=False)
    scene.set_pose("ball", [1.0, -1.0, 0.5])
    v.display(np.zeros(4))
    np.testing.assert_allclose(_matrix(_node(v, "ccbf/obstacles/ball").transform)[:3, 3], [1.0, -1.0, 0.5])
    scene.add(Sphere("new", 0.1, pose=[0.0, 2.0, 0.0]))
    v.display(np.zeros(4))
    assert _node(v, "ccbf/obstacles/new")["shape"].object is not None
    scene.remove("crate")
    v.display(np.zeros(4))
    assert "crate" not in _node(v, "ccbf/obstacles")


def _run(arm, scene):
    field = DistanceField(arm, scene)
    ctrl = CCBFController(field, velocity_limit=1.0, beta=lambda D: 0.5 - 4 * D)
    goal = np.array([np.pi / 2, 0, 0, 0])
    return simulate(ctrl, GoalPotential(goal, robot=arm), np.zeros(4), dt=0.05, duration=3.0)


def test_static_html_is_self_contained_with_animation(arm, tmp_path):
    scene = _scene()
    v = Viewer(arm, scene, server=False)
    traj = _run(arm, scene)
    traj.meta["label"] = "CCBF-QP"
    p = v.save_html(tmp_path / "run.html", traj, fps=10)
    text = p.read_text(encoding="utf-8")
    assert text.startswith("<!DOCTYPE html>")
    assert "MeshCat.Viewer" in text and "handle_command_bytearray" in text
    assert "http://" not in text.split("<script>", 1)[0]  # no external resources in the head
    assert not re.search(r"<script[^>]+src=", text)
    assert "CCBF-QP: " in text  # outcome overlay
    # the animation command is the last one and covers every visual node
    blobs = re.findall(r'"([A-Za-z0-9+/=]{20,})"', text)
    import base64

    last = umsgpack.unpackb(base64.b64decode(blobs[-1]))
    assert last["type"] == "set_animation"
    paths = {a["path"] for a in last["animations"]}
    for go in arm.visual_model.geometryObjects:
        assert f"/meshcat/ccbf/robot/visuals/{go.name}" in paths
    clip = next(a["clip"] for a in last["animations"] if a["path"].endswith("closest/line"))
    assert {t["name"] for t in clip["tracks"]} >= {".position", ".quaternion", ".scale"}
    frames = int(np.ceil(traj.t[-1] * 10)) + 1
    assert len(clip["tracks"][0]["keys"]) == frames


def test_play_is_paced_and_replays_obstacle_poses(arm):
    import time

    scene = _scene()
    v = Viewer(arm, scene, server=False)
    traj = _run(arm, scene)
    traj.meta["obstacle_poses"] = [{"ball": np.eye(4)} for _ in traj.t]
    t0 = time.perf_counter()
    v.play(traj, speed=10.0, fps=20)
    elapsed = time.perf_counter() - t0
    assert elapsed >= 0.8 * traj.t[-1] / 10.0
    np.testing.assert_allclose(_matrix(_node(v, "ccbf/obstacles/ball").transform), np.eye(4))
    with pytest.raises(ValueError, match="speed"):
        v.play(traj, speed=0)


def test_goal_ghost_and_second_robot(arm):
    v = Viewer(arm, _scene(), server=False)
    g = v.show_goal(np.array([1.0, 0, 0, 0]))
    assert g.name == "goal" and "goal" in v.drawings
    assert _node(v, "ccbf/goal/collisions").values()  # convex hulls, not a second set of meshes
    d = v.add_robot("cbf", visuals=False, collision=True)
    d.display(np.zeros(4))
    with pytest.raises(ValueError, match="already"):
        v.add_robot("cbf")
    with pytest.raises(ValueError, match="frame"):
        v.add_robot("x", frame="no_such_frame")


def test_recording_window_dedupes_properties():
    from meshcat.commands import SetProperty
    from meshcat.path import Path

    w = RecordingWindow()
    for val in (True, False, True):
        w.send(SetProperty("visible", val, Path(("meshcat", "a"))))
    node = find_node(w.tree, ["meshcat", "a"])
    assert len(node.properties) == 1 and umsgpack.unpackb(node.properties[0][1])["value"] is True


def _listening_addresses(port: int) -> set[str]:
    """Local addresses listening on TCP ``port`` (from /proc/net/tcp and tcp6)."""
    out = set()
    for fname, width in (("/proc/net/tcp", 8), ("/proc/net/tcp6", 32)):
        try:
            lines = open(fname).read().splitlines()[1:]
        except OSError:
            continue
        for line in lines:
            parts = line.split()
            local, state = parts[1], parts[3]
            addr, p = local.split(":")
            if state == "0A" and int(p, 16) == port:  # LISTEN
                if width == 8:
                    out.add(socket.inet_ntop(socket.AF_INET, bytes.fromhex(addr)[::-1]))
                else:
                    raw = bytes.fromhex(addr)
                    raw = b"".join(raw[i : i + 4][::-1] for i in range(0, 16, 4))
                    out.add(socket.inet_ntop(socket.AF_INET6, raw))
    return out


def test_server_binds_localhost_only_and_attach(arm):
    v = Viewer(arm, _scene(), quiet=True)
    try:
        assert v.url.startswith("http://127.0.0.1:")
        assert v.zmq_url.startswith("tcp://127.0.0.1:")
        http_port = int(v.url.split(":")[2].split("/")[0])
        zmq_port = int(v.zmq_url.rsplit(":", 1)[1])
        if not __import__("os").path.exists("/proc/net/tcp"):
            pytest.skip("no /proc/net/tcp to check listening addresses")
        assert _listening_addresses(http_port) == {"127.0.0.1"}
        assert _listening_addresses(zmq_port) == {"127.0.0.1"}
        v.display(np.zeros(4))
        assert v.connected and v.window.sent > 0
        # a second client attaches by ZMQ URL and does not own the server
        w = Viewer(arm, None, zmq_url=v.zmq_url, prefix="other", quiet=True)
        assert w.server is None and w.url == v.url
        w.display(np.ones(4) * 0.1)
        w.close()
        assert v.server.alive
    finally:
        v.close()
    assert not v.server.alive


def test_closest_pair_comes_from_the_evaluation_witnesses():
    """The viewer draws the closest pair from Evaluation.witnesses (no second Coal query),
    and those agree with a fresh Coal query of the same pair."""
    import ccbf_manip as cm
    from ccbf_manip.viewer.drawing import evaluation_pair, witness_pair

    robot = cm.load_robot("planar_4dof")
    scene = cm.Scene([cm.Sphere("ball", radius=0.2, pose=[1.0, 0.6, 0.0])])
    field = cm.DistanceField(robot, scene)
    q = np.array([0.3, 0.2, -0.1, 0.0])
    ev = field.evaluate(q, full_jacobian=False)
    label, p1, p2, d = evaluation_pair(ev)
    assert label == ev.min_label and d == ev.min_distance
    assert np.linalg.norm(p2 - p1) == pytest.approx(abs(d), abs=1e-8)
    viewer = cm.Viewer(robot, scene, server=False)
    viewer.main.display(q)
    again = witness_pair(viewer.main, label, scene, viewer._obstacle_geometry)
    np.testing.assert_allclose(again[1], p1, atol=1e-6)
    np.testing.assert_allclose(again[2], p2, atol=1e-6)


def test_static_html_animates_a_moving_obstacle(arm, tmp_path):
    """A trajectory of simulate(..., obstacle_motion=...) (moving obstacles): save_html animates the ball."""
    import base64

    scene = _scene()
    field = DistanceField(arm, scene)
    ctrl = CCBFController(field, velocity_limit=1.0, circulation=False)
    start = np.array([1.5, 1.3, 0.0])

    def ball(t):
        return start + np.array([0.0, -0.5 * t, 0.0]), [0.0, -0.5, 0.0]

    traj = simulate(ctrl, lambda q: np.zeros(4), np.zeros(4), dt=0.05, duration=1.0, stuck_time=np.inf,
                    obstacle_motion={"ball": ball})  # fmt: skip
    v = Viewer(arm, scene, server=False)
    text = v.save_html(tmp_path / "moving.html", traj, fps=10).read_text(encoding="utf-8")
    blobs = re.findall(r'"([A-Za-z0-9+/=]{20,})"', text)
    last = umsgpack.unpackb(base64.b64decode(blobs[-1]))
    clip = next(a["clip"] for a in last["animations"] if a["path"] == "/meshcat/ccbf/obstacles/ball")
    track = next(t for t in clip["tracks"] if t["name"] == ".position")
    ys = [k["value"][1] for k in track["keys"]]
    assert ys[0] == pytest.approx(1.3) and ys[-1] == pytest.approx(1.3 - 0.5 * traj.t[-1])
    assert np.all(np.diff(ys) <= 0) and len(set(ys)) > 5
    # the scene is restored after the export
    np.testing.assert_allclose(scene["ball"].pose.translation, traj.obstacle_poses[-1]["ball"][:3, 3])


def test_obstacles_are_drawn_from_their_drawing_spec():
    """The viewer draws what ``Obstacle.drawing()`` says; an unknown primitive falls back to the hull."""
    import meshcat.geometry as mg

    from ccbf_manip.scene import Box, Capsule, ConvexMesh, Cylinder, DrawingSpec, Sphere
    from ccbf_manip.viewer.drawing import obstacle_geometry

    kinds = {
        Sphere("s", 0.1): mg.Sphere,
        Box("b", (0.1, 0.2, 0.3)): mg.Box,
        Cylinder("c", 0.1, 0.4): mg.Cylinder,
        ConvexMesh("m", points=np.random.default_rng(0).normal(size=(20, 3))): mg.TriangularMeshGeometry,
    }
    for obs, kind in kinds.items():
        geom, _ = obstacle_geometry(obs)
        assert isinstance(geom, kind), obs.name
    assert obstacle_geometry(Capsule("k", 0.1, 0.3))[0] is not None

    class Odd(Sphere):
        def drawing(self) -> DrawingSpec:
            return DrawingSpec("torus", {"major": 0.2})

    geom, M = obstacle_geometry(Odd("o", 0.1))
    assert isinstance(geom, mg.TriangularMeshGeometry)
    assert np.allclose(np.linalg.norm(geom.vertices, axis=1).max(), 0.1, atol=1e-6)
    assert np.array_equal(M, np.eye(4))
