"""ccbf_manip.control.policies: the CirculationPolicy protocol and FixedOmega."""

from __future__ import annotations

import numpy as np
import pytest

from ccbf_manip import CirculationPolicy, FixedOmega, default_omega


def test_fixed_omega():
    W = default_omega(4)
    p = FixedOmega(W)
    assert isinstance(p, CirculationPolicy)
    np.testing.assert_array_equal(p.omega(np.zeros(4), None, np.zeros(4), beta=0.1), W)  # type: ignore[arg-type]
    assert dict(p.state) == {} and repr(p) == "FixedOmega(n=4)"
    p.reset()
    with pytest.raises(ValueError):
        p.matrix[0, 1] = 3.0  # read-only: the controller's Ω cannot be changed behind its back
    W2 = W.copy()
    q = FixedOmega(W2)
    W2[0, 1] = 5.0  # the policy holds a copy
    np.testing.assert_array_equal(q.matrix, W)


def test_fixed_omega_validates():
    with pytest.raises(ValueError, match="skew"):
        FixedOmega(np.eye(2))
    with pytest.raises(ValueError, match=r"expected \(3, 3\)"):
        FixedOmega(default_omega(2), n=3)
    with pytest.raises(TypeError):
        FixedOmega(default_omega(2), 2)  # type: ignore[misc]  # n is keyword-only


def test_protocol_is_structural():
    class NoState:
        def reset(self):
            pass

        def omega(self, q, evaluation, u_nominal, *, beta):
            return np.zeros((2, 2))

    assert not isinstance(NoState(), CirculationPolicy)
    assert not isinstance(np.zeros((2, 2)), CirculationPolicy)


def test_policy_state_is_read_only_and_picklable():
    import pickle

    from ccbf_manip.control import PolicyState

    s = PolicyState({"sign": -1}, switches=2)
    assert dict(s) == {"sign": -1, "switches": 2} and len(s) == 2 and s["sign"] == -1
    with pytest.raises(TypeError):
        s["sign"] = 1  # type: ignore[index]
    with pytest.raises(AttributeError):
        s._data = {}  # type: ignore[misc]
    assert pickle.loads(pickle.dumps(s)) == s
