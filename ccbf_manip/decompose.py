"""Convex decomposition of collision meshes (``load_robot(..., collision="decomposed")``).

A convex hull covers a concave link's hollows, so two links that do not touch can overlap as
hulls ("phantom contacts"; the MotionBenchMaker ur5's start states put the forearm's hull 7 mm
inside wrist 2's). Decomposing each mesh into convex parts with CoACD (approximate convex
decomposition, ``pip install coacd``, the ``[decompose]`` extra) keeps the fast, smooth convex
queries while following the concave shape within CoACD's ``threshold`` (its concavity bound).

Each part becomes its own geometry on the same joint and frame, named ``NAME`` (the first part)
and ``NAME#k``; parts of one link are never paired with each other (same joint), and SRDF
pairs go by link names, so generated SRDFs keep working. Decomposition costs seconds per mesh,
so its result is cached on disk per mesh content and threshold: ``$CCBF_MANIP_CACHE`` or
``~/.cache/ccbf_manip``, subdirectory ``coacd``.
"""

from __future__ import annotations

import hashlib
import os
from pathlib import Path

import coal
import numpy as np
import pinocchio as pin

__all__ = ["THRESHOLD", "cache_dir", "decompose_geometry_model", "decompose_mesh"]

#: CoACD's concavity threshold (its default): a part deviates from the mesh by at most ~5 % of
#: the mesh's size.
THRESHOLD = 0.05


def cache_dir() -> Path:
    """Where decompositions are cached (created on first use)."""
    root = os.environ.get("CCBF_MANIP_CACHE")
    base = Path(root).expanduser() if root else Path.home() / ".cache" / "ccbf_manip"
    return base / "coacd"


def _mesh_arrays(g: coal.BVHModelBase) -> tuple[np.ndarray, np.ndarray]:
    V = np.array([np.asarray(g.vertex(i)) for i in range(g.num_vertices)], dtype=float).reshape(-1, 3)
    F = np.array([[t[0], t[1], t[2]] for t in (g.tri_indices(i) for i in range(g.num_tris))], dtype=np.int64)
    return V, F.reshape(-1, 3)


def decompose_mesh(vertices: np.ndarray, faces: np.ndarray, *, threshold: float = THRESHOLD) -> list[np.ndarray]:
    """Vertex arrays of the convex parts of a triangle mesh (CoACD; cached on disk)."""
    V = np.ascontiguousarray(vertices, dtype=float)
    F = np.ascontiguousarray(faces, dtype=np.int64)
    key = hashlib.sha256(V.tobytes() + F.tobytes() + repr(float(threshold)).encode()).hexdigest()[:32]
    path = cache_dir() / f"{key}.npz"
    if path.is_file():
        data = np.load(path)
        return [data[k] for k in sorted(data.files, key=lambda s: int(s[1:]))]
    try:
        import coacd
    except ImportError as exc:
        raise ImportError(
            "collision='decomposed' needs CoACD: pip install 'ccbf-manip[decompose]' (or pip install coacd)"
        ) from exc
    coacd.set_log_level("error")
    parts = coacd.run_coacd(coacd.Mesh(V, F), threshold=float(threshold), seed=0)
    out = [np.asarray(p[0], dtype=float) for p in parts if len(p[0]) >= 4]
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(".tmp.npz")
    arrays: dict[str, np.ndarray] = {f"p{k}": p for k, p in enumerate(out)}
    np.savez(str(tmp), **arrays)  # type: ignore[arg-type]
    tmp.replace(path)
    return out


def _hull(points: np.ndarray) -> coal.ConvexBase:
    bvh = coal.BVHModelOBBRSS()
    bvh.beginModel(0, len(points))
    bvh.addVertices(np.ascontiguousarray(points, dtype=float))
    bvh.endModel()
    bvh.buildConvexHull(True, "Qt")
    return bvh.convex


def decompose_geometry_model(gm: pin.GeometryModel, *, threshold: float = THRESHOLD) -> pin.GeometryModel:
    """A copy of ``gm`` with every BVH mesh replaced by the convex hulls of its CoACD parts.

    Other geometries (primitives, existing convexes) are unchanged.
    """
    out = pin.GeometryModel()
    for go in gm.geometryObjects:
        g = go.geometry
        if not isinstance(g, coal.BVHModelBase):
            out.addGeometryObject(go)
            continue
        V, F = _mesh_arrays(g)
        parts = decompose_mesh(V, F, threshold=threshold) or [V]
        for k, pts in enumerate(parts):
            name = go.name if k == 0 else f"{go.name}#{k}"
            part = pin.GeometryObject(name, go.parentJoint, go.parentFrame, go.placement, _hull(pts))
            out.addGeometryObject(part)
    return out
