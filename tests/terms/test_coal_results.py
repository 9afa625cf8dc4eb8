"""The Coal result readers: the compiled reader gives exactly what the Python
bindings give, falls back when it cannot be trusted, and rejects bad input with a clear error.

``CCBF_MANIP_REQUIRE_COMPILED=1`` (set by .ci/run) turns "compiled reader not available" from a
skip into a failure, so CI proves the install built it.
"""

from __future__ import annotations

import os
import subprocess
import sys
import warnings

import numpy as np
import pinocchio as pin
import pytest

from ccbf_manip.exceptions import PerformanceWarning
from ccbf_manip.field import DistanceField
from ccbf_manip.robot import load_robot
from ccbf_manip.scene import Box, Capsule, Cylinder, Scene, Sphere
from ccbf_manip.terms import coal_results
from ccbf_manip.terms.coal_results import CompiledResults, PythonResults, bindings_table, make_results
from ccbf_manip.terms.term import KinematicState

REQUIRED = os.environ.get("CCBF_MANIP_REQUIRE_COMPILED", "") == "1"


def _need_compiled() -> None:
    if coal_results._COMPILED is None:
        if REQUIRED:
            pytest.fail(f"CCBF_MANIP_REQUIRE_COMPILED=1 but {coal_results.compiled_status()}")
        pytest.skip(coal_results.compiled_status())


def test_compiled_reader_is_available_when_required():
    """CI installs with a compiler: the build must have produced a usable reader."""
    _need_compiled()
    assert coal_results.compiled_status().startswith("compiled reader")


def _scene(rng: np.random.Generator, k: int) -> Scene:
    out = []
    for i in range(k):
        pose = pin.SE3(pin.rpy.rpyToMatrix(*rng.uniform(-np.pi, np.pi, 3)), rng.uniform([-0.6, -0.6, 0.0], 0.6))
        kind = i % 4
        if kind == 0:
            out.append(Sphere(f"o{i}", rng.uniform(0.02, 0.08), pose=pose))
        elif kind == 1:
            out.append(Box(f"o{i}", tuple(rng.uniform(0.03, 0.15, 3)), pose=pose))
        elif kind == 2:
            out.append(Cylinder(f"o{i}", 0.04, 0.2, pose=pose))
        else:
            out.append(Capsule(f"o{i}", 0.03, 0.15, pose=pose))
    return Scene(out)


@pytest.fixture(scope="module", params=["panda", "z1", "ur5"])
def field(request):
    robot = load_robot(request.param)
    return DistanceField(robot, _scene(np.random.default_rng(3), 12), self_collision=True)


@pytest.mark.parametrize("robot_name", ["panda", "z1", "ur5"])
def test_compiled_and_python_readers_agree_bitwise(robot_name):
    """Two identical fields, one per reader, fed the same queries (all pairs, then random
    subsets as culling makes them): every field of every result identical, and the compiled
    table is what the bindings read back. Random q in the joint limits among 12 obstacles, so
    penetration (EPA) results are covered too.

    (Coal keeps a support-point hint per pair between queries, so a pair's result depends on
    its previous queries by up to ~1e-10: hence one geometry data per reader, same history.)
    """
    _need_compiled()
    robot = load_robot(robot_name)
    scene = _scene(np.random.default_rng(3), 12)
    fields = [DistanceField(robot, scene, self_collision=True) for _ in range(2)]
    readers = [
        make_results(f.pairs.geometry_model, f.pairs.geometry_data, compiled=c)
        for f, c in zip(fields, (True, False), strict=True)
    ]
    compiled, python = readers
    rng = np.random.default_rng(0)
    penetrating = 0
    for trial in range(40):
        q = pin.randomConfiguration(robot.model, robot.lower, robot.upper)
        for f in fields:
            KinematicState.compute(robot.model, f.data, q)
            pin.updateGeometryPlacements(robot.model, f.data, f.pairs.geometry_model, f.pairs.geometry_data)
        n = compiled.n_pairs
        idx = None if trial % 2 == 0 else np.sort(rng.choice(n, size=n // 3, replace=False))
        sel = compiled.all_pairs if idx is None else idx
        d_c, d_py = compiled.query(idx), python.query(idx)
        assert np.array_equal(d_c, d_py, equal_nan=True)
        assert np.array_equal(compiled.table[sel], bindings_table(fields[0].pairs._results, sel), equal_nan=True)
        pts_c, n_c = compiled.witnesses(sel, normals=True)
        pts_p, n_p = python.witnesses(sel, normals=True)
        assert np.array_equal(pts_c, pts_p) and np.array_equal(n_c, n_p)
        penetrating += int((d_c < 0).sum())
    assert penetrating > 0  # the comparison covered penetration (EPA) results too
    assert not compiled.fallback


def test_field_evaluations_agree_with_either_reader():
    """D, values and witnesses (bitwise) and ∇D (to rounding) of the controller's path (culling
    on, K = 40) and of full evaluations do not depend on the reader."""
    _need_compiled()
    robot = load_robot("panda")
    scene = _scene(np.random.default_rng(5), 40)
    a = DistanceField(robot, scene, self_collision=True)
    b = DistanceField(robot, scene, self_collision=True)
    b.pairs.results = make_results(b.pairs.geometry_model, b.pairs.geometry_data, compiled=False)
    assert a.pairs.results.compiled and not b.pairs.results.compiled
    rng = np.random.default_rng(1)
    for _ in range(30):
        q = rng.uniform(robot.lower, robot.upper)
        for full in (True, False):
            ea, eb = a.evaluate(q, full_jacobian=full), b.evaluate(q, full_jacobian=full)
            assert ea.D == eb.D or (np.isnan(ea.D) and np.isnan(eb.D))
            # rows: compiled kernel vs NumPy's matrix product (summation order): ~1e-17
            assert np.allclose(ea.gradient, eb.gradient, rtol=1e-12, atol=1e-15)
            assert np.array_equal(ea.values, eb.values, equal_nan=True)
            assert np.array_equal(ea.witness_points, eb.witness_points, equal_nan=True)


def test_bad_input_is_rejected_with_a_clear_error(field):
    _need_compiled()
    pairs = field.pairs
    reader = coal_results._COMPILED
    n = len(pairs._results)
    table = np.zeros((n, coal_results.COLUMNS))
    with pytest.raises(IndexError, match=r"pair index .* outside \[0, "):
        reader.query(pairs.geometry_model, pairs.geometry_data, np.array([n], dtype=np.int64), table)
    with pytest.raises(ValueError, match="int64"):
        reader.query(pairs.geometry_model, pairs.geometry_data, np.array([0.0]), table)
    with pytest.raises(ValueError, match=r"shape \(n_pairs, 10\)"):
        reader.read(pairs.geometry_data, np.array([0], dtype=np.int64), np.zeros((n, 9)))
    with pytest.raises(ValueError, match="C-contiguous"):
        reader.read(pairs.geometry_data, np.array([0], dtype=np.int64), np.zeros((10, n)).T)


def test_results_that_disagree_with_the_bindings_make_it_fall_back(field, monkeypatch):
    """The first query is checked against the Python bindings; a reader whose table differs
    (here: the real reader, then one value corrupted) is dropped with one warning."""
    _need_compiled()
    real = coal_results._COMPILED

    class Corrupting:
        PINOCCHIO_VERSION, COAL_VERSION = real.PINOCCHIO_VERSION, real.COAL_VERSION

        @staticmethod
        def query(gm, gd, idx, table):
            real.query(gm, gd, idx, table)
            table[idx[0], 4] += 1e-3  # p₂.x of the first pair

        read = staticmethod(real.read)

    monkeypatch.setattr(coal_results, "_COMPILED", Corrupting)
    pairs = field.pairs
    reader = CompiledResults(pairs.geometry_model, pairs.geometry_data)
    with pytest.warns(PerformanceWarning, match="query returned other results than its Python reference"):
        d = reader.query(None)
    assert reader.fallback
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        d2 = reader.query(None)  # now the Python reader: no second warning, the true results
    assert np.array_equal(d2, [r.min_distance for r in pairs._results])
    assert np.allclose(d, d2, rtol=0, atol=1e-9)  # Coal's hint history (see the bitwise test)
    pts, _ = reader.witnesses(np.array([0]), normals=False)
    assert np.array_equal(pts[1], np.asarray(pairs._results[0].getNearestPoint2()))


def test_version_mismatch_selects_the_python_reader(monkeypatch):
    _need_compiled()
    monkeypatch.setattr(coal_results._COMPILED, "PINOCCHIO_VERSION", "0.0.1")
    module, status = coal_results._load_compiled()
    assert module is None
    assert "built for pinocchio 0.0.1" in status and pin.__version__ in status and "reinstall" in status


def test_environment_variable_forces_the_python_reader():
    code = (
        "import pinocchio as pin\n"
        "from ccbf_manip.terms.coal_results import compiled_status, make_results\n"
        "from ccbf_manip.field import DistanceField\nfrom ccbf_manip.robot import load_robot\n"
        "f = DistanceField(load_robot('planar_4dof'), None)\n"
        "print(compiled_status(), '|', type(f.pairs.results).__name__)\n"
        "gm = pin.GeometryModel()\n"
        "try:\n    make_results(gm, pin.GeometryData(gm), compiled=True)\n"
        "except RuntimeError as e:\n    print('RuntimeError:', e)\n"
    )
    env = dict(os.environ, CCBF_MANIP_COMPILED="0")
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True).stdout
    assert "Python reader (CCBF_MANIP_COMPILED=0) | PythonResults" in out
    assert "RuntimeError: the compiled Coal reader is not available: Python reader (CCBF_MANIP_COMPILED=0)" in out


def test_python_reader_is_the_reference(field):
    """The Python reader's distances are Coal's (the bindings' results, read back)."""
    pairs = field.pairs
    reader = PythonResults(pairs.geometry_model, pairs.geometry_data)
    robot = field.robot
    KinematicState.compute(robot.model, field.data, robot.q0)
    pin.updateGeometryPlacements(robot.model, field.data, pairs.geometry_model, pairs.geometry_data)
    d = reader.query(None)
    assert np.array_equal(d, [r.min_distance for r in pairs._results])


@pytest.mark.parametrize("robot_name", ["panda", "z1", "ur5"])
def test_compiled_lower_bounds_match_numpy_and_bound_the_distance(robot_name):
    """The compiled culling bounds equal the NumPy reference to 1e-12 m (both well inside
    BOUND_SLACK = 1e-9 m) and never exceed Coal's distance, for every pair, moved obstacles too."""
    _need_compiled()
    robot = load_robot(robot_name)
    scene = _scene(np.random.default_rng(8), 30)
    field = DistanceField(robot, scene, self_collision=True)
    pairs = field.pairs
    rng = np.random.default_rng(2)
    worst = 0.0
    for trial in range(30):
        if trial % 3 == 0:  # move an obstacle: the cached centres must follow
            name = scene.names[trial % len(scene.names)]
            scene.set_pose(name, rng.uniform([-0.6, -0.6, 0.0], 0.6))
        q = pin.randomConfiguration(robot.model, robot.lower, robot.upper)
        d = field.pair_distances(q)  # syncs the scene, places the geometries
        state = KinematicState(q, robot.model, field.data)
        fast, ref = pairs.lower_bounds(state), pairs.lower_bounds_numpy(state)
        worst = max(worst, float(np.abs(fast - ref).max()))
        assert np.all(fast <= d)
    assert worst <= 1e-12
    assert pairs._kernel_ok


@pytest.mark.parametrize(
    ("robot_name", "squared", "scale"), [("panda", False, 1.0), ("z1", True, 2.0), ("ur5", False, 0.5)]
)
def test_compiled_rows_match_the_numpy_rows(robot_name, squared, scale):
    """The compiled ∇F rows, normals and witnesses equal the NumPy path's to 1e-12 (relative),
    F = s·d and s·d|d| alike; the kernel declines (None) rows it must not handle."""
    _need_compiled()
    robot = load_robot(robot_name)
    field = DistanceField(robot, _scene(np.random.default_rng(4), 20), self_collision=True, squared=squared,
                          distance_scale=scale)  # fmt: skip
    pairs = field.pairs
    pairs.refine_limit = -np.inf
    rng = np.random.default_rng(6)
    used = 0
    for _ in range(25):
        q = pin.randomConfiguration(robot.model, robot.lower, robot.upper)
        field.pair_distances(q)
        pairs.values(KinematicState(q, robot.model, field.data))
        state = KinematicState(q, robot.model, field.data)
        idx = np.sort(rng.choice(len(pairs.labels), size=15, replace=False))
        fast = pairs._kernel_rows(state, idx, pairs._d[idx])
        if fast is None:
            continue
        used += 1
        w_fast, n_fast = pairs._witness.copy(), pairs._normal.copy()
        results, pairs.results = pairs.results, make_results(pairs.geometry_model, pairs.geometry_data, compiled=False)
        try:
            slow = pairs.rows(state, idx)
        finally:
            pairs.results = results
        assert np.allclose(fast, slow, rtol=1e-12, atol=1e-14 * np.abs(slow).max())
        assert np.array_equal(w_fast, pairs._witness) and np.allclose(n_fast, pairs._normal, rtol=0, atol=1e-15)
    assert used >= 10


@pytest.mark.parametrize("robot_name", ["panda", "z1", "ur5"])
def test_compiled_culled_query_matches_the_staged_python_path(robot_name, monkeypatch):
    """The one-call culled query (lower bounds, seeds, band, smallest-distance pass) queries the
    same pairs as the staged NumPy path and gets the same distances (bitwise: same pairs, same
    Coal history per pair); culled rows carry the same lower bounds to 1e-12 m."""
    _need_compiled()
    calls = []
    real = coal_results.culled_query

    def counted(*args, **kwargs):
        out = real(*args, **kwargs)
        calls.append(out)
        return out

    monkeypatch.setattr(coal_results, "culled_query", counted)
    robot = load_robot(robot_name)
    scene = _scene(np.random.default_rng(11), 60)
    fast = DistanceField(robot, scene, self_collision=True)
    slow = DistanceField(robot, scene, self_collision=True)
    slow.pairs.results = make_results(slow.pairs.geometry_model, slow.pairs.geometry_data, compiled=False)
    assert len(fast.pairs.labels) >= fast.pairs.cull_min_pairs
    for _ in range(30):
        q = pin.randomConfiguration(robot.model, robot.lower, robot.upper)
        ea, eb = fast.evaluate(q, full_jacobian=False), slow.evaluate(q, full_jacobian=False)
        assert np.array_equal(fast.pairs.culled, slow.pairs.culled)
        assert fast.n_computed == slow.n_computed
        c = ~fast.pairs.culled
        da, db = fast.pairs.distances(), slow.pairs.distances()
        assert np.array_equal(da[c], db[c])
        assert np.allclose(da[~c], db[~c], rtol=0, atol=1e-12)
        assert ea.D == pytest.approx(eb.D, abs=1e-12)
    # the first evaluation verifies the bounds on the NumPy path, every later one used the kernel
    assert len(calls) == 29 and not any(failed for _, failed in calls)


def test_a_failed_query_in_the_culled_kernel_falls_back_to_the_staged_path(monkeypatch):
    """culled_query stops at a failed Coal query; the caller then runs the staged Python path
    (which retries it): same culling, same distances as a field that never used the kernel."""
    _need_compiled()
    robot = load_robot("panda")
    scene = _scene(np.random.default_rng(21), 40)
    fast, ref = DistanceField(robot, scene, self_collision=True), DistanceField(robot, scene, self_collision=True)
    ref.pairs.results = make_results(ref.pairs.geometry_model, ref.pairs.geometry_data, compiled=False)
    real, seen = coal_results.culled_query, []

    def failing(*args, **kwargs):
        n, _ = real(*args, **kwargs)
        seen.append(n)
        return n, True  # as if the last query had failed

    monkeypatch.setattr(coal_results, "culled_query", failing)
    for q in [robot.q0, *(pin.randomConfiguration(robot.model, robot.lower, robot.upper) for _ in range(5))]:
        a, b = fast.evaluate(q, full_jacobian=False), ref.evaluate(q, full_jacobian=False)
        assert np.array_equal(a.culled, b.culled)
        assert np.allclose(a.values, b.values, rtol=0, atol=1e-9) and a.D == pytest.approx(b.D, abs=1e-9)
    assert len(seen) == 5  # every evaluation after the first tried the kernel, then fell back


def test_lower_bounds_that_disagree_with_numpy_are_dropped(monkeypatch):
    """A compiled bound that differs from the NumPy reference (here: shifted by 1 mm) is caught
    on first use, warned about once, and never used: culling then runs on the NumPy bounds."""
    _need_compiled()
    real = coal_results.lower_bounds

    def shifted(data, bounds, out):
        real(data, bounds, out)
        out += 1e-3

    monkeypatch.setattr(coal_results, "lower_bounds", shifted)
    robot = load_robot("panda")
    field = DistanceField(robot, _scene(np.random.default_rng(22), 40), self_collision=True)
    with pytest.warns(PerformanceWarning, match="lower_bounds returned other results"):
        field.evaluate(robot.q0, full_jacobian=False)
    assert field.pairs._kernel_ok is False
    state = KinematicState.compute(robot.model, field.data, robot.q0)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        for _ in range(3):
            assert np.array_equal(field.pairs.lower_bounds(state), field.pairs.lower_bounds_numpy(state))
            field.evaluate(robot.q0, full_jacobian=False)
