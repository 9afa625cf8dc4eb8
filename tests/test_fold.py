"""The fold of the terms into D(q) (ccbf_manip.fold): the compiled twin against its NumPy reference."""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest

from ccbf_manip import DistanceField
from ccbf_manip.exceptions import PerformanceWarning
from ccbf_manip.fold import CompiledFold, NumpyFold, choose_fold, softmin_at
from ccbf_manip.robot import load_robot
from ccbf_manip.scene import Box, Scene, Sphere
from ccbf_manip.terms.coal_results import compiled_attribute

needs_compiled = pytest.mark.skipif(
    not isinstance(choose_fold(), CompiledFold), reason="ccbf_manip_native without the compiled fold"
)


def test_reference_is_the_softmin():
    g = np.array([0.3, 0.1, 0.7, 0.1])
    s, w = NumpyFold().softmin(g, 0.05, 0.1)
    expected = 0.1 - 0.05 * math.log(np.mean(np.exp(-(g - 0.1) / 0.05)))
    assert s == pytest.approx(expected, rel=1e-15)
    assert w.sum() == pytest.approx(1.0, rel=1e-15)
    grad, rate = NumpyFold().gradient(w, np.array([1, 3]), np.eye(2), None)
    assert np.array_equal(grad, w[[1, 3]]) and rate == 0.0


@needs_compiled
@pytest.mark.parametrize("m", [1, 7, 62, 4858])
def test_compiled_matches_reference(m):
    rng = np.random.default_rng(m)
    g = rng.uniform(-0.05, 0.5, m)
    fold = choose_fold()
    s, w = fold.softmin(g, 0.01, float(g.min()))
    ref_s, ref_w = softmin_at(g, 0.01, float(g.min()))
    assert abs(s - ref_s) <= 1e-14 and np.allclose(w, ref_w, rtol=1e-13, atol=0.0)
    idx = np.sort(rng.choice(m, size=max(1, m // 3), replace=False))
    rows, times = rng.normal(size=(idx.size, 7)), rng.normal(size=idx.size)
    for t in (times, None):
        grad, rate = fold.gradient(w, idx, rows, t)
        ref_grad, ref_rate = NumpyFold().gradient(w, idx, rows, t)
        assert np.allclose(grad, ref_grad, rtol=1e-13, atol=1e-15) and rate == pytest.approx(ref_rate, abs=1e-14)
    # a non-contiguous gradient block (a transposed view) is copied, not a kernel failure
    grad, _ = fold.gradient(w, idx, np.asfortranarray(rows), None)
    assert np.allclose(grad, NumpyFold().gradient(w, idx, rows, None)[0], rtol=1e-13, atol=1e-15)
    assert fold.swapped is None and not fold.unchecked


@needs_compiled
def test_compiled_functions_reject_bad_arrays():
    softmin, weighted_rows = compiled_attribute("softmin"), compiled_attribute("weighted_rows")
    g = np.linspace(0.0, 1.0, 5)
    with pytest.raises(ValueError, match="w_out must have the size"):
        softmin(g, 0.01, 0.0, np.zeros(3))
    with pytest.raises(ValueError, match="outside"):
        weighted_rows(g, np.array([0, 9]), np.zeros((2, 3)), None, np.zeros(3))
    with pytest.raises(ValueError, match="int64"):
        weighted_rows(g, np.array([0, 1], dtype=np.int32), np.zeros((2, 3)), None, np.zeros(3))
    with pytest.raises(ValueError, match="rows must be"):
        weighted_rows(g, np.array([0, 1]), np.zeros((2, 4)), None, np.zeros(3))


def test_a_wrong_compiled_result_hands_over_to_the_reference():
    def wrong_softmin(g, h, gmin, w):
        w[:] = 1.0 / g.size
        return gmin  # not the softmin

    def raising_rows(w, index, rows, times, grad):
        raise RuntimeError("boom")

    g = np.array([0.2, 0.1, 0.4])
    fold = CompiledFold(wrong_softmin, raising_rows)
    with pytest.warns(PerformanceWarning, match="other results than its NumPy reference"):
        s, w = fold.softmin(g, 0.05, 0.1)
    assert (s, w.tolist()) == (softmin_at(g, 0.05, 0.1)[0], softmin_at(g, 0.05, 0.1)[1].tolist())
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # warned once: the reference answers quietly from now on
        assert fold.softmin(g, 0.05, 0.1)[0] == s
        grad, _ = fold.gradient(w, np.array([0, 2]), np.eye(2), None)
    assert np.array_equal(grad, w[[0, 2]])
    raising = CompiledFold(lambda g, h, gmin, w: softmin_at(g, h, gmin)[0], raising_rows)
    with pytest.warns(PerformanceWarning, match="raised RuntimeError: boom"):
        grad, _ = raising.gradient(w, np.array([0, 2]), np.eye(2), None)
    assert np.array_equal(grad, w[[0, 2]])


@needs_compiled
def test_field_evaluations_agree_on_either_fold():
    robot = load_robot("panda")
    scene = Scene([Sphere("s", 0.08, pose=[0.45, 0.2, 0.5]), Box("b", (0.2, 0.2, 0.2), pose=[0.4, -0.35, 0.3])])
    fields = [DistanceField(robot, scene, self_collision=True, compiled_fold=c) for c in (True, False)]
    assert fields[0].fold.compiled and not fields[1].fold.compiled
    rng = np.random.default_rng(3)
    for _ in range(10):
        q = robot.integrate(robot.q0, rng.uniform(-0.4, 0.4, robot.nv))
        for full in (True, False):
            a, b = (f.evaluate(q, full_jacobian=full) for f in fields)
            assert abs(a.D - b.D) <= 1e-12
            assert np.allclose(a.gradient, b.gradient, rtol=1e-12, atol=1e-12)
            assert np.allclose(a.weights, b.weights, rtol=1e-12, atol=1e-300)
            assert np.array_equal(a.row_index, b.row_index) and a.dD_dt == pytest.approx(b.dD_dt, abs=1e-12)
    assert fields[0].fold.swapped is None


def test_compiled_true_without_the_compiled_fold_raises():
    if isinstance(choose_fold(), CompiledFold):
        pytest.skip("the compiled fold is available here")
    with pytest.raises(RuntimeError, match="compiled fold is not available"):
        choose_fold(compiled=True)
