"""The filter's per-step arithmetic (ccbf_manip.control.arith): compiled twin against the NumPy reference."""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest

from ccbf_manip.control.arith import CompiledArith, NumpyArith, choose_arith
from ccbf_manip.exceptions import PerformanceWarning
from ccbf_manip.omega import default_omega

needs_compiled = pytest.mark.skipif(
    not isinstance(choose_arith(), CompiledArith), reason="ccbf_manip_native without the compiled arithmetic"
)


@pytest.mark.parametrize("n", [2, 6, 7])
def test_reference_rows(n):
    rng = np.random.default_rng(n)
    grad = rng.normal(size=n)
    gnorm = math.hypot(*grad.tolist())
    N, T, T_hat, tnorm = NumpyArith().unit_rows(grad, gnorm, default_omega(n))
    assert np.linalg.norm(N) == pytest.approx(1.0, abs=1e-15)
    assert abs(float(N @ T)) < 1e-14  # Ω skew-symmetric: T ⟂ N
    assert np.allclose(T_hat * tnorm, T, rtol=1e-15, atol=1e-15)


@needs_compiled
@pytest.mark.parametrize("n", [2, 7, 9])
def test_compiled_matches_reference(n):
    rng = np.random.default_rng(10 + n)
    arith = choose_arith()
    for _ in range(3):
        grad = rng.normal(size=n)
        omega = default_omega(n) if n % 2 == 0 else rng.normal(size=(n, n))
        gnorm = math.hypot(*grad.tolist())
        got, ref = arith.unit_rows(grad, gnorm, omega), NumpyArith().unit_rows(grad, gnorm, omega)
        for a, b in zip(got[:3], ref[:3], strict=True):
            assert np.allclose(a, b, rtol=1e-13, atol=1e-15)
        assert got[3] == pytest.approx(ref[3], rel=1e-14)
        C, x, lower = rng.normal(size=(6, n)), rng.normal(size=n), rng.normal(size=6)
        assert np.allclose(arith.slack(C, x, lower), NumpyArith().slack(C, x, lower), rtol=1e-13, atol=1e-14)
    assert arith.swapped is None and not arith.unchecked


def test_a_wrong_compiled_result_hands_over_to_the_reference():
    def wrong_rows(grad, gnorm, omega, N, T, T_hat):
        N[:] = T[:] = T_hat[:] = 0.0
        return 1.0

    def raising_slack(C, x, lower):
        raise RuntimeError("boom")

    grad, omega = np.array([3.0, 4.0]), default_omega(2)
    arith = CompiledArith(wrong_rows, raising_slack)
    with pytest.warns(PerformanceWarning, match="other results than its NumPy reference"):
        N, *_ = arith.unit_rows(grad, 5.0, omega)
    assert np.array_equal(N, grad / 5.0)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # warned once: the reference answers quietly from now on
        assert arith.slack(np.eye(2), np.ones(2), np.zeros(2)) == [1.0, 1.0]
    raising = CompiledArith(wrong_rows, raising_slack)
    with pytest.warns(PerformanceWarning, match="raised RuntimeError: boom"):
        assert raising.slack(np.eye(2), np.ones(2), np.zeros(2)) == [1.0, 1.0]
