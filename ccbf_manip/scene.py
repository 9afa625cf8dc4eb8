r"""Obstacle scenes: primitive and convex-mesh obstacles placed in the world.

An obstacle is a small dataclass holding a *name*, a *pose* (a
:class:`pinocchio.SE3`, world <- obstacle frame), an optional RGBA *color*
and its shape parameters. :meth:`Obstacle.geometry` builds a **new**
:class:`coal.CollisionGeometry` expressed in the obstacle's local frame; the
placement is kept separately (:attr:`Obstacle.pose`, or
:meth:`Obstacle.transform` for a :class:`coal.Transform3s`) so moving an
obstacle never requires rebuilding its geometry.

Shapes (local-frame conventions are coal's):

* :class:`Sphere` -- centred at the origin.
* :class:`Box` -- centred, full side lengths ``size = (lx, ly, lz)``. With
  ``rounding = r > 0`` the box is a *swept-sphere* (rounded) box: coal's
  ``setSweptSphereRadius(r)`` inflates a shape outward by ``r`` in every
  distance/collision query (checked: distance, nearest points and the local
  AABB all include the inflation). To keep the **outer extent equal to
  ``size``**, the inner coal box is shrunk to ``size - 2 r``; faces stay
  flat at the same place as the sharp box, edges and corners become
  cylinders/spheres of radius ``r``. The rounded surface is :math:`C^1`, so
  the distance gradient (the surface normal of the closest point) varies
  continuously even at zero clearance. Requires ``r < min(size) / 2``.
* :class:`Cylinder` -- axis = local ``z``, centred, ``length`` is the full
  height (coal ``Cylinder(radius, length)``).
* :class:`Capsule` -- axis = local ``z``, centred; ``length`` is the length of
  the *cylindrical part* (coal convention), so the total extent along ``z`` is
  ``length + 2 radius``.
* :class:`ConvexMesh` -- convex hull of the vertices of a mesh file (loaded
  with trimesh, multiplied component-wise by ``scale`` in the mesh frame) or of
  an explicit point set (:meth:`ConvexMesh.from_points`), as a
  :class:`coal.Convex`. Non-convex meshes are replaced by their hull.

Poses
-----
:func:`as_se3` accepts a :class:`pinocchio.SE3`, a 4x4 homogeneous matrix, a
3-vector (position, identity rotation), a mapping with ``position`` and at most
one of ``rpy`` (radians, ``R = Rz(yaw) Ry(pitch) Rx(roll)``, pinocchio's
``rpyToMatrix``), ``quaternion`` (``x, y, z, w``) or ``rotation`` (3x3), or a
2-tuple ``(position, rotation)`` where ``rotation`` is a 3x3 matrix, a
quaternion (4 values, ``xyzw``) or rpy (3 values). Values must be finite;
rotation matrices must be orthonormal with determinant +1 to ``1e-6`` (they are
then re-projected onto SO(3)); quaternions must have a norm within ``1e-3`` of 1
(they are then normalised).

Scene and version counters
--------------------------
:class:`Scene` is an ordered name -> obstacle container with three counters
that let consumers (distance evaluators, visualisers, ...) keep cached coal
objects in sync cheaply:

* ``scene.version`` -- incremented by **every** change (``add``, ``remove``,
  ``set_pose``).
* ``scene.structure_version`` -- incremented by ``add`` / ``remove`` only.
  When it differs from the value a consumer built with, the consumer must
  rebuild (the set of geometries changed).
* ``scene.pose_version[name]`` -- the value of ``scene.version`` right after
  the last pose change of ``name`` (or its insertion).
  :meth:`Scene.changed_since` returns the names with
  ``pose_version[name] > v``.

Typical consumer loop::

    if scene.structure_version != self._structure_version:
        self._rebuild(scene)               # new geometries for all obstacles
    elif scene.version != self._version:
        for name in scene.changed_since(self._version):
            self._placement[name] = scene[name].transform()
    self._structure_version = scene.structure_version
    self._version = scene.version

Always move obstacles through :meth:`Scene.set_pose`; assigning
``obstacle.pose`` directly bypasses the counters.

TOML scene files
----------------
:meth:`Scene.from_file` reads the ``[[obstacle]]`` array of tables; all other
top-level keys/tables (``[robot]``, ``[controller]``, ``[start]``,
``[goal]``, ...) belong to other modules and are ignored::

    [[obstacle]]
    type = "sphere"        # sphere | box | cylinder | capsule | mesh
    name = "ball"
    radius = 0.1
    position = [0.5, 0.0, 0.4]      # optional, default [0, 0, 0]
    rpy = [0.0, 0.0, 0.0]           # optional (or quaternion = [x, y, z, w])
    color = [1.0, 0.0, 0.0, 0.8]    # optional, RGB or RGBA in [0, 1]

Type-specific keys: box ``size = [lx, ly, lz]``, optional ``rounding``;
cylinder / capsule ``radius``, ``length``; mesh ``path`` (relative to the TOML
file's directory) **or** ``points = [[x, y, z], ...]``, optional ``scale``
(number or 3 numbers).

Errors (unknown key inside an obstacle entry, wrong value type, missing
required key, invalid value, duplicate name, TOML syntax error) raise
:class:`SceneFormatError` (a :class:`ValueError`) whose message starts with
``"<file>, line <n>: "`` and names the obstacle and the key. ``tomllib`` gives
no line numbers for parsed values, so they are recovered by a light scan of
the source text (:class:`_TomlLocator`): the scanner tracks strings
(basic/literal, single and multi-line), comments and bracket depth so that only
lines starting a top-level statement are considered; each ``[[obstacle]]``
header opens block *k* (the k-th entry of the parsed array), ``[obstacle.*]``
sub-tables continue it, any other table header closes it. A key's line is the
first ``key = ...`` (or ``key.sub = ...``) statement inside the block; if the
key is absent the header line is reported. If the obstacles are written in a
form the scanner does not map one-to-one (e.g. an inline
``obstacle = [{...}, ...]`` array) the line of the ``obstacle`` key is used.
"""

from __future__ import annotations

import math
import re
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, ClassVar

import coal
import numpy as np
import pinocchio as pin

from .exceptions import ObstacleError, SceneFormatError

try:  # Python >= 3.11
    import tomllib
except ModuleNotFoundError:  # pragma: no cover - Python 3.10
    import tomli as tomllib  # type: ignore[no-redef]

__all__ = [
    "ROTATION_TOL",
    "QUATERNION_TOL",
    "as_se3",
    "se3_to_transform",
    "ObstacleError",
    "SceneFormatError",
    "Obstacle",
    "Sphere",
    "Box",
    "Cylinder",
    "Capsule",
    "ConvexMesh",
    "OBSTACLE_TYPES",
    "Scene",
]

#: Tolerance on ``max |R^T R - I|`` and ``|det R - 1|`` for rotation matrices.
ROTATION_TOL = 1e-6
#: Tolerance on ``| ||q|| - 1 |`` for quaternions (they are then normalised).
QUATERNION_TOL = 1e-3

Color = tuple[float, float, float, float]


# --------------------------------------------------------------------------
# Poses
# --------------------------------------------------------------------------


def _finite_array(value: Any, what: str, shape: tuple[int, ...]) -> np.ndarray:
    try:
        arr = np.array(value, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(
            f"{what} must be numeric with shape {shape}, got {value!r}"
        ) from None
    if arr.shape != shape:
        raise ValueError(f"{what} must have shape {shape}, got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{what} contains non-finite values")
    return arr


def _checked_rotation(R: np.ndarray, what: str, tol: float) -> np.ndarray:
    """Validate a finite 3x3 matrix as a rotation; return it projected on SO(3)."""
    err = float(np.max(np.abs(R.T @ R - np.eye(3))))
    if err > tol:
        raise ValueError(
            f"{what}: rotation is not orthonormal (max |RᵀR−I| = {err:.3g})"
        )
    det = float(np.linalg.det(R))
    if abs(det - 1.0) > tol:
        raise ValueError(
            f"{what}: rotation has determinant {det:.3g} (a reflection, "
            "not a proper rotation; det must be +1)"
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
            raise ValueError(
                f"{what}: quaternion (x, y, z, w) must have unit norm, got norm {norm:.6g}"
            )
        x, y, z, w = arr / norm
        return np.asarray(pin.Quaternion(w, x, y, z).toRotationMatrix(), dtype=float)
    return _checked_rotation(arr, what, tol)


def as_se3(pose: Any, *, what: str = "pose", tol: float = ROTATION_TOL) -> pin.SE3:
    """Convert a pose description to a validated :class:`pinocchio.SE3`.

    Parameters
    ----------
    pose
        One of

        * :class:`pinocchio.SE3` (copied);
        * 4x4 homogeneous matrix (last row must be ``[0, 0, 0, 1]``);
        * 3-vector: position, identity rotation;
        * mapping with ``position`` (default origin) and at most one of
          ``rpy`` (radians), ``quaternion`` (``x, y, z, w``) or ``rotation``
          (3x3);
        * 2-tuple/list ``(position, rotation)`` with ``rotation`` a 3x3
          matrix, a quaternion (4 values, xyzw) or rpy (3 values).
    what
        Description used as prefix in error messages, e.g.
        ``"obstacle 'wall' pose"``.
    tol
        Tolerance for the orthonormality / determinant check.

    Returns
    -------
    pinocchio.SE3
        A new object (never aliases the input).

    Raises
    ------
    ValueError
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
            raise ValueError(
                f"{what}: unknown key(s) {unknown}; allowed: {list(allowed)}"
            )
        rot_keys = [k for k in allowed[1:] if k in pose]
        if len(rot_keys) > 1:
            raise ValueError(f"{what}: give at most one of {rot_keys}")
        p = _finite_array(pose.get("position", (0.0, 0.0, 0.0)), f"{what}: position", (3,))
        R = np.eye(3)
        if rot_keys:
            R = _rotation_from(pose[rot_keys[0]], what, tol, kind=rot_keys[0])
        return pin.SE3(R, p)

    if (
        isinstance(pose, (tuple, list))
        and len(pose) == 2
        and not np.isscalar(pose[0])
        and np.ndim(pose[0]) == 1
    ):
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
            raise ValueError(
                f"{what}: last row of a homogeneous matrix must be [0, 0, 0, 1], "
                f"got {arr[3].tolist()}"
            )
        return pin.SE3(_checked_rotation(arr[:3, :3], what, tol), arr[:3, 3].copy())
    raise ValueError(
        f"{what} must be a pinocchio.SE3, a 4x4 matrix, a 3-vector, a mapping or a "
        f"(position, rotation) pair, got an array of shape {arr.shape}"
    )


def se3_to_transform(pose: pin.SE3) -> coal.Transform3s:
    """Convert a :class:`pinocchio.SE3` to a :class:`coal.Transform3s`."""
    return coal.Transform3s(np.array(pose.rotation), np.array(pose.translation))


def _pose_to_dict(pose: pin.SE3) -> dict[str, list[float]]:
    out = {"position": [float(v) for v in pose.translation]}
    R = np.asarray(pose.rotation)
    if not np.array_equal(R, np.eye(3)):
        out["rpy"] = [float(v) for v in pin.rpy.matrixToRpy(R)]
    return out


# --------------------------------------------------------------------------
# Obstacles
# --------------------------------------------------------------------------


def _is_number(value: Any) -> bool:
    return isinstance(value, (int, float, np.integer, np.floating)) and not isinstance(
        value, (bool, np.bool_)
    )


@dataclass(eq=False)
class Obstacle:
    """Base class of all obstacles.

    Parameters
    ----------
    name
        Unique (within a :class:`Scene`) non-empty name.
    pose
        Placement world <- obstacle frame; anything :func:`as_se3` accepts.
        Stored as a :class:`pinocchio.SE3`.
    color
        Optional RGBA (or RGB, alpha = 1) color with components in ``[0, 1]``.
    """

    kind: ClassVar[str] = ""

    name: str
    pose: pin.SE3 = field(default_factory=pin.SE3.Identity, kw_only=True)
    color: Color | None = field(default=None, kw_only=True)

    # -- validation helpers ---------------------------------------------------
    def _label(self) -> str:
        return f"{type(self).__name__} '{self.name}'"

    def _fail(self, field_name: str, message: str) -> ObstacleError:
        return ObstacleError(f"{self._label()}: {message}", obstacle=self.name, field=field_name)

    def _positive(self, field_name: str, value: Any, *, allow_zero: bool = False) -> float:
        if not _is_number(value):
            raise self._fail(field_name, f"{field_name} must be a number, got {value!r}")
        v = float(value)
        if not math.isfinite(v):
            raise self._fail(field_name, f"{field_name} must be finite, got {value!r}")
        if v < 0.0 or (v == 0.0 and not allow_zero):
            op = ">= 0" if allow_zero else "> 0"
            raise self._fail(field_name, f"{field_name} must be {op}, got {value!r}")
        return v

    def _positive_vector(self, field_name: str, value: Any) -> tuple[float, float, float]:
        if isinstance(value, (str, bytes)) or np.ndim(value) != 1 or len(value) != 3:
            raise self._fail(field_name, f"{field_name} must have 3 entries, got {value!r}")
        if not all(_is_number(v) and math.isfinite(float(v)) and float(v) > 0.0 for v in value):
            raise self._fail(
                field_name, f"{field_name} entries must be finite and > 0, got {tuple(value)!r}"
            )
        return tuple(float(v) for v in value)  # type: ignore[return-value]

    def __post_init__(self) -> None:
        if not isinstance(self.name, str) or not self.name.strip():
            raise ObstacleError(
                f"{type(self).__name__}: name must be a non-empty str, got {self.name!r}",
                obstacle=None,
                field="name",
            )
        try:
            self.pose = as_se3(self.pose, what=f"obstacle '{self.name}' pose")
        except ValueError as exc:
            raise ObstacleError(str(exc), obstacle=self.name, field="pose") from None
        if self.color is not None:
            c = self.color
            if (
                isinstance(c, (str, bytes))
                or np.ndim(c) != 1
                or len(c) not in (3, 4)
                or not all(_is_number(v) and 0.0 <= float(v) <= 1.0 for v in c)
            ):
                raise self._fail(
                    "color", f"color must be 3 or 4 numbers in [0, 1], got {c!r}"
                )
            vals = [float(v) for v in c]
            self.color = (vals[0], vals[1], vals[2], vals[3] if len(vals) == 4 else 1.0)
        self._validate()

    def _validate(self) -> None:  # overridden by subclasses
        pass

    # -- public API -------------------------------------------------------------
    def geometry(self) -> coal.CollisionGeometry:
        """Build a new coal geometry of the shape in its local frame."""
        raise NotImplementedError

    def transform(self) -> coal.Transform3s:
        """The current placement as a :class:`coal.Transform3s`."""
        return se3_to_transform(self.pose)

    def _shape_dict(self) -> dict[str, Any]:
        return {}

    def to_dict(self) -> dict[str, Any]:
        """Entry in the TOML/dict format understood by :meth:`Scene.from_dict`."""
        out: dict[str, Any] = {"type": self.kind, "name": self.name}
        out.update(self._shape_dict())
        out.update(_pose_to_dict(self.pose))
        if self.color is not None:
            out["color"] = list(self.color)
        return out


@dataclass(eq=False)
class Sphere(Obstacle):
    """Sphere of the given ``radius`` centred at the obstacle frame origin."""

    kind: ClassVar[str] = "sphere"
    radius: float

    def _validate(self) -> None:
        self.radius = self._positive("radius", self.radius)

    def geometry(self) -> coal.Sphere:
        """New :class:`coal.Sphere`."""
        return coal.Sphere(self.radius)

    def _shape_dict(self) -> dict[str, Any]:
        return {"radius": self.radius}


@dataclass(eq=False)
class Box(Obstacle):
    """Axis-aligned (in its frame) box with full side lengths ``size``.

    Parameters
    ----------
    size
        Full side lengths ``(lx, ly, lz)``, all > 0.
    rounding
        Edge/corner radius ``r`` (keyword-only, default 0). The geometry is a
        coal box of size ``size - 2 r`` with swept-sphere radius ``r``, so the
        outer extent stays ``size``. Must satisfy ``0 <= r < min(size) / 2``.
    """

    kind: ClassVar[str] = "box"
    size: tuple[float, float, float]
    rounding: float = field(default=0.0, kw_only=True)

    def _validate(self) -> None:
        self.size = self._positive_vector("size", self.size)
        self.rounding = self._positive("rounding", self.rounding, allow_zero=True)
        limit = min(self.size) / 2.0
        if self.rounding >= limit:
            raise self._fail(
                "rounding",
                f"rounding must be < min(size)/2 = {limit:g}, got {self.rounding!r}",
            )

    def geometry(self) -> coal.Box:
        """New :class:`coal.Box` (with swept-sphere radius if ``rounding > 0``)."""
        r = self.rounding
        lx, ly, lz = (s - 2.0 * r for s in self.size)
        box = coal.Box(lx, ly, lz)
        if r > 0.0:
            box.setSweptSphereRadius(r)
        return box

    def _shape_dict(self) -> dict[str, Any]:
        out: dict[str, Any] = {"size": list(self.size)}
        if self.rounding > 0.0:
            out["rounding"] = self.rounding
        return out


@dataclass(eq=False)
class Cylinder(Obstacle):
    """Cylinder along the local ``z`` axis, centred; ``length`` = full height."""

    kind: ClassVar[str] = "cylinder"
    radius: float
    length: float

    def _validate(self) -> None:
        self.radius = self._positive("radius", self.radius)
        self.length = self._positive("length", self.length)

    def geometry(self) -> coal.Cylinder:
        """New :class:`coal.Cylinder`."""
        return coal.Cylinder(self.radius, self.length)

    def _shape_dict(self) -> dict[str, Any]:
        return {"radius": self.radius, "length": self.length}


@dataclass(eq=False)
class Capsule(Obstacle):
    """Capsule along the local ``z`` axis, centred.

    ``length`` is the length of the cylindrical part (coal convention); the
    total extent along ``z`` is ``length + 2 radius``.
    """

    kind: ClassVar[str] = "capsule"
    radius: float
    length: float

    def _validate(self) -> None:
        self.radius = self._positive("radius", self.radius)
        self.length = self._positive("length", self.length)

    def geometry(self) -> coal.Capsule:
        """New :class:`coal.Capsule`."""
        return coal.Capsule(self.radius, self.length)

    def _shape_dict(self) -> dict[str, Any]:
        return {"radius": self.radius, "length": self.length}


def _hull(points: np.ndarray, fail: Callable[[str, str], ObstacleError], field_name: str
          ) -> tuple[np.ndarray, np.ndarray]:
    """Convex hull (vertices, triangles) of an (N, 3) point set.

    Degenerate (flat) input is rejected *before* reaching qhull: coal's own
    ``Convex.convexHull`` segfaults on coplanar points and trimesh silently
    returns a broken hull.
    """
    import trimesh  # local import: heavy

    if points.ndim != 2 or points.shape[1] != 3:
        raise fail(field_name, f"points must have shape (N, 3), got {points.shape}")
    if not np.all(np.isfinite(points)):
        raise fail(field_name, "points contain non-finite values")
    if points.shape[0] < 4:
        raise fail(field_name, f"a convex hull needs >= 4 points, got {points.shape[0]}")
    centred = points - points.mean(axis=0)
    sv = np.linalg.svd(centred, compute_uv=False)
    if sv[0] == 0.0 or sv[-1] <= 1e-9 * sv[0]:
        raise fail(
            field_name,
            "points are degenerate (all coplanar or collinear); the convex hull "
            "has no volume",
        )
    try:
        hull = trimesh.convex.convex_hull(points)
    except Exception as exc:  # qhull errors
        raise fail(field_name, f"convex hull computation failed: {exc}") from None
    vertices = np.ascontiguousarray(hull.vertices, dtype=float)
    faces = np.ascontiguousarray(hull.faces, dtype=np.int64)
    if len(faces) < 4:
        raise fail(field_name, "convex hull is degenerate")
    return vertices, faces


@dataclass(eq=False)
class ConvexMesh(Obstacle):
    """Convex hull of a mesh file's vertices or of a point set.

    Parameters
    ----------
    path
        Mesh file readable by trimesh (``.stl``, ``.obj``, ``.ply``, ...).
        Exactly one of ``path`` and ``points`` must be given.
    points
        Keyword-only ``(N, 3)`` vertex array in the obstacle frame
        (see :meth:`from_points`).
    scale
        Keyword-only component-wise scale applied to the vertices (a number or
        3 numbers > 0).

    Notes
    -----
    The hull is computed once at construction (trimesh/qhull) and stored in
    :attr:`vertices` / :attr:`faces`; :meth:`geometry` builds a new
    :class:`coal.Convex` from them.
    """

    kind: ClassVar[str] = "mesh"
    path: str | Path | None = None
    points: np.ndarray | None = field(default=None, kw_only=True, repr=False)
    scale: tuple[float, float, float] = field(default=(1.0, 1.0, 1.0), kw_only=True)
    vertices: np.ndarray = field(init=False, repr=False)
    faces: np.ndarray = field(init=False, repr=False)

    def _validate(self) -> None:
        if _is_number(self.scale):
            self.scale = (self.scale,) * 3  # type: ignore[assignment]
        self.scale = self._positive_vector("scale", self.scale)
        if (self.path is None) == (self.points is None):
            raise self._fail("path", "give exactly one of path and points")
        if self.path is not None:
            if not isinstance(self.path, (str, Path)):
                raise self._fail("path", f"path must be a str or Path, got {self.path!r}")
            self.path = Path(self.path)
            raw = self._load(self.path)
            field_name = "path"
        else:
            try:
                self.points = np.array(self.points, dtype=float)
            except (TypeError, ValueError):
                raise self._fail("points", f"points must be numeric, got {self.points!r}") from None
            raw = self.points
            field_name = "points"
        scaled = np.asarray(raw, dtype=float) * np.asarray(self.scale)
        self.vertices, self.faces = _hull(scaled, self._fail, field_name)

    def _load(self, path: Path) -> np.ndarray:
        import trimesh  # local import: heavy

        if not path.is_file():
            raise self._fail("path", f"mesh file not found: '{path}'")
        try:
            mesh = trimesh.load(str(path), force="mesh")
            vertices = np.asarray(mesh.vertices, dtype=float)
        except Exception as exc:
            raise self._fail("path", f"cannot load mesh '{path}': {exc}") from None
        if vertices.size == 0:
            raise self._fail("path", f"mesh '{path}' has no vertices")
        return vertices

    @classmethod
    def from_points(
        cls,
        name: str,
        points: Any,
        *,
        pose: Any = None,
        scale: Any = (1.0, 1.0, 1.0),
        color: Any = None,
    ) -> ConvexMesh:
        """Convex hull of ``points`` (``(N, 3)``, obstacle frame)."""
        return cls(
            name,
            points=points,
            pose=pin.SE3.Identity() if pose is None else pose,
            scale=scale,
            color=color,
        )

    def geometry(self) -> coal.Convex:
        """New :class:`coal.Convex` of the hull (triangular faces)."""
        pts = coal.StdVec_Vec3s()
        pts.extend([v for v in self.vertices])
        tris = coal.StdVec_Triangle()
        tris.extend([coal.Triangle(int(a), int(b), int(c)) for a, b, c in self.faces])
        return coal.Convex(pts, tris)

    def _shape_dict(self) -> dict[str, Any]:
        out: dict[str, Any] = {}
        if self.path is not None:
            out["path"] = str(self.path)
        else:
            out["points"] = np.asarray(self.points).tolist()
        if self.scale != (1.0, 1.0, 1.0):
            out["scale"] = list(self.scale)
        return out


#: TOML ``type`` -> obstacle class.
OBSTACLE_TYPES: dict[str, type[Obstacle]] = {
    "sphere": Sphere,
    "box": Box,
    "cylinder": Cylinder,
    "capsule": Capsule,
    "mesh": ConvexMesh,
}


# --------------------------------------------------------------------------
# Dict / TOML parsing
# --------------------------------------------------------------------------


_COMMON_KEYS = ("type", "name", "position", "rpy", "quaternion", "color")
# type -> (required keys, optional keys) besides the common ones
_TYPE_KEYS: dict[str, tuple[tuple[str, ...], tuple[str, ...]]] = {
    "sphere": (("radius",), ()),
    "box": (("size",), ("rounding",)),
    "cylinder": (("radius", "length"), ()),
    "capsule": (("radius", "length"), ()),
    "mesh": ((), ("path", "points", "scale")),
}
# Expected value kinds for type checks: (checker, description)
_NUM = (lambda v: _is_number(v), "a number")


def _is_seq(value: Any) -> bool:
    """TOML array (list); tuples and 1-D/2-D arrays are accepted from dicts."""
    return isinstance(value, (list, tuple)) or (isinstance(value, np.ndarray) and value.ndim >= 1)


def _vec(n: int) -> tuple[Callable[[Any], bool], str]:
    return (
        lambda v: _is_seq(v) and len(v) == n and all(_is_number(x) for x in v),
        f"an array of {n} numbers",
    )


_KEY_TYPES: dict[str, tuple[Callable[[Any], bool], str]] = {
    "type": (lambda v: isinstance(v, str), "a string"),
    "name": (lambda v: isinstance(v, str), "a string"),
    "position": _vec(3),
    "rpy": _vec(3),
    "quaternion": _vec(4),
    "color": (
        lambda v: _is_seq(v) and len(v) in (3, 4) and all(_is_number(x) for x in v),
        "an array of 3 or 4 numbers",
    ),
    "radius": _NUM,
    "length": _NUM,
    "rounding": _NUM,
    "size": _vec(3),
    "path": (lambda v: isinstance(v, (str, Path)), "a string"),
    "scale": (
        lambda v: _is_number(v) or (_is_seq(v) and len(v) == 3 and all(_is_number(x) for x in v)),
        "a number or an array of 3 numbers",
    ),
    "points": (
        lambda v: _is_seq(v)
        and all(_is_seq(p) and len(p) == 3 and all(_is_number(x) for x in p) for p in v),
        "an array of [x, y, z] arrays",
    ),
}
# dataclass field -> TOML key (for ObstacleError.field)
_FIELD_KEYS = {"pose": "position"}


def _type_name(value: Any) -> str:
    if isinstance(value, bool):
        return "boolean"
    return {int: "integer", float: "float", str: "string", list: "array", dict: "table"}.get(
        type(value), type(value).__name__
    )


_HEADER_RE = re.compile(r"^\[\[?(?P<name>[^\[\]]*)\]\]?\s*(#.*)?$")
_KEY_RE = re.compile(r"""^(?:"(?P<dq>[^"]*)"|'(?P<sq>[^']*)'|(?P<bare>[A-Za-z0-9_-]+))\s*[=.]""")


def _normalise_table_name(name: str) -> tuple[str, ...]:
    parts = []
    for part in re.split(r"\.(?=(?:[^\"']|\"[^\"]*\"|'[^']*')*$)", name):
        part = part.strip()
        if len(part) >= 2 and part[0] == part[-1] and part[0] in "\"'":
            part = part[1:-1]
        parts.append(part)
    return tuple(parts)


def _statement_lines(text: str) -> list[tuple[int, str]]:
    """(1-based line number, stripped text) of lines starting a top-level statement.

    Lines inside multi-line strings, multi-line arrays / inline tables, blank
    lines and comment-only lines are skipped.
    """
    out: list[tuple[int, str]] = []
    depth = 0
    ml: str | None = None  # '"""' or "'''" while inside a multi-line string
    for lineno, line in enumerate(text.splitlines(), start=1):
        if ml is None and depth == 0:
            stripped = line.strip()
            if stripped and not stripped.startswith("#"):
                out.append((lineno, stripped))
            if stripped.startswith("["):
                continue  # table header: no state to track
        j, n = 0, len(line)
        while j < n:
            if ml is not None:
                if ml == '"""' and line[j] == "\\":
                    j += 2
                    continue
                if line.startswith(ml, j):
                    j += 3
                    while j < n and line[j] == ml[0]:  # up to 2 quotes of content
                        j += 1
                    ml = None
                    continue
                j += 1
                continue
            c = line[j]
            if c == "#":
                break
            if line.startswith('"""', j) or line.startswith("'''", j):
                ml = line[j : j + 3]
                j += 3
                continue
            if c in "\"'":
                j += 1
                while j < n and line[j] != c:
                    if c == '"' and line[j] == "\\":
                        j += 1
                    j += 1
                j += 1
                continue
            if c in "[{":
                depth += 1
            elif c in "]}":
                depth = max(depth - 1, 0)
            j += 1
    return out


class _TomlLocator:
    """Map (obstacle index, key) -> line number in the TOML source (see module doc)."""

    def __init__(self, text: str, n_obstacles: int) -> None:
        self.blocks: list[tuple[int, dict[str, int]]] = []  # (header line, key -> line)
        self.root_line: int | None = None
        current: tuple[int, dict[str, int]] | None = None
        in_root = True
        for lineno, stmt in _statement_lines(text):
            m = _HEADER_RE.match(stmt)
            if stmt.startswith("[") and m:
                parts = _normalise_table_name(m.group("name"))
                in_root = False
                if parts[0] == "obstacle" and self.root_line is None:
                    self.root_line = lineno
                if stmt.startswith("[[") and parts == ("obstacle",):
                    current = (lineno, {})
                    self.blocks.append(current)
                elif current is not None and parts[0] == "obstacle" and len(parts) > 1:
                    current[1].setdefault(parts[1], lineno)
                else:
                    current = None
                continue
            km = _KEY_RE.match(stmt)
            if not km:
                continue
            key = km.group("dq") or km.group("sq") or km.group("bare")
            if current is not None:
                current[1].setdefault(key, lineno)
            elif in_root and key == "obstacle" and self.root_line is None:
                self.root_line = lineno
        if len(self.blocks) != n_obstacles:
            self.blocks = []

    def __call__(self, index: int | None, key: str | None = None) -> int | None:
        if index is None or not self.blocks:
            return self.root_line
        header, keys = self.blocks[index]
        if key is not None and key in keys:
            return keys[key]
        return header


def _parse_obstacle(
    entry: Any,
    index: int,
    *,
    base_dir: Path | None,
    error: Callable[..., SceneFormatError],
) -> Obstacle:
    label = f"#{index + 1}"
    if not isinstance(entry, Mapping):
        raise error(f"obstacle {label}: entry must be a table, got {_type_name(entry)}", index)
    name = entry.get("name")
    if isinstance(name, str) and name:
        label = f"'{name}' (entry #{index + 1})"
    who = name if isinstance(name, str) and name else f"#{index + 1}"

    def fail(key: str | None, msg: str) -> SceneFormatError:
        return error(f"obstacle {label}: {msg}", index, key=key, obstacle=who)

    for key in ("type", "name"):
        if key not in entry:
            raise fail(key, f"missing required key '{key}'")
        ok, desc = _KEY_TYPES[key]
        if not ok(entry[key]):
            raise fail(key, f"key '{key}' must be {desc}, got {_type_name(entry[key])} {entry[key]!r}")
    if not entry["name"].strip():
        raise fail("name", "key 'name' must be a non-empty string")
    kind = entry["type"]
    if kind not in _TYPE_KEYS:
        raise fail("type", f"unknown type {kind!r}; expected one of {sorted(_TYPE_KEYS)}")
    required, optional = _TYPE_KEYS[kind]
    allowed = set(_COMMON_KEYS) | set(required) | set(optional)
    for key in entry:
        if key not in allowed:
            raise fail(
                str(key),
                f"unknown key '{key}' for type '{kind}'; allowed keys: {sorted(allowed)}",
            )
    for key in required:
        if key not in entry:
            raise fail(key, f"missing required key '{key}' for type '{kind}'")
    if kind == "mesh" and ("path" in entry) == ("points" in entry):
        raise fail("path", "type 'mesh' needs exactly one of the keys 'path' and 'points'")
    for key, value in entry.items():
        ok, desc = _KEY_TYPES[key]
        if not ok(value):
            raise fail(key, f"key '{key}' must be {desc}, got {_type_name(value)} {value!r}")

    rot_keys = [k for k in ("rpy", "quaternion") if k in entry]
    if len(rot_keys) > 1:
        raise fail(rot_keys[1], "give at most one of 'rpy' and 'quaternion'")
    pose_spec = {k: entry[k] for k in ("position", "rpy", "quaternion") if k in entry}
    try:
        pose = as_se3(pose_spec, what="pose")
    except ValueError as exc:
        msg = str(exc)
        bad = next((k for k in ("quaternion", "rpy", "position") if k in msg and k in entry), None)
        if bad is None:
            bad = rot_keys[0] if (rot_keys and "rotation" in msg) else "position"
        raise fail(bad, msg) from None

    kwargs: dict[str, Any] = {"pose": pose}
    if "color" in entry:
        kwargs["color"] = tuple(entry["color"])
    cls = OBSTACLE_TYPES[kind]
    try:
        if kind == "sphere":
            obst: Obstacle = cls(entry["name"], entry["radius"], **kwargs)
        elif kind == "box":
            obst = cls(entry["name"], tuple(entry["size"]), rounding=entry.get("rounding", 0.0), **kwargs)
        elif kind in ("cylinder", "capsule"):
            obst = cls(entry["name"], entry["radius"], entry["length"], **kwargs)
        else:
            scale = entry.get("scale", (1.0, 1.0, 1.0))
            if "path" in entry:
                p = Path(entry["path"])
                if not p.is_absolute() and base_dir is not None:
                    p = base_dir / p
                obst = cls(entry["name"], p, scale=scale, **kwargs)
            else:
                obst = cls(entry["name"], points=entry["points"], scale=scale, **kwargs)
    except ObstacleError as exc:
        key = _FIELD_KEYS.get(exc.field, exc.field)
        raise fail(key, str(exc).split(": ", 1)[-1]) from None
    return obst


def _scene_from_data(
    data: Any,
    *,
    base_dir: Path | None,
    path: Path | None = None,
    locate: Callable[[int | None, str | None], int | None] | None = None,
) -> Scene:
    def error(msg: str, index: int | None, *, key: str | None = None, obstacle: str | None = None
              ) -> SceneFormatError:
        line = locate(index, key) if locate is not None else None
        prefix = ""
        if path is not None:
            prefix = f"{path}, line {line}: " if line is not None else f"{path}: "
        return SceneFormatError(prefix + msg, path=path, line=line, obstacle=obstacle, key=key)

    if not isinstance(data, Mapping):
        raise error(f"scene data must be a table/dict, got {_type_name(data)}", None)
    entries = data.get("obstacle", [])
    if not isinstance(entries, list):
        raise error(
            "'obstacle' must be an array of tables (write each obstacle as "
            f"[[obstacle]]), got {_type_name(entries)}",
            None,
            key="obstacle",
        )
    scene = Scene()
    for index, entry in enumerate(entries):
        obst = _parse_obstacle(entry, index, base_dir=base_dir, error=error)
        if obst.name in scene:
            raise error(
                f"obstacle '{obst.name}' (entry #{index + 1}): duplicate name",
                index,
                key="name",
                obstacle=obst.name,
            )
        scene.add(obst)
    return scene


# --------------------------------------------------------------------------
# Scene
# --------------------------------------------------------------------------


class Scene:
    """Ordered collection of uniquely named obstacles with change counters.

    Parameters
    ----------
    obstacles
        Initial obstacles (added in order).

    Attributes
    ----------
    version : int
        Incremented by every ``add``, ``remove`` and ``set_pose``.
    structure_version : int
        Incremented by ``add`` and ``remove`` (consumers must rebuild).
    pose_version : dict[str, int]
        ``pose_version[name]`` is the ``version`` right after the last pose
        change (or insertion) of ``name``. Treat as read-only.
    """

    def __init__(self, obstacles: Sequence[Obstacle] | Iterator[Obstacle] = ()) -> None:
        self._obstacles: dict[str, Obstacle] = {}
        self.version: int = 0
        self.structure_version: int = 0
        self.pose_version: dict[str, int] = {}
        for obst in obstacles:
            self.add(obst)

    # -- container protocol ----------------------------------------------------
    def __len__(self) -> int:
        return len(self._obstacles)

    def __iter__(self) -> Iterator[Obstacle]:
        return iter(list(self._obstacles.values()))

    def __contains__(self, name: object) -> bool:
        return name in self._obstacles

    def __getitem__(self, name: str) -> Obstacle:
        try:
            return self._obstacles[name]
        except KeyError:
            raise KeyError(f"no obstacle named {name!r}; known: {self.names}") from None

    def __repr__(self) -> str:
        return f"Scene({list(self._obstacles.values())!r})"

    @property
    def names(self) -> list[str]:
        """Obstacle names in insertion order."""
        return list(self._obstacles)

    @property
    def obstacles(self) -> tuple[Obstacle, ...]:
        """Obstacles in insertion order."""
        return tuple(self._obstacles.values())

    # -- mutation --------------------------------------------------------------
    def add(self, obstacle: Obstacle) -> None:
        """Add an obstacle (``ValueError`` on duplicate name, ``TypeError`` on non-obstacle)."""
        if not isinstance(obstacle, Obstacle):
            raise TypeError(f"expected an Obstacle, got {type(obstacle).__name__}")
        if obstacle.name in self._obstacles:
            raise ValueError(f"duplicate obstacle name {obstacle.name!r}")
        self._obstacles[obstacle.name] = obstacle
        self.version += 1
        self.structure_version += 1
        self.pose_version[obstacle.name] = self.version

    def remove(self, name: str) -> Obstacle:
        """Remove and return the obstacle ``name`` (``KeyError`` if unknown)."""
        obst = self[name]
        del self._obstacles[name]
        del self.pose_version[name]
        self.version += 1
        self.structure_version += 1
        return obst

    def set_pose(self, name: str, pose: Any) -> None:
        """Move obstacle ``name`` to ``pose`` (anything :func:`as_se3` accepts).

        Geometry is untouched; ``version`` is incremented and
        ``pose_version[name]`` set to the new ``version``.
        """
        obst = self[name]
        obst.pose = as_se3(pose, what=f"obstacle '{name}' pose")
        self.version += 1
        self.pose_version[name] = self.version

    def changed_since(self, version: int) -> list[str]:
        """Names whose pose changed (or that were added) after ``version``."""
        return [n for n, v in self.pose_version.items() if v > version]

    # -- serialisation ---------------------------------------------------------
    def to_dict(self) -> dict[str, Any]:
        """``{"obstacle": [entry, ...]}``; round-trips with :meth:`from_dict`."""
        return {"obstacle": [o.to_dict() for o in self._obstacles.values()]}

    @classmethod
    def from_dict(cls, data: Mapping[str, Any], *, base_dir: str | Path | None = None) -> Scene:
        """Build a scene from ``{"obstacle": [entry, ...], ...}``.

        Other top-level keys are ignored. Relative mesh paths are resolved
        against ``base_dir`` (default: the current directory). Errors raise
        :class:`SceneFormatError` (no line information).
        """
        return _scene_from_data(data, base_dir=None if base_dir is None else Path(base_dir))

    @classmethod
    def from_file(cls, path: str | Path) -> Scene:
        """Load the ``[[obstacle]]`` entries of a TOML file (see module doc).

        Raises
        ------
        FileNotFoundError
            If the file does not exist.
        SceneFormatError
            TOML syntax errors and invalid obstacle entries, with file and line.
        """
        path = Path(path)
        text = path.read_text(encoding="utf-8")
        try:
            data = tomllib.loads(text)
        except tomllib.TOMLDecodeError as exc:
            msg = str(exc)
            m = re.search(r"line (\d+)", msg)
            line = int(m.group(1)) if m else getattr(exc, "lineno", None)
            prefix = f"{path}, line {line}" if line is not None else f"{path}"
            raise SceneFormatError(
                f"{prefix}: invalid TOML syntax: {msg}", path=path, line=line
            ) from exc
        entries = data.get("obstacle", [])
        n = len(entries) if isinstance(entries, list) else -1
        locate = _TomlLocator(text, n)
        return _scene_from_data(data, base_dir=path.parent, path=path, locate=locate)
