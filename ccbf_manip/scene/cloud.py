"""Point-cloud obstacles: sensed points, voxelised, as spheres that certify a lower bound.

:class:`PointCloud` keeps the points it is given (obstacle frame; ``pose`` places them in the
world) voxelised on a grid of edge ``resolution / √3``: one sphere of radius ``resolution / 2``
per occupied voxel, centred at the voxel centre, covers every point of the voxel. The distance
of a robot geometry to those spheres is therefore never above its distance to the sensed points
and at most ``resolution`` below it (docs/pointcloud.md). The voxels are grouped in blocks of
4³ voxels, each with a bounding sphere: the coarse level of the search of
:class:`~ccbf_manip.terms.cloud.CloudPairs`.

Replace the points at sensor rate with :meth:`Scene.set_points`; the obstacle keeps its name,
its rows in D and its place in every consumer (no rebuild).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, ClassVar

import coal
import numpy as np
from scipy.spatial import cKDTree

from ..compiled import compiled_attribute
from ..first_use import FirstUseChecks
from .geometry import DrawingSpec
from .schema import NUMBER, PATH, POINTS, KeyType
from .shapes import OBSTACLE_TYPES, Obstacle

__all__ = ["DEFAULT_RESOLUTION", "VOXEL_ABI", "CompiledVoxels", "PointCloud", "as_points", "choose_voxels", "voxels_at"]

#: the interface of ``ccbf_manip_native.voxelize`` this module calls (``VOXEL_ABI`` must equal it)
VOXEL_ABI = 1

#: Width (metres) of the certified band of the distance to a cloud: the voxel spheres' distance
#: lies in [d − resolution, d] for d the distance to the sensed points.
DEFAULT_RESOLUTION = 0.02


def _as_table(points: Any, *, what: str) -> np.ndarray:
    """``points`` as a C-contiguous float (N, 3) array (NaN and infinite values kept)."""
    try:
        arr = np.asarray(points, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"{what} must be numeric (N, 3), got {type(points).__name__}") from None
    if arr.size == 0:
        return np.zeros((0, 3))
    if arr.ndim != 2 or arr.shape[1] != 3:
        raise ValueError(f"{what} must have shape (N, 3), got {arr.shape}")
    return np.ascontiguousarray(arr)


def as_points(points: Any, *, what: str = "points") -> np.ndarray:
    """``points`` as a finite float (N, 3) array (N may be 0); ``ValueError`` naming ``what`` otherwise.

    Rows with a NaN (a depth camera's dropouts) are dropped; an infinite coordinate is an error.
    """
    arr = _as_table(points, what=what)
    if np.isinf(arr).any():
        raise ValueError(f"{what} contain infinite coordinates (row {int(np.flatnonzero(np.isinf(arr).any(1))[0])})")
    nan = np.isnan(arr).any(axis=1)
    return arr[~nan] if nan.any() else arr


Voxels = tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]


def voxels_at(points: np.ndarray, h: float) -> Voxels:
    """(points, centres, block_start, block_centre, block_radius) of a float (N, 3) table (NumPy).

    The reference of ``ccbf_manip_native.voxelize``: ``points`` without its NaN rows (an infinite
    coordinate raises ``ValueError``), one centre per occupied voxel of edge ``h`` in block-major
    order, and each block of 4³ voxels as its first voxel and bounding sphere (obstacle frame).
    """
    pts = as_points(points, what="points")
    if not pts.shape[0]:
        return pts, np.zeros((0, 3)), np.zeros(0, dtype=np.int64), np.zeros((0, 3)), np.zeros(0)
    keys = np.floor(pts / h).astype(np.int64)
    lo = keys.min(axis=0)
    k = keys - lo
    if int(k.max()) < (1 << 21):
        # one centre per occupied voxel, in block-major order: a block is 4³ voxels, the
        # packed key is (block x, y, z: 19 bits each, offsets in the block: 2 bits each),
        # deduplicated by a sort (20 k points: 1.2 ms against 4.8 ms for numpy 2.4's
        # np.unique, which hashes)
        b, o = k >> 2, k & 3
        u = np.sort((b[:, 0] << 44) | (b[:, 1] << 25) | (b[:, 2] << 6) | (o[:, 0] << 4) | (o[:, 1] << 2) | o[:, 2])
        u = u[np.concatenate(([True], u[1:] != u[:-1]))]
        m = 0x7FFFF
        k = np.stack(
            (
                ((u >> 44) << 2) | ((u >> 4) & 3),
                (((u >> 25) & m) << 2) | ((u >> 2) & 3),
                (((u >> 6) & m) << 2) | (u & 3),
            ),
            axis=1,
        )
        blocks = u >> 6
    else:  # a cloud wider than 2²¹ voxels: one block per voxel
        k = np.unique(k, axis=0)
        blocks = np.arange(k.shape[0])
    c = (k + lo + 0.5) * h
    start = np.flatnonzero(np.concatenate(([True], blocks[1:] != blocks[:-1])))
    # each block's bounding sphere (obstacle frame): its voxel centres' box centre, and the
    # largest distance of a centre to it
    mid = 0.5 * (np.minimum.reduceat(c, start) + np.maximum.reduceat(c, start))
    sizes = np.diff(np.append(start, c.shape[0]))
    off = c - np.repeat(mid, sizes, axis=0)
    return pts, c, start.astype(np.int64), mid, np.sqrt(np.maximum.reduceat((off * off).sum(axis=1), start))


class CompiledVoxels(FirstUseChecks):
    """``ccbf_manip_native.voxelize`` (native/voxels.cpp), checked against :func:`voxels_at` on first use.

    The reference sorts a key per point; the compiled one hashes them and sorts the voxels only
    (docs/pointcloud.md has the figures).
    """

    user = "point clouds are voxelised"

    def __init__(self, voxelize: Any) -> None:
        super().__init__(("voxelize",))
        self._voxelize = voxelize

    def __call__(self, points: np.ndarray, h: float) -> Voxels:
        """:func:`voxels_at` in one compiled call (the reference for the inputs it declines)."""
        return self._checked("voxelize", self._compiled, voxels_at, _same_voxels, points, h)

    def _compiled(self, points: np.ndarray, h: float) -> Voxels | None:
        n = points.shape[0]
        centres, block_centre = np.empty((n, 3)), np.empty((n, 3))
        block_start, block_radius = np.empty(n, dtype=np.int64), np.empty(n)
        out = self._voxelize(points, float(h), centres, block_start, block_centre, block_radius)
        if out is None:  # infinite values, a cloud too wide for the packed key, no finite row
            return None
        v, b, dropped = out
        pts = points[~np.isnan(points).any(axis=1)] if dropped else points
        return pts, centres[:v].copy(), block_start[:b].copy(), block_centre[:b].copy(), block_radius[:b].copy()


def _same_voxels(out: Voxels, ref: Voxels, *_: Any) -> bool:
    return all(a.shape == r.shape for a, r in zip(out, ref)) and all(
        bool(np.allclose(a, r, rtol=1e-12, atol=1e-12)) for a, r in zip(out, ref)
    )


def choose_voxels() -> Any:
    """The voxelisation strategy: :class:`CompiledVoxels` when ``VOXEL_ABI`` matches, else :func:`voxels_at`."""
    global _VOXELIZER
    if _VOXELIZER is None:
        fn = compiled_attribute("voxelize")
        _VOXELIZER = CompiledVoxels(fn) if compiled_attribute("VOXEL_ABI") == VOXEL_ABI and callable(fn) else voxels_at
    return _VOXELIZER


_VOXELIZER: Any = None


@dataclass(eq=False)
class PointCloud(Obstacle):
    """Sensed points as an obstacle (voxel spheres grouped in blocks; module doc).

    Args:
        name: Unique name.
        points: (N, 3) points in the obstacle frame (N may be 0; NaN rows are dropped).
        resolution: Width of the certified band (metres, > 0): the distance to the cloud is in
            ``[d − resolution, d]``, d the distance to the points. Voxel edge ``resolution / √3``.
        pose: World <- obstacle frame (e.g. the camera's pose for points in its frame).
        path: A ``.npy`` (N, 3) or text (x y z per line) file to read the points from instead.

    Attributes:
        revision: Incremented by every :meth:`Scene.set_points` (consumers compare it).
        stamp: The ``stamp`` given with the last points (``None``: none given).
        centres: (V, 3) voxel centres (obstacle frame), grouped by block.
        block_start, block_end: Block i holds the voxels ``block_start[i]:block_end[i]``.
        block_radius: (B,) radius of each block's bounding sphere (:meth:`world_blocks` centres).
    """

    kind: ClassVar[str] = "points"
    required_keys: ClassVar[tuple[str, ...]] = ()
    key_types: ClassVar[Mapping[str, KeyType]] = {"points": POINTS, "path": PATH, "resolution": NUMBER}
    points: Any = None
    resolution: float = field(default=DEFAULT_RESOLUTION, kw_only=True)
    path: Any = field(default=None, kw_only=True)

    def _validate(self) -> None:
        self.resolution = self._positive("resolution", self.resolution)
        if self.path is not None:
            if self.points is not None:
                raise self._fail("path", "give points or path, not both")
            self.path = Path(self.path)
            if not self.path.is_file():
                raise self._fail("path", f"point file not found: '{self.path}'")
            try:
                raw = np.load(self.path) if self.path.suffix == ".npy" else np.loadtxt(self.path, ndmin=2)
            except Exception as exc:
                raise self._fail("path", f"cannot read points from '{self.path}': {exc}") from None
        else:
            raw = () if self.points is None else self.points
        self.revision = 0
        self.stamp: Any = None
        self._tree_key: tuple[int, bytes] | None = None
        self._tree: cKDTree | None = None
        self._world: np.ndarray = np.zeros((0, 3))
        self._replace(raw)

    # -- points ------------------------------------------------------------------
    @property
    def voxel_size(self) -> float:
        """The voxel edge, ``resolution / √3``."""
        return self.resolution / math.sqrt(3.0)

    @property
    def radius(self) -> float:
        """The voxel spheres' radius, ``resolution / 2`` (half the voxel diagonal)."""
        return 0.5 * self.resolution

    def _replace(self, points: Any, stamp: Any = None) -> None:
        """Validate, voxelise and keep ``points`` (obstacle frame)."""
        try:
            arr = _as_table(points, what=f"{self._label()}: points")
            voxels = choose_voxels()(arr, self.voxel_size)
        except ValueError as exc:
            raise self._fail("points", str(exc).split(": ", 1)[-1]) from None
        self.points, self.centres, self._block_start, self._block_centre, self.block_radius = voxels
        self.block_end = np.append(self._block_start[1:], self.centres.shape[0]).astype(np.int64)
        self.block_start = self._block_start.astype(np.int64)
        self.stamp = stamp
        self.revision += 1

    @property
    def block_centres(self) -> np.ndarray:
        """(B, 3) centres of the blocks' bounding spheres (obstacle frame; radii :attr:`block_radius`)."""
        return self._block_centre

    def world_centres(self) -> np.ndarray:
        """(V, 3) voxel centres in the world frame (at the current pose), grouped by block."""
        self._ensure_world()
        return self._world

    def world_blocks(self) -> np.ndarray:
        """(B, 3) world centres of the blocks' bounding spheres (radii :attr:`block_radius`).

        Block i holds the voxels ``block_start[i]:block_end[i]`` of :meth:`world_centres`.
        """
        self._ensure_world()
        return self._world_blocks

    def tree(self) -> cKDTree | None:
        """A k-d tree of :meth:`world_centres` (``None`` for an empty cloud), built on first use."""
        self._ensure_world()
        if self._tree is None and self._world.shape[0]:
            self._tree = cKDTree(self._world)
        return self._tree

    def _ensure_world(self) -> None:
        key = (self.revision, np.asarray(self.pose.homogeneous).tobytes())
        if key == self._tree_key:
            return
        R = np.asarray(self.pose.rotation)
        t = np.asarray(self.pose.translation)
        self._world = np.einsum("ki,ji->kj", self.centres, R) + t if self.centres.shape[0] else np.zeros((0, 3))
        self._world_blocks = (
            np.einsum("ki,ji->kj", self._block_centre, R) + t if self._block_centre.shape[0] else np.zeros((0, 3))
        )
        self._tree = None
        self._tree_key = key

    # -- the Obstacle interface ------------------------------------------------------
    @classmethod
    def from_entry(cls, entry: Mapping[str, Any], *, base_dir: Path | None, **common: Any) -> PointCloud:
        """``points`` inline or ``path`` (relative to ``base_dir``) to a ``.npy`` / text file."""
        kw: dict[str, Any] = {}
        if "resolution" in entry:
            kw["resolution"] = entry["resolution"]
        if "path" in entry:
            p = Path(entry["path"])
            if not p.is_absolute() and base_dir is not None:
                p = base_dir / p
            return cls(entry["name"], path=p, **kw, **common)
        return cls(entry["name"], entry.get("points", ()), **kw, **common)

    @classmethod
    def check_entry(cls, entry: Mapping[str, Any]) -> tuple[str, str] | None:
        """At most one of ``points`` and ``path``."""
        if "path" in entry and "points" in entry:
            return "path", "type 'points' takes 'points' or 'path', not both"
        return None

    def geometry(self) -> coal.CollisionGeometry:
        """A :class:`coal.OcTree` of the voxel centres (obstacle frame) for generic Coal users.

        The distance field does not use it (:class:`~ccbf_manip.terms.cloud.CloudPairs` queries the
        voxel spheres); an empty cloud gives a far-away empty octree.
        """
        pts = self.centres if self.centres.shape[0] else np.array([[1e6, 1e6, 1e6]])
        return coal.makeOctree(np.ascontiguousarray(pts), self.voxel_size)

    def _shape_dict(self) -> dict[str, Any]:
        out: dict[str, Any] = {"resolution": self.resolution}
        if self.path is not None and self.revision == 1:
            out["path"] = str(self.path)
        else:
            out["points"] = self.points.tolist()
        return out

    def surface_points(self, samples: int = 48) -> np.ndarray:
        """The voxel centres (obstacle frame)."""
        return self.centres

    def drawing(self) -> DrawingSpec:
        """``points`` with the voxel ``centres`` (obstacle frame) and the ``size`` of one voxel."""
        return DrawingSpec("points", {"points": self.centres, "size": self.voxel_size})


OBSTACLE_TYPES["points"] = PointCloud
