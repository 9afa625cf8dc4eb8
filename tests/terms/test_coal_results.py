"""The kernel strategies (terms/kernels.py): the compiled kernels give what their Python references
give, every one of them swaps itself for the Python one on a mismatch or an exception (one
warning), and the compiled module rejects bad input with a clear error.

``CCBF_MANIP_REQUIRE_COMPILED=1`` (set by .ci/run) turns "compiled reader not available" from a
skip into a failure, so CI proves the install built it.
"""

from __future__ import annotations

import importlib
import os
import subprocess
import sys
import warnings

import numpy as np
import pinocchio as pin
import pytest

from ccbf_manip import compiled
from ccbf_manip.exceptions import PerformanceWarning
from ccbf_manip.field import DistanceField
from ccbf_manip.robot import load_robot
from ccbf_manip.scene import Box, Capsule, Cylinder, Scene, Sphere
from ccbf_manip.terms import coal_results
from ccbf_manip.terms.coal_results import bindings_table
from ccbf_manip.terms.kernels import CompiledKernel, PythonKernel, choose_kernel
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
        choose_kernel(f.pairs.geometry_model, f.pairs.geometry_data, compiled=c)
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
        assert np.array_equal(compiled.table[sel], bindings_table(compiled.results, sel), equal_nan=True)
        pts_c, n_c = compiled.witnesses(sel, normals=True)
        pts_p, n_p = python.witnesses(sel, normals=True)
        assert np.array_equal(pts_c, pts_p) and np.array_equal(n_c, n_p)
        penetrating += int((d_c < 0).sum())
    assert penetrating > 0  # the comparison covered penetration (EPA) results too
    assert compiled.swapped is None


def test_field_evaluations_agree_with_either_reader():
    """Values of computed rows and witnesses (bitwise), bounds of culled rows, D and ∇D (to rounding)
    of the controller's path (culling on, K = 40) and of full evaluations do not depend on the kernel."""
    _need_compiled()
    robot = load_robot("panda")
    scene = _scene(np.random.default_rng(5), 40)
    a = DistanceField(robot, scene, self_collision=True)
    b = DistanceField(robot, scene, self_collision=True)
    b.pairs.use_kernel(compiled=False)
    assert a.pairs.kernel.compiled and not b.pairs.kernel.compiled
    rng = np.random.default_rng(1)
    for _ in range(30):
        q = rng.uniform(robot.lower, robot.upper)
        for full in (True, False):
            ea, eb = a.evaluate(q, full_jacobian=full), b.evaluate(q, full_jacobian=full)
            assert ea.D == pytest.approx(eb.D, abs=1e-12) or (np.isnan(ea.D) and np.isnan(eb.D))
            # rows: compiled kernel vs NumPy's matrix product (summation order): ~1e-17
            assert np.allclose(ea.gradient, eb.gradient, rtol=1e-12, atol=1e-15)
            assert np.array_equal(ea.culled, eb.culled)
            c = ea.culled  # computed rows bitwise; culled rows are bounds, compiled vs NumPy: 1e-12
            assert np.array_equal(ea.values[~c], eb.values[~c], equal_nan=True)
            assert np.allclose(ea.values[c], eb.values[c], rtol=0, atol=1e-12)
            assert np.array_equal(ea.witness_points, eb.witness_points, equal_nan=True)


def test_bad_input_is_rejected_with_a_clear_error(field):
    _need_compiled()
    pairs = field.pairs
    reader = coal_results._COMPILED
    n = pairs.kernel.n_pairs
    table = np.zeros((n, coal_results.COLUMNS))
    with pytest.raises(IndexError, match=r"pair index .* outside \[0, "):
        reader.query(pairs.geometry_model, pairs.geometry_data, np.array([n], dtype=np.int64), table)
    with pytest.raises(ValueError, match="int64"):
        reader.query(pairs.geometry_model, pairs.geometry_data, np.array([0.0]), table)
    with pytest.raises(ValueError, match=r"shape \(n_pairs, 10\)"):
        reader.read(pairs.geometry_data, np.array([0], dtype=np.int64), np.zeros((n, 9)))
    with pytest.raises(ValueError, match="C-contiguous"):
        reader.read(pairs.geometry_data, np.array([0], dtype=np.int64), np.zeros((10, n)).T)


def _reload_with(monkeypatch, module=None, error=None):
    """``_load_compiled()`` with ``import ccbf_manip_native`` giving ``module`` or raising ``error``."""
    real = importlib.import_module

    def import_module(name, *args):
        if name != "ccbf_manip_native":
            return real(name, *args)
        if error is not None:
            raise error
        return module

    monkeypatch.setattr(importlib, "import_module", import_module)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        loaded, status = compiled._load_compiled()
    return loaded, status, [w for w in caught if issubclass(w.category, PerformanceWarning)]


def test_version_mismatch_selects_the_python_reader_and_warns(monkeypatch):
    """A module built for another Pinocchio (a stale wheel) warns once, naming both versions."""
    _need_compiled()
    monkeypatch.setattr(coal_results._COMPILED, "PINOCCHIO_VERSION", "0.0.1")
    module, status, caught = _reload_with(monkeypatch, coal_results._COMPILED)
    assert module is None
    assert "built for pinocchio 0.0.1" in status and pin.__version__ in status
    assert len(caught) == 1 and "built for pinocchio 0.0.1" in str(caught[0].message)
    assert "pip install ./native" in str(caught[0].message)


def test_kernel_abi_mismatch_selects_the_python_reader_and_warns(monkeypatch):
    """A module of another kernel interface (same library versions) is not used: it would raise
    or, worse, misread its arguments on every step."""
    _need_compiled()
    assert coal_results._COMPILED.KERNEL_ABI == coal_results.KERNEL_ABI
    monkeypatch.setattr(coal_results._COMPILED, "KERNEL_ABI", coal_results.KERNEL_ABI + 1)
    module, status, caught = _reload_with(monkeypatch, coal_results._COMPILED)
    assert module is None and "kernel interface" in status
    assert len(caught) == 1 and f"needs {coal_results.KERNEL_ABI}" in str(caught[0].message)


def test_a_module_that_does_not_import_warns(monkeypatch):
    """Installed but unloadable (a library of another version): warned, with the loader's reason."""
    error = ImportError("libpinocchio_default.so.4.0.0: cannot open shared object file")
    module, status, caught = _reload_with(monkeypatch, error=error)
    assert module is None and "does not import" in status
    assert len(caught) == 1 and "libpinocchio_default.so.4.0.0" in str(caught[0].message)


def test_an_absent_module_is_quiet(monkeypatch):
    """No compiled part installed (no compiler, or never asked for): the Python reader, no warning."""
    error = ModuleNotFoundError("No module named 'ccbf_manip_native'", name="ccbf_manip_native")
    module, status, caught = _reload_with(monkeypatch, error=error)
    assert module is None and "not installed" in status
    assert caught == []


def test_a_missing_dependency_of_the_module_is_not_absence(monkeypatch):
    error = ModuleNotFoundError("No module named 'pinocchio.pinocchio_pywrap_default'", name="pinocchio.x")
    module, status, caught = _reload_with(monkeypatch, error=error)
    assert module is None and len(caught) == 1


def test_environment_variable_forces_the_python_reader():
    code = (
        "import pinocchio as pin\n"
        "from ccbf_manip.terms.coal_results import compiled_status\n"
        "from ccbf_manip.terms.kernels import choose_kernel\n"
        "from ccbf_manip.field import DistanceField\nfrom ccbf_manip.robot import load_robot\n"
        "f = DistanceField(load_robot('planar_4dof'), None)\n"
        "print(compiled_status(), '|', type(f.pairs.kernel).__name__)\n"
        "gm = pin.GeometryModel()\n"
        "try:\n    choose_kernel(gm, pin.GeometryData(gm), compiled=True)\n"
        "except RuntimeError as e:\n    print('RuntimeError:', e)\n"
    )
    env = dict(os.environ, CCBF_MANIP_COMPILED="0")
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True).stdout
    assert "Python reader (CCBF_MANIP_COMPILED=0) | PythonKernel" in out
    assert "RuntimeError: the compiled Coal kernels are not available: Python reader (CCBF_MANIP_COMPILED=0)" in out


def test_python_reader_is_the_reference(field):
    """The Python kernel's distances are Coal's (the bindings' results, read back)."""
    pairs = field.pairs
    reader = PythonKernel(pairs.geometry_model, pairs.geometry_data)
    robot = field.robot
    KinematicState.compute(robot.model, field.data, robot.q0)
    pin.updateGeometryPlacements(robot.model, field.data, pairs.geometry_model, pairs.geometry_data)
    d = reader.query(None)
    assert np.array_equal(d, [r.min_distance for r in reader.results])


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
    assert pairs.kernel.compiled and pairs.kernel.swapped is None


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
    reference = PythonKernel(pairs.geometry_model, pairs.geometry_data)
    rng = np.random.default_rng(6)
    used = 0
    for _ in range(25):
        q = pin.randomConfiguration(robot.model, robot.lower, robot.upper)
        state = KinematicState.compute(robot.model, field.data, q)
        rec = pairs.evaluate(state)
        idx = np.sort(rng.choice(len(pairs.labels), size=15, replace=False))
        fast = pairs.kernel.pair_rows(state.data, idx, rec.distances[idx], pairs.pair_set.pair_masks, pairs.coincident)
        if fast is None:
            continue
        used += 1
        out = pairs.gradients(state, rec, idx, exact_below=-np.inf)
        kernel, pairs.kernel = pairs.kernel, reference
        try:
            slow = pairs.gradients(state, rec, idx, exact_below=-np.inf)
        finally:
            pairs.kernel = kernel
        assert np.allclose(out.rows, slow.rows, rtol=1e-12, atol=1e-14 * np.abs(slow.rows).max())
        assert np.array_equal(out.witnesses, slow.witnesses)
        assert np.allclose(
            fast[1], (slow.witnesses[:, 1] - slow.witnesses[:, 0]) / rec.distances[idx, None], rtol=0, atol=1e-15
        )
    assert used >= 10
    assert pairs.kernel.swapped is None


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
    slow.pairs.use_kernel(compiled=False)
    assert len(fast.pairs.labels) >= fast.pairs.cull_min_pairs
    if robot_name != "z1":  # the compiled call applies the plateau lifts too (panda 35 pairs, ur5 56 here)
        assert fast.pairs.plateau_pairs
    npairs = len(fast.pairs.labels)
    for _ in range(30):
        q = pin.randomConfiguration(robot.model, robot.lower, robot.upper)
        ea, eb = fast.evaluate(q, full_jacobian=False), slow.evaluate(q, full_jacobian=False)
        assert np.array_equal(ea.culled, eb.culled)
        assert fast.n_computed == slow.n_computed
        c = ~ea.culled[:npairs]
        da, db = ea.values[:npairs], eb.values[:npairs]
        assert np.array_equal(da[c], db[c])
        assert np.allclose(da[~c], db[~c], rtol=0, atol=1e-12)
        assert ea.D == pytest.approx(eb.D, abs=1e-12)
    # every evaluation used the kernel (the first one checked against the staged reference)
    assert len(calls) == 30 and not any(failed for _, failed in calls)
    assert fast.pairs.kernel.compiled and fast.pairs.kernel.swapped is None


def test_a_failed_query_in_the_culled_kernel_falls_back_to_the_staged_path(monkeypatch):
    """culled_query stops at a failed Coal query; the caller then runs the staged Python path
    (which retries it): same culling, same distances as a field that never used the kernel."""
    _need_compiled()
    robot = load_robot("panda")
    scene = _scene(np.random.default_rng(21), 40)
    fast, ref = DistanceField(robot, scene, self_collision=True), DistanceField(robot, scene, self_collision=True)
    ref.pairs.use_kernel(compiled=False)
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
    assert len(seen) == 6  # every evaluation tried the kernel, then took the staged path
    assert fast.pairs.kernel.compiled  # a failed Coal query is not a kernel failure


def _corrupt(name: str, real):
    """A compiled kernel whose results are off (1 mm, or 1e-6 relative on rows)."""

    def query(gm, gd, idx, table):
        real(gm, gd, idx, table)
        table[idx[0], 4] += 1e-3  # p₂.x of the first pair

    def lower_bounds(data, bounds, out):
        real(data, bounds, out)
        out += 1e-3

    def culled_query(*args):
        n, failed = real(*args)
        d, computed = args[9], args[10]
        d[np.flatnonzero(computed)[0]] += 1e-3
        return n, failed

    def pair_rows(*args):
        status, err, gap = real(*args)
        args[6][:] *= 1.0 + 1e-6
        return status, err, gap

    return {"query": query, "lower_bounds": lower_bounds, "culled_query": culled_query, "pair_rows": pair_rows}[name]


def _raising(name: str, real):
    def boom(*args, **kwargs):
        raise RuntimeError(f"{name} exploded")

    return boom


@pytest.mark.parametrize("fault", ["mismatch", "exception"])
@pytest.mark.parametrize("kernel", ["query", "lower_bounds", "culled_query", "pair_rows"])
def test_a_compiled_kernel_that_fails_its_check_swaps_itself_for_the_python_one(kernel, fault, monkeypatch):
    """Each compiled kernel is checked the first time its output is used: a result that differs
    from its Python reference, or an exception, makes the pairs term warn once (naming the kernel)
    and use the Python kernel from then on, with the reference's results."""
    _need_compiled()
    real = getattr(coal_results, kernel)
    monkeypatch.setattr(coal_results, kernel, (_corrupt if fault == "mismatch" else _raising)(kernel, real))
    robot = load_robot("panda")
    scene = _scene(np.random.default_rng(22), 40)
    field = DistanceField(robot, scene, self_collision=True)
    ref = DistanceField(robot, scene, self_collision=True)
    ref.pairs.use_kernel(compiled=False)
    assert len(field.pairs.labels) >= field.pairs.cull_min_pairs  # the culled kernels run
    assert isinstance(field.pairs.kernel, CompiledKernel)
    qs = [robot.q0, *(pin.randomConfiguration(robot.model, robot.lower, robot.upper) for _ in range(3))]
    with warnings.catch_warnings(record=True) as seen:
        warnings.simplefilter("always")
        for q in qs:
            for full in (False, True):
                a, b = field.evaluate(q, full_jacobian=full), ref.evaluate(q, full_jacobian=full)
                assert a.D == pytest.approx(b.D, abs=1e-9)
                assert np.allclose(a.gradient, b.gradient, rtol=1e-7, atol=1e-9)
    perf = [w for w in seen if issubclass(w.category, PerformanceWarning)]
    assert len(perf) == 1 and f"ccbf_manip_native.{kernel} " in str(perf[0].message)
    assert ("raised RuntimeError" in str(perf[0].message)) == (fault == "exception")
    assert type(field.pairs.kernel) is PythonKernel
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        field.evaluate(robot.q0, full_jacobian=False)


def test_a_reader_that_disagrees_after_a_retry_swaps_too(field, monkeypatch):
    """The compiled ``read`` (results re-queried outside a query: retries) is checked on first use too."""
    _need_compiled()
    real = coal_results.read

    def corrupting(gd, idx, table):
        real(gd, idx, table)
        table[idx[0], 1] += 1e-3

    monkeypatch.setattr(coal_results, "read", corrupting)
    pairs = field.pairs
    kernel = CompiledKernel(pairs.geometry_model, pairs.geometry_data)
    robot = field.robot
    KinematicState.compute(robot.model, field.data, robot.q0)
    pin.updateGeometryPlacements(robot.model, field.data, pairs.geometry_model, pairs.geometry_data)
    kernel.query(None)
    with pytest.warns(PerformanceWarning, match="read returned other results than its Python reference"):
        kernel.refresh(np.array([0]))
    assert kernel.swapped
    pts, _ = kernel.witnesses(np.array([0]), normals=False)  # now read through the bindings
    assert np.array_equal(pts[0], np.asarray(kernel.results[0].getNearestPoint1()))


def test_query_all_gives_the_distances_and_their_range():
    """query_all: the compiled query_distances (after the first query's check) against the Python
    reader and NumPy's min / max |d|, bitwise, penetrating pairs included."""
    _need_compiled()
    if coal_results.compiled_attribute("query_distances") is None:
        pytest.skip("ccbf_manip_native without query_distances (an older build)")
    robot = load_robot("panda")
    scene = _scene(np.random.default_rng(5), 12)
    fields = [DistanceField(robot, scene, self_collision=True) for _ in range(2)]
    compiled, python = (
        choose_kernel(f.pairs.geometry_model, f.pairs.geometry_data, compiled=c)
        for f, c in zip(fields, (True, False), strict=True)
    )
    for _ in range(12):
        q = pin.randomConfiguration(robot.model, robot.lower, robot.upper)
        for f in fields:
            KinematicState.compute(robot.model, f.data, q)
            pin.updateGeometryPlacements(robot.model, f.data, f.pairs.geometry_model, f.pairs.geometry_data)
        d, low, high = compiled.query_all()
        ref = python.query(None)
        assert np.array_equal(d, ref) and low == float(ref.min()) and high == float(np.abs(ref).max())
        assert np.array_equal(compiled.table, bindings_table(compiled.results, compiled.all_pairs), equal_nan=True)
    assert "query" not in compiled.unchecked and compiled.swapped is None
