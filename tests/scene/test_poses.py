"""Tests for :mod:`ccbf_manip.scene.poses`."""

from __future__ import annotations

import math
import re

import numpy as np
import pinocchio as pin
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scene_helpers import rot_z

from ccbf_manip.scene import as_se3


def test_as_se3_accepts_all_forms():
    R = rot_z(0.3)
    p = np.array([1.0, 2.0, 3.0])
    ref = pin.SE3(R, p)
    M = np.eye(4)
    M[:3, :3], M[:3, 3] = R, p
    q = pin.Quaternion(R).coeffs()  # xyzw
    forms = [
        ref,
        M,
        M.tolist(),
        {"position": p, "rpy": [0.0, 0.0, 0.3]},
        {"position": p.tolist(), "quaternion": q.tolist()},
        {"position": p, "rotation": R},
        (p, R),
        (p, q),
        (p.tolist(), [0.0, 0.0, 0.3]),
    ]
    for form in forms:
        out = as_se3(form)
        assert isinstance(out, pin.SE3)
        assert out.isApprox(ref, 1e-12), form
    pos_only = as_se3([1.0, 2.0, 3.0])
    np.testing.assert_array_equal(pos_only.rotation, np.eye(3))
    np.testing.assert_array_equal(pos_only.translation, p)
    # never aliases the input
    out = as_se3(ref)
    out.translation = np.zeros(3)
    np.testing.assert_array_equal(ref.translation, p)


@settings(max_examples=30, deadline=None)
@given(
    rpy=st.tuples(*[st.floats(-3.0, 3.0)] * 3),
    pos=st.tuples(*[st.floats(-10.0, 10.0)] * 3),
)
def test_as_se3_forms_agree(rpy, pos):
    a = as_se3({"position": pos, "rpy": rpy})
    b = as_se3(a.homogeneous)
    c = as_se3((pos, pin.Quaternion(a.rotation).coeffs()))
    assert a.isApprox(b, 1e-12) and a.isApprox(c, 1e-9)


def test_as_se3_rejects_bad_poses():
    R = np.eye(3)
    R[0, 1] = 0.2
    with pytest.raises(ValueError, match=re.escape("rotation is not orthonormal (max |RᵀR−I| = 0.2)")):
        as_se3((np.zeros(3), R))
    with pytest.raises(ValueError, match="determinant"):
        as_se3((np.zeros(3), np.diag([1.0, 1.0, -1.0])))
    with pytest.raises(ValueError, match="pose contains non-finite values"):
        as_se3([0.0, math.nan, 0.0])
    M = np.eye(4)
    M[0, 3] = math.inf
    with pytest.raises(ValueError, match="non-finite"):
        as_se3(M)
    M = np.eye(4)
    M[3, 0] = 1.0
    with pytest.raises(ValueError, match="last row"):
        as_se3(M)
    with pytest.raises(ValueError, match="unit norm"):
        as_se3({"quaternion": [0.0, 0.0, 0.0, 2.0]})
    with pytest.raises(ValueError, match="unknown key"):
        as_se3({"position": [0, 0, 0], "rot": [0, 0, 0]})
    with pytest.raises(ValueError, match="shape"):
        as_se3(np.zeros(5))
