"""The compiled point-cloud search against the NumPy search (the reference): same rows, bounds, fallbacks."""

from __future__ import annotations

import dataclasses
import warnings

import coal
import numpy as np
import pinocchio as pin
import pytest
from cloud_helpers import random_primitive, surface_samples

from ccbf_manip import load_robot
from ccbf_manip.exceptions import PerformanceWarning
from ccbf_manip.scene import PointCloud, Scene
from ccbf_manip.terms import KinematicState
from ccbf_manip.terms import cloud as cloud_module
from ccbf_manip.terms.cloud import EMPTY_DISTANCE, VERIFY_TOLERANCE, CloudPairs
from ccbf_manip.terms.cloud_compiled import CompiledSearch

pytestmark = pytest.mark.skipif(
    not CompiledSearch.available(), reason="ccbf_manip_native without CloudSearch (pip install ./native)"
)
RES = 0.02


@pytest.fixture(scope="module")
def panda():
    return load_robot("panda")


@pytest.fixture(scope="module")
def shapes_robot():
    """The panda with a sphere, a capsule, a cylinder and a box added on its links (every local bound)."""
    robot = load_robot("panda")
    gm = robot.collision_model.copy()
    link = {g.parentJoint: g for g in gm.geometryObjects}
    for j, (name, shape) in enumerate(
        [
            ("sphere", coal.Sphere(0.06)),
            ("capsule", coal.Capsule(0.04, 0.2)),
            ("cylinder", coal.Cylinder(0.05, 0.15)),
            ("box", coal.Box(0.1, 0.06, 0.12)),
        ]
    ):
        parent = link[j + 3]
        place = pin.SE3(pin.exp3(np.array([0.3, -0.2, 0.5]) * j), np.array([0.05, 0.02, -0.04]))
        extra = pin.GeometryObject(f"extra_{name}", parent.parentJoint, place, shape)
        extra.parentFrame = parent.parentFrame
        gm.addGeometryObject(extra)
    return dataclasses.replace(robot, collision_model=gm)


def _clouds(rng):
    """Uniform boxes of points, a Gaussian blob and dense primitive surfaces, 60 to 20 000 points."""
    yield rng.uniform([0.0, -0.6, 0.0], [0.8, 0.6, 0.9], (60, 3))
    yield rng.normal([0.4, 0.0, 0.4], 0.2, (3000, 3))
    prims = [random_primitive(rng, f"p{i}", rng.uniform([0.2, -0.4, 0.1], [0.7, 0.4, 0.7])) for i in range(3)]
    yield np.concatenate([surface_samples(p, 6000, rng) for p in prims])
    yield rng.uniform([0.0, -0.6, 0.0], [0.8, 0.6, 0.9], (20000, 3))


def _pair(robot, points, pose=None, **kw):
    """(compiled, NumPy) terms of one cloud of world ``points``, given in the frame of ``pose`` if any."""
    if pose is not None:
        points = (points - pose.translation) @ pose.rotation  # world -> cloud frame
    placed = {} if pose is None else {"pose": pose}
    scene = Scene([PointCloud("cloud", points, resolution=RES, **placed)])
    compiled, reference = CloudPairs(robot, scene, **kw), CloudPairs(robot, scene, compiled=False, **kw)
    assert compiled._compiled is not None and reference._compiled is None
    return compiled, reference


@pytest.mark.parametrize("robot_name", ["panda", "shapes_robot"])
def test_compiled_rows_equal_the_numpy_search(robot_name, request):
    """Same distances up to Coal's tolerance on random configurations and clouds; witnesses and gradients consistent."""
    robot = request.getfixturevalue(robot_name)
    rng = np.random.default_rng(3)
    pin.seed(3)
    data = robot.model.createData()
    worst, rows_checked = 0.0, 0
    for j, points in enumerate(_clouds(rng)):
        # odd clouds in a rotated, shifted frame (the compiled search works in the cloud's frame)
        pose = pin.SE3(pin.exp3(rng.normal(size=3)), rng.normal(size=3)) if j % 2 else None
        compiled, reference = _pair(robot, points, pose)
        for _ in range(6):
            state = KinematicState.compute(robot.model, data, pin.randomConfiguration(robot.model))
            with warnings.catch_warnings():
                warnings.simplefilter("error", PerformanceWarning)  # the first-use check must pass
                a = compiled.evaluate(state)
            capped = reference.uncertified
            b = reference.evaluate(state)
            capped = reference.uncertified > capped  # the NumPy search stopped a row at a bound
            assert a.distances is not None and b.distances is not None
            # separated rows: the same minimum up to GJK's tolerance; where both penetrate, Coal's
            # EPA is not the exact depth (a sphere in a cylinder: mm off), and each search reports
            # the minimum of the voxels it queried
            sep = np.maximum(a.distances, b.distances) > 0.0
            if capped:  # then that row is below the exact one: the compiled one is not lower
                assert np.all(a.distances[sep] >= b.distances[sep] - VERIFY_TOLERANCE)
                continue
            worst = max(worst, float(np.abs(a.distances - b.distances)[sep].max(initial=0.0)))
            rows_checked += int(sep.sum())
            # Coal's witnesses: |p2 - p1| = d for the separated rows, the gradient rows finite
            idx = np.arange(a.distances.size)
            w = compiled.gradients(state, a, idx)
            far = a.distances > 1e-4
            assert w.witnesses is not None
            gap = np.linalg.norm(w.witnesses[:, 1] - w.witnesses[:, 0], axis=1)
            np.testing.assert_allclose(gap[far], a.distances[far], atol=1e-7)
            assert np.all(np.isfinite(w.rows))
        assert compiled._compiled is not None
        assert compiled.uncertified == 0
    assert rows_checked > 100
    assert worst <= VERIFY_TOLERANCE


def test_compiled_gradients_equal_the_numpy_ones_away_from_ties(panda):
    """Where the nearest voxel is unique (the box surface of the FD contract), the rows agree."""
    rng = np.random.default_rng(4)
    pin.seed(4)
    prim = random_primitive(rng, "p", [0.45, -0.15, 0.35])
    compiled, reference = _pair(panda, surface_samples(prim, 8000, rng))
    data = panda.model.createData()
    for _ in range(5):
        state = KinematicState.compute(panda.model, data, pin.randomConfiguration(panda.model))
        a, b = compiled.evaluate(state), reference.evaluate(state)
        idx = np.flatnonzero(a.distances > 0.01)
        ra, rb = compiled.gradients(state, a, idx).rows, reference.gradients(state, b, idx).rows
        np.testing.assert_allclose(ra, rb, atol=1e-6)


def test_capped_rows_report_a_certified_bound_in_both_searches(panda, monkeypatch):
    """With one first query and no more allowed, open rows stop at a bound: below the exact distance, above the block bound."""
    rng = np.random.default_rng(5)
    pin.seed(5)
    points = rng.uniform([0.1, -0.5, 0.0], [0.8, 0.5, 0.9], (20000, 3))
    exact, _ = _pair(panda, points)
    monkeypatch.setattr(cloud_module, "MAX_QUERIES", 0)
    monkeypatch.setattr(cloud_module, "PROBES", 1)
    capped_c, capped_r = _pair(panda, points)
    data = panda.model.createData()
    for _ in range(4):
        state = KinematicState.compute(panda.model, data, pin.randomConfiguration(panda.model))
        d = exact.evaluate(state).distances
        lower = exact.lower_bounds(state)
        sep = d > 0.0  # (where a link penetrates, Coal's EPA depth is not exact: module test above)
        for term in (capped_c, capped_r):
            dc = term.evaluate(state).distances
            assert np.all(dc[sep] <= d[sep] + VERIFY_TOLERANCE)
        # the best-first keys never fall below the block bound they refine
        assert np.all(capped_c.evaluate(state).distances >= lower - 1e-12)
    assert capped_c.uncertified > 0 and capped_r.uncertified > 0
    assert exact.uncertified == 0


def test_empty_cloud_and_empty_frames_in_the_compiled_search(panda):
    compiled = CloudPairs(panda, Scene([PointCloud("cloud", np.zeros((0, 3)))]))
    assert compiled._compiled is not None
    state = KinematicState.compute(panda.model, panda.model.createData(), panda.q0)
    rec = compiled.evaluate(state)
    assert np.all(rec.distances == EMPTY_DISTANCE)
    assert not compiled.gradients(state, rec, np.arange(len(compiled.labels))).rows.any()
    # points arrive, then leave again: the same term follows
    compiled.scene.set_points("cloud", [[0.5, 0.0, 0.5]])
    near = compiled.evaluate(state).distances
    assert np.all(near < EMPTY_DISTANCE)
    compiled.scene.set_points("cloud", np.zeros((0, 3)))
    assert np.all(compiled.evaluate(state).distances == EMPTY_DISTANCE)


def test_a_disagreeing_compiled_search_warns_and_falls_back(panda, monkeypatch):
    """The first-use check can fail: a search off by 1 cm is caught and the NumPy search used."""
    rng = np.random.default_rng(6)
    compiled, reference = _pair(panda, rng.normal([0.4, 0.0, 0.4], 0.2, (2000, 3)))
    real = CompiledSearch.search

    def off(self, *args):
        out = real(self, *args)
        args[-1][:, 0] += 0.01
        return out

    monkeypatch.setattr(CompiledSearch, "search", off)
    state = KinematicState.compute(panda.model, panda.model.createData(), panda.q0)
    with pytest.warns(PerformanceWarning, match="disagrees with the NumPy search"):
        d = compiled.evaluate(state).distances
    assert compiled._compiled is None
    np.testing.assert_allclose(d, reference.evaluate(state).distances, atol=VERIFY_TOLERANCE)


def test_a_failing_compiled_search_warns_and_falls_back(panda, monkeypatch):
    """An error of the kernel never reaches the caller: the NumPy search answers, with a warning."""
    rng = np.random.default_rng(7)
    compiled, reference = _pair(panda, rng.normal([0.4, 0.0, 0.4], 0.2, (2000, 3)))

    def broken(self, *args):
        raise RuntimeError("pose must be a finite rigid transform")

    monkeypatch.setattr(CompiledSearch, "search", broken)
    state = KinematicState.compute(panda.model, panda.model.createData(), panda.q0)
    with pytest.warns(PerformanceWarning, match="compiled point-cloud search failed"):
        d = compiled.evaluate(state).distances
    assert compiled._compiled is None
    np.testing.assert_allclose(d, reference.evaluate(state).distances, atol=VERIFY_TOLERANCE)
    # and afterwards it stays on the NumPy search, quietly
    with warnings.catch_warnings():
        warnings.simplefilter("error", PerformanceWarning)
        compiled.evaluate(KinematicState.compute(panda.model, panda.model.createData(), panda.q0))
