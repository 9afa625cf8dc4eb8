"""ccbf_manip.control.info: Status is a str (today's values), FilterInfo a frozen record."""

from __future__ import annotations

import dataclasses
import json
import pickle

import numpy as np
import pytest

from ccbf_manip import FilterInfo, Status


def test_status_is_the_old_string():
    old = ["ok", "tangent_degenerate", "degenerate_gradient", "fallback"]
    assert [s.value for s in Status][: len(old)] == old
    assert [s.value for s in Status][len(old) :] == [
        "overwhelmed",
        "circulation_dropped",
        "in_collision",
        "constant_overlap",
    ]  # the moving-obstacle and contact statuses
    for s in Status:
        assert s == s.value and isinstance(s, str)
        assert str(s) == s.value and f"{s}" == s.value and f"{s:>10}" == f"{s.value:>10}"
        assert Status(s.value) is s
    assert json.dumps({Status.OK: Status.FALLBACK}) == '{"ok": "fallback"}'
    assert {Status.OK: 1}["ok"] == 1  # same hash as the string


def test_filter_info_frozen_and_ok():
    z = np.zeros(2)
    info = FilterInfo(Status.OK, 0.1, z, z, -0.05, 0.4)
    assert info.ok and info.active == {} and dict(info.policy) == {} and info.lambda_box is None
    assert FilterInfo(Status.TANGENT_DEGENERATE, 0.1, z, z, 0.0, 0.0).ok
    assert not FilterInfo(Status.FALLBACK, 0.1, z, z, 0.0, 0.0).ok
    assert not FilterInfo(Status.DEGENERATE_GRADIENT, 0.1, z, z, 0.0, 0.0).ok
    with pytest.raises(dataclasses.FrozenInstanceError):
        info.message = "changed"  # type: ignore[misc]
    back = pickle.loads(pickle.dumps(info))
    assert back.status is Status.OK and back.D == info.D
