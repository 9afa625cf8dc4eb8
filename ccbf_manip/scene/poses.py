r"""Poses: parsing and validation of obstacle placements (world <- obstacle frame).

:func:`as_se3` accepts a :class:`pinocchio.SE3`, a 4x4 homogeneous matrix, a
3-vector (position, identity rotation), a mapping with ``position`` and at most
one of ``rpy`` (radians, ``R = Rz(yaw) Ry(pitch) Rx(roll)``, pinocchio's
``rpyToMatrix``), ``quaternion`` (``x, y, z, w``) or ``rotation`` (3x3), or a
2-tuple ``(position, rotation)`` where ``rotation`` is a 3x3 matrix, a
quaternion (4 values, ``xyzw``) or rpy (3 values). Values must be finite;
rotation matrices must be orthonormal with determinant +1 to ``1e-6`` (they are
then re-projected onto SO(3)); quaternions must have a norm within ``1e-3`` of 1
(they are then normalised).
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import coal
import numpy as np
import pinocchio as pin

__all__ = [
    "QUATERNION_TOL",
    "ROTATION_TOL",
    "as_se3",
    "as_twist",
    "linear_angular_twist",
    "pose_to_dict",
    "se3_to_transform",
]

#: Tolerance on ``max |R^T R - I|`` and ``|det R - 1|`` for rotation matrices.
ROTATION_TOL = 1e-6
#: Tolerance on ``| ||q|| - 1 |`` for quaternions (they are then normalised).
QUATERNION_TOL = 1e-3


def _finite_array(value: Any, what: str, shape: tuple[int, ...]) -> np.ndarray:
    try:
        arr = np.array(value, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"{what} must be numeric with shape {shape}, got {value!r}") from None
    if arr.shape != shape:
        raise ValueError(f"{what} must have shape {shape}, got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{what} contains non-finite values")
    return arr


def _checked_rotation(R: np.ndarray, what: str, tol: float) -> np.ndarray:
    """Validate a finite 3x3 matrix as a rotation; return it projected on SO(3)."""
    err = float(np.max(np.abs(R.T @ R - np.eye(3))))
    if err > tol:
        raise ValueError(f"{what}: rotation is not orthonormal (max |RᵀR−I| = {err:.3g})")
    det = float(np.linalg.det(R))
    if abs(det - 1.0) > tol:
        raise ValueError(
            f"{what}: rotation has determinant {det:.3g} (a reflection, not a proper rotation; det must be +1)"
        )
    if err > 1e-12:
        u, _, vt = np.linalg.svd(R)
        R = u @ vt
    return R


def _rotation_from(value: Any, what: str, tol: float, *, kind: str | None = None) -> np.ndarray:
    """3x3 matrix, quaternion (xyzw) or rpy -> validated rotation matrix.

    ``kind`` forces the interpretation ("rpy", "quaternion", "rotation");
    otherwise it is inferred from the shape.
    """
    try:
        arr = np.array(value, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"{what}: rotation must be numeric, got {value!r}") from None
    if kind is None:
        kind = {(3, 3): "rotation", (4,): "quaternion", (3,): "rpy"}.get(arr.shape)
        if kind is None:
            raise ValueError(
                f"{what}: rotation must be a 3x3 matrix, a quaternion (x, y, z, w) "
                f"or rpy (3 values), got shape {arr.shape}"
            )
    shape = {"rotation": (3, 3), "quaternion": (4,), "rpy": (3,)}[kind]
    arr = _finite_array(arr, f"{what}: {kind}", shape)
    if kind == "rpy":
        return np.asarray(pin.rpy.rpyToMatrix(arr[0], arr[1], arr[2]), dtype=float)
    if kind == "quaternion":
        norm = float(np.linalg.norm(arr))
        if abs(norm - 1.0) > QUATERNION_TOL:
            raise ValueError(f"{what}: quaternion (x, y, z, w) must have unit norm, got norm {norm:.6g}")
        x, y, z, w = arr / norm
        return np.asarray(pin.Quaternion(w, x, y, z).toRotationMatrix(), dtype=float)
    return _checked_rotation(arr, what, tol)


def as_se3(pose: Any, *, what: str = "pose", tol: float = ROTATION_TOL) -> pin.SE3:
    """Convert a pose description to a validated :class:`pinocchio.SE3`.

    Args:
        pose:
            One of

            * :class:`pinocchio.SE3` (copied);
            * 4x4 homogeneous matrix (last row must be ``[0, 0, 0, 1]``);
            * 3-vector: position, identity rotation;
            * mapping with ``position`` (default origin) and at most one of
              ``rpy`` (radians), ``quaternion`` (``x, y, z, w``) or ``rotation``
              (3x3);
            * 2-tuple/list ``(position, rotation)`` with ``rotation`` a 3x3
              matrix, a quaternion (4 values, xyzw) or rpy (3 values).
        what:
            Description used as prefix in error messages, e.g.
            ``"obstacle 'wall' pose"``.
        tol:
            Tolerance for the orthonormality / determinant check.

    Returns:
        pinocchio.SE3:
            A new object (never aliases the input).

    Raises:
        ValueError:
            Non-finite values, wrong shapes, non-orthonormal or improper
            rotations, non-unit quaternions, unknown mapping keys.
    """
    if isinstance(pose, pin.SE3):
        R = np.array(pose.rotation, dtype=float)
        p = np.array(pose.translation, dtype=float)
        if not (np.all(np.isfinite(R)) and np.all(np.isfinite(p))):
            raise ValueError(f"{what} contains non-finite values")
        return pin.SE3(_checked_rotation(R, what, tol), p)

    if isinstance(pose, Mapping):
        allowed = ("position", "rpy", "quaternion", "rotation")
        unknown = sorted(str(k) for k in pose if k not in allowed)
        if unknown:
            raise ValueError(f"{what}: unknown key(s) {unknown}; allowed: {list(allowed)}")
        rot_keys = [k for k in allowed[1:] if k in pose]
        if len(rot_keys) > 1:
            raise ValueError(f"{what}: give at most one of {rot_keys}")
        p = _finite_array(pose.get("position", (0.0, 0.0, 0.0)), f"{what}: position", (3,))
        R = np.eye(3)
        if rot_keys:
            R = _rotation_from(pose[rot_keys[0]], what, tol, kind=rot_keys[0])
        return pin.SE3(R, p)

    if isinstance(pose, (tuple, list)) and len(pose) == 2 and not np.isscalar(pose[0]) and np.ndim(pose[0]) == 1:
        p = _finite_array(pose[0], f"{what}: position", (3,))
        R = _rotation_from(pose[1], what, tol)
        return pin.SE3(R, p)

    try:
        arr = np.array(pose, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(
            f"{what} must be a pinocchio.SE3, a 4x4 matrix, a 3-vector, a mapping "
            f"or a (position, rotation) pair, got {pose!r}"
        ) from None
    if arr.shape == (3,):
        if not np.all(np.isfinite(arr)):
            raise ValueError(f"{what} contains non-finite values")
        return pin.SE3(np.eye(3), arr)
    if arr.shape == (4, 4):
        if not np.all(np.isfinite(arr)):
            raise ValueError(f"{what} contains non-finite values")
        if np.max(np.abs(arr[3] - (0.0, 0.0, 0.0, 1.0))) > tol:
            raise ValueError(f"{what}: last row of a homogeneous matrix must be [0, 0, 0, 1], got {arr[3].tolist()}")
        return pin.SE3(_checked_rotation(arr[:3, :3], what, tol), arr[:3, 3].copy())
    raise ValueError(
        f"{what} must be a pinocchio.SE3, a 4x4 matrix, a 3-vector, a mapping or a "
        f"(position, rotation) pair, got an array of shape {arr.shape}"
    )


def as_twist(value: Any, *, what: str = "velocity") -> np.ndarray:
    """A world-frame twist ``[v; ω]`` (6,) from 3 linear components (ω = 0) or 6 numbers.

    ``v`` (m/s) is the velocity of the point of the obstacle at its frame origin, ``ω`` (rad/s)
    its angular velocity, both in world coordinates, so a point ``p`` of the obstacle moves at
    ``v + ω × (p − c)`` with ``c`` the frame origin. ``None`` gives zeros. Returns a new,
    read-only array.

    Raises:
        ValueError:
            Non-numeric or non-finite values, or a size other than 3 or 6 (the message starts with ``what``).
    """
    if value is None:
        out = np.zeros(6)
    else:
        try:
            arr = np.array(value, dtype=float)
        except (TypeError, ValueError):
            raise ValueError(f"{what} must be 3 linear components or a 6-vector twist [v; ω], got {value!r}") from None
        if arr.shape not in ((3,), (6,)):
            raise ValueError(f"{what} must be 3 linear components or a 6-vector twist [v; ω], got shape {arr.shape}")
        if not np.all(np.isfinite(arr)):
            raise ValueError(f"{what} contains non-finite values")
        out = np.concatenate([arr, np.zeros(3)]) if arr.shape == (3,) else arr
    out.flags.writeable = False
    return out


def linear_angular_twist(linear: Any, angular: Any, *, what: str = "velocity") -> np.ndarray:
    """``[linear; angular]`` (6,), each part 3 finite numbers (errors name ``what: linear`` / ``angular``)."""
    v = _finite_array(linear, f"{what}: linear", (3,))
    w = _finite_array(angular, f"{what}: angular", (3,))
    return as_twist(np.concatenate([v, w]), what=what)


def se3_to_transform(pose: pin.SE3) -> coal.Transform3s:
    """Convert a :class:`pinocchio.SE3` to a :class:`coal.Transform3s`."""
    return coal.Transform3s(np.array(pose.rotation), np.array(pose.translation))


def pose_to_dict(pose: pin.SE3) -> dict[str, list[float]]:
    """``{"position": [x, y, z]}`` plus ``"rpy"`` (radians) unless the rotation is exactly the identity.

    The inverse of :func:`as_se3` on mappings (up to the rpy round trip, ~1e-15).
    """
    out = {"position": [float(v) for v in pose.translation]}
    R = np.asarray(pose.rotation)
    if not np.array_equal(R, np.eye(3)):
        out["rpy"] = [float(v) for v in pin.rpy.matrixToRpy(R)]
    return out
