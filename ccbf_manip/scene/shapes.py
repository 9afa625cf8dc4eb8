"""Obstacle shapes: each class owns its parameters, its file schema, its Coal geometry and its drawing data.

An obstacle is a small dataclass holding a *name*, a *pose* (a
:class:`pinocchio.SE3`, world <- obstacle frame), an optional RGBA *color*
and its shape parameters. :meth:`Obstacle.geometry` builds a **new**
:class:`coal.CollisionGeometry` expressed in the obstacle's local frame; the
placement is kept separately (:attr:`Obstacle.pose`, or
:meth:`Obstacle.transform` for a :class:`coal.Transform3s`) so moving an
obstacle never requires rebuilding its geometry.

Shapes (local-frame conventions are coal's; details in each class):
:class:`Sphere` (centred), :class:`Box` (centred, full side lengths, optionally rounded),
:class:`Cylinder` (axis local ``z``, full height ``length``), :class:`Capsule` (axis local ``z``,
``length`` of the cylindrical part), :class:`Cone` (axis local ``z``, apex up) and :class:`ConvexMesh` (convex hull of a mesh file's
vertices or of a point set; non-convex meshes are replaced by their hull).

A new shape is one class here: its dataclass fields, ``kind`` (the file's ``type``),
``required_keys`` / ``key_types`` (its file schema, read by :mod:`ccbf_manip.io.scene_file`),
``geometry()`` (Coal), ``_shape_dict()`` (serialisation), ``surface_points()`` (drawing: 2-D
outlines via :meth:`Obstacle.outline`) and, if a drawing backend has a primitive for it,
``drawing()``; then one entry in :data:`OBSTACLE_TYPES`.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, ClassVar

import coal
import numpy as np
import pinocchio as pin

from ..exceptions import ObstacleError
from .geometry import DrawingSpec, circle, convex_hull, hull_2d, load_vertices, rings
from .poses import as_se3, as_twist, pose_to_dict, se3_to_transform
from .schema import COMMON_KEYS, NUMBER, PATH, POINTS, SCALE, KeyType, is_number, vector_of

__all__ = [
    "OBSTACLE_TYPES",
    "Box",
    "Capsule",
    "Cone",
    "ConvexMesh",
    "Cylinder",
    "DrawingSpec",
    "Obstacle",
    "Sphere",
]

Color = tuple[float, float, float, float]


@dataclass(eq=False)
class Obstacle:
    """Base class of all obstacles.

    Args:
        name:
            Unique (within a :class:`~ccbf_manip.scene.Scene`) non-empty name.
        pose:
            Placement world <- obstacle frame; anything :func:`~ccbf_manip.scene.as_se3` accepts,
            or ``None`` (the default: the world frame). Stored as a :class:`pinocchio.SE3`.
        color:
            Optional RGBA (or RGB, alpha = 1) color with components in ``[0, 1]``.
        velocity:
            World-frame twist ``[v; ω]`` (6,) of the obstacle frame (3 numbers: linear only);
            default zeros. Stored read-only (:func:`~ccbf_manip.scene.poses.as_twist`); change it
            with :meth:`Scene.set_velocity` or :meth:`Scene.set_pose`.
    """

    #: The file's ``type`` value.
    kind: ClassVar[str] = ""
    #: Shape keys an entry must give (besides :data:`COMMON_KEYS`), in the order they are checked.
    required_keys: ClassVar[tuple[str, ...]] = ()
    #: Every shape key (required and optional) -> its type check.
    key_types: ClassVar[Mapping[str, KeyType]] = {}

    name: str
    pose: pin.SE3 = field(default_factory=pin.SE3.Identity, kw_only=True)
    color: Color | None = field(default=None, kw_only=True)
    velocity: np.ndarray = field(default_factory=lambda: np.zeros(6), kw_only=True, repr=False)

    # -- validation helpers ---------------------------------------------------
    def _label(self) -> str:
        return f"{type(self).__name__} '{self.name}'"

    def _fail(self, field_name: str, message: str) -> ObstacleError:
        return ObstacleError(f"{self._label()}: {message}", obstacle=self.name, field=field_name)

    def _positive(self, field_name: str, value: Any, *, allow_zero: bool = False) -> float:
        if not is_number(value):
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
        if not all(is_number(v) and math.isfinite(float(v)) and float(v) > 0.0 for v in value):
            raise self._fail(field_name, f"{field_name} entries must be finite and > 0, got {tuple(value)!r}")
        return tuple(float(v) for v in value)  # type: ignore[return-value]

    def __post_init__(self) -> None:
        if not isinstance(self.name, str) or not self.name.strip():
            raise ObstacleError(
                f"{type(self).__name__}: name must be a non-empty str, got {self.name!r}",
                obstacle=None,
                field="name",
            )
        try:
            # None: the world frame (the default), as ``velocity=None`` is at rest
            self.pose = (
                pin.SE3.Identity() if self.pose is None else as_se3(self.pose, what=f"obstacle '{self.name}' pose")
            )
        except ValueError as exc:
            raise ObstacleError(str(exc), obstacle=self.name, field="pose") from None
        if self.color is not None:
            c = self.color
            if (
                isinstance(c, (str, bytes))
                or np.ndim(c) != 1
                or len(c) not in (3, 4)
                or not all(is_number(v) and 0.0 <= float(v) <= 1.0 for v in c)
            ):
                raise self._fail("color", f"color must be 3 or 4 numbers in [0, 1], got {c!r}")
            vals = [float(v) for v in c]
            self.color = (vals[0], vals[1], vals[2], vals[3] if len(vals) == 4 else 1.0)
        try:
            self.velocity = as_twist(self.velocity, what="velocity")
        except ValueError as exc:
            raise self._fail("velocity", str(exc)) from None
        self._validate()

    def _validate(self) -> None:  # overridden by subclasses
        pass

    # -- file schema ------------------------------------------------------------
    @classmethod
    def schema(cls) -> dict[str, KeyType]:
        """Every key an entry of this type accepts -> its type check (common keys first)."""
        return {**COMMON_KEYS, **cls.key_types}

    @classmethod
    def check_entry(cls, entry: Mapping[str, Any]) -> tuple[str, str] | None:
        """``(key, message)`` for a key combination the schema cannot express, else ``None``."""
        return None

    @classmethod
    def from_entry(cls, entry: Mapping[str, Any], *, base_dir: Path | None, **common: Any) -> Obstacle:
        """Build from a type-checked file entry; ``common`` holds the parsed ``pose`` / ``color``.

        The default passes every shape key present in ``entry`` as a keyword argument.
        """
        return cls(entry["name"], **{k: entry[k] for k in cls.key_types if k in entry}, **common)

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
        out.update(pose_to_dict(self.pose))
        if self.color is not None:
            out["color"] = list(self.color)
        if np.any(self.velocity):
            out["velocity"] = [float(v) for v in self.velocity]
        return out

    # -- drawing data -----------------------------------------------------------
    def surface_points(self, samples: int = 48) -> np.ndarray:
        """(k, 3) points in the local frame whose convex hull is the shape (or approximates it).

        ``samples`` points per circle for curved shapes.
        """
        raise NotImplementedError(f"{type(self).__name__} gives no surface points; implement surface_points()")

    def outline(self, axes: tuple[int, int] = (0, 1), *, samples: int = 48) -> np.ndarray:
        """Outline (k × 2) of the projection onto two world axes (0 = x, 1 = y, 2 = z).

        The convex hull of the projected :meth:`surface_points`, counter-clockwise.
        """
        R = np.asarray(self.pose.rotation)
        t = np.asarray(self.pose.translation)
        world = self.surface_points(samples) @ R.T + t
        return hull_2d(world[:, list(axes)])

    def drawing(self) -> DrawingSpec:
        """What a drawing backend needs (see :class:`DrawingSpec`); default: the hull as a mesh."""
        vertices, faces = convex_hull(self.surface_points(), self._fail, "surface")
        return DrawingSpec("mesh", {"vertices": vertices, "faces": faces})


@dataclass(eq=False)
class Sphere(Obstacle):
    """Sphere of the given ``radius`` centred at the obstacle frame origin."""

    kind: ClassVar[str] = "sphere"
    required_keys: ClassVar[tuple[str, ...]] = ("radius",)
    key_types: ClassVar[Mapping[str, KeyType]] = {"radius": NUMBER}
    radius: float

    def _validate(self) -> None:
        self.radius = self._positive("radius", self.radius)

    def geometry(self) -> coal.Sphere:
        """New :class:`coal.Sphere`."""
        return coal.Sphere(self.radius)

    def _shape_dict(self) -> dict[str, Any]:
        return {"radius": self.radius}

    def surface_points(self, samples: int = 48) -> np.ndarray:
        """Three great circles (xy, xz, yz planes)."""
        c = circle(samples) * self.radius
        z = np.zeros((samples, 1))
        return np.vstack([np.hstack([c, z]), np.hstack([c[:, :1], z, c[:, 1:]]), np.hstack([z, c])])

    def outline(self, axes: tuple[int, int] = (0, 1), *, samples: int = 48) -> np.ndarray:
        """The exact projection: a circle of ``radius`` about the centre."""
        return circle(samples) * self.radius + np.asarray(self.pose.translation)[list(axes)]

    def drawing(self) -> DrawingSpec:
        """``sphere`` with ``radius``."""
        return DrawingSpec("sphere", {"radius": self.radius})


@dataclass(eq=False)
class Box(Obstacle):
    """Axis-aligned (in its frame) box with full side lengths ``size``.

    Args:
        size:
            Full side lengths ``(lx, ly, lz)``, all > 0.
        rounding:
            Edge/corner radius ``r`` (keyword-only, default 0). The geometry is a
            coal box of size ``size - 2 r`` with swept-sphere radius ``r``, so the
            outer extent stays ``size``. Must satisfy ``0 <= r < min(size) / 2``.

    Note:
        Coal's ``setSweptSphereRadius(r)`` inflates a shape outward by ``r`` in every
        distance/collision query (checked: distance, nearest points and the local AABB all
        include the inflation). Faces stay flat at the same place as the sharp box, edges and
        corners become cylinders/spheres of radius ``r``. The rounded surface is C¹, so
        the distance gradient (the surface normal of the closest point) varies continuously even
        at zero clearance.
    """

    kind: ClassVar[str] = "box"
    required_keys: ClassVar[tuple[str, ...]] = ("size",)
    key_types: ClassVar[Mapping[str, KeyType]] = {"size": vector_of(3), "rounding": NUMBER}
    size: tuple[float, float, float]
    rounding: float = field(default=0.0, kw_only=True)

    def _validate(self) -> None:
        self.size = self._positive_vector("size", self.size)
        self.rounding = self._positive("rounding", self.rounding, allow_zero=True)
        limit = min(self.size) / 2.0
        if self.rounding >= limit:
            raise self._fail("rounding", f"rounding must be < min(size)/2 = {limit:g}, got {self.rounding!r}")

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

    def surface_points(self, samples: int = 48) -> np.ndarray:
        """The 8 corners of the outer (sharp) extent ``size``."""
        h = np.asarray(self.size) / 2.0
        return np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)]) * h

    def drawing(self) -> DrawingSpec:
        """``box`` with ``size`` (outer extent) and ``rounding``."""
        return DrawingSpec("box", {"size": self.size, "rounding": self.rounding})


@dataclass(eq=False)
class _Axial(Obstacle):
    """A shape of revolution about the local ``z`` axis, given by ``radius`` and ``length``."""

    required_keys: ClassVar[tuple[str, ...]] = ("radius", "length")
    key_types: ClassVar[Mapping[str, KeyType]] = {"radius": NUMBER, "length": NUMBER}
    radius: float
    length: float

    def _validate(self) -> None:
        self.radius = self._positive("radius", self.radius)
        self.length = self._positive("length", self.length)

    def _shape_dict(self) -> dict[str, Any]:
        return {"radius": self.radius, "length": self.length}


@dataclass(eq=False)
class Cylinder(_Axial):
    """Cylinder along the local ``z`` axis, centred; ``length`` = full height."""

    kind: ClassVar[str] = "cylinder"

    def geometry(self) -> coal.Cylinder:
        """New :class:`coal.Cylinder`."""
        return coal.Cylinder(self.radius, self.length)

    def surface_points(self, samples: int = 48) -> np.ndarray:
        """The two rim circles."""
        return rings(self.radius, self.length / 2.0, samples)

    def drawing(self) -> DrawingSpec:
        """``cylinder`` with ``radius`` and full ``length`` (axis local z)."""
        return DrawingSpec("cylinder", {"radius": self.radius, "length": self.length})


@dataclass(eq=False)
class Capsule(_Axial):
    """Capsule along the local ``z`` axis, centred.

    ``length`` is the length of the cylindrical part (coal convention); the
    total extent along ``z`` is ``length + 2 radius``.
    """

    kind: ClassVar[str] = "capsule"

    def geometry(self) -> coal.Capsule:
        """New :class:`coal.Capsule`."""
        return coal.Capsule(self.radius, self.length)

    def surface_points(self, samples: int = 48) -> np.ndarray:
        """The two rim circles and, at each cap centre, the xz and yz great circles."""
        half = self.length / 2.0
        c = circle(samples) * self.radius
        z = np.zeros((samples, 1))
        xz, yz = np.hstack([c[:, :1], z, c[:, 1:]]), np.hstack([z, c])
        top, bottom = np.array([0, 0, half]), np.array([0, 0, -half])
        return np.vstack([rings(self.radius, half, samples), xz + top, xz + bottom, yz + top, yz + bottom])

    def drawing(self) -> DrawingSpec:
        """``capsule`` with ``radius`` and cylindrical-part ``length`` (axis local z)."""
        return DrawingSpec("capsule", {"radius": self.radius, "length": self.length})


@dataclass(eq=False)
class Cone(_Axial):
    """Cone along the local ``z`` axis, centred (coal and MoveIt convention).

    The base circle of ``radius`` lies at z = −length/2, the apex at z = +length/2.
    """

    kind: ClassVar[str] = "cone"

    def geometry(self) -> coal.Cone:
        """New :class:`coal.Cone`."""
        return coal.Cone(self.radius, self.length)

    def surface_points(self, samples: int = 48) -> np.ndarray:
        """The base circle and the apex."""
        ring = rings(self.radius, self.length / 2.0, samples)[samples:]
        return np.vstack([ring, [[0.0, 0.0, self.length / 2.0]]])

    def drawing(self, samples: int = 32) -> DrawingSpec:
        """``mesh``: the base circle as a ``samples``-gon, the apex and the base centre."""
        half = self.length / 2.0
        c = circle(samples) * self.radius
        base = np.hstack([c, np.full((samples, 1), -half)])
        vertices = np.vstack([base, [[0.0, 0.0, half]], [[0.0, 0.0, -half]]])
        k = np.arange(samples)
        nxt = (k + 1) % samples
        sides = np.stack([k, nxt, np.full(samples, samples)], axis=1)
        bottom = np.stack([np.full(samples, samples + 1), nxt, k], axis=1)
        return DrawingSpec("mesh", {"vertices": vertices, "faces": np.vstack([sides, bottom])})


@dataclass(eq=False)
class ConvexMesh(Obstacle):
    """Convex hull of a mesh file's vertices or of a point set.

    Args:
        path:
            Mesh file readable by trimesh (``.stl``, ``.obj``, ``.ply``, ...).
            Exactly one of ``path`` and ``points`` must be given.
        points:
            Keyword-only ``(N, 3)`` vertex array in the obstacle frame
            (see :meth:`from_points`).
        scale:
            Keyword-only component-wise scale applied to the vertices (a number or
            3 numbers > 0).

    Note:
        The hull is computed once at construction (trimesh/qhull) and stored in
        :attr:`vertices` / :attr:`faces`; :meth:`geometry` builds a new
        :class:`coal.Convex` from them.
    """

    kind: ClassVar[str] = "mesh"
    key_types: ClassVar[Mapping[str, KeyType]] = {"path": PATH, "points": POINTS, "scale": SCALE}
    path: str | Path | None = None
    points: np.ndarray | None = field(default=None, kw_only=True, repr=False)
    scale: tuple[float, float, float] = field(default=(1.0, 1.0, 1.0), kw_only=True)
    vertices: np.ndarray = field(init=False, repr=False)
    faces: np.ndarray = field(init=False, repr=False)

    def _validate(self) -> None:
        if is_number(self.scale):
            self.scale = (self.scale,) * 3  # type: ignore[assignment]
        self.scale = self._positive_vector("scale", self.scale)
        if (self.path is None) == (self.points is None):
            raise self._fail("path", "give exactly one of path and points")
        if self.path is not None:
            if not isinstance(self.path, (str, Path)):
                raise self._fail("path", f"path must be a str or Path, got {self.path!r}")
            self.path = Path(self.path)
            raw = load_vertices(self.path, self._fail)
            field_name = "path"
        else:
            try:
                self.points = np.array(self.points, dtype=float)
            except (TypeError, ValueError):
                raise self._fail("points", f"points must be numeric, got {self.points!r}") from None
            raw = self.points
            field_name = "points"
        scaled = np.asarray(raw, dtype=float) * np.asarray(self.scale)
        self.vertices, self.faces = convex_hull(scaled, self._fail, field_name)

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

    @classmethod
    def check_entry(cls, entry: Mapping[str, Any]) -> tuple[str, str] | None:
        """Exactly one of ``path`` and ``points``."""
        if ("path" in entry) == ("points" in entry):
            return "path", "type 'mesh' needs exactly one of the keys 'path' and 'points'"
        return None

    @classmethod
    def from_entry(cls, entry: Mapping[str, Any], *, base_dir: Path | None, **common: Any) -> ConvexMesh:
        """A relative ``path`` is resolved against ``base_dir``."""
        scale = entry.get("scale", (1.0, 1.0, 1.0))
        if "path" in entry:
            p = Path(entry["path"])
            if not p.is_absolute() and base_dir is not None:
                p = base_dir / p
            return cls(entry["name"], p, scale=scale, **common)
        return cls(entry["name"], points=entry["points"], scale=scale, **common)

    def surface_points(self, samples: int = 48) -> np.ndarray:
        """The hull's vertices."""
        return self.vertices

    def drawing(self) -> DrawingSpec:
        """``mesh`` with the hull's ``vertices`` and triangle ``faces``."""
        return DrawingSpec("mesh", {"vertices": self.vertices, "faces": self.faces})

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
    "cone": Cone,
    "mesh": ConvexMesh,
}
