r"""Collision judged on the true geometry: the URDF's collision meshes as triangles.

The filter works on convex hulls of the collision meshes (smooth, cheap). A benchmark must not
judge a run by that model: the hull of a concave link (a forearm, a gripper) is bigger than the
link, so hull contacts can be phantoms, and a hull-based check would accept nothing the
filter model does not already believe. :class:`TrueGeometryCheck` holds both models of the
same robot — hulls (``collision="convex"``) and triangle meshes (``collision="mesh"``) — with
the scene's obstacles, over the robot–obstacle pairs and the self pairs the SRDF does not
disable (adjacent links excluded, as MoveIt does).

A hull contains its mesh, so the hull distance of a pair is a lower bound of its mesh distance.
:meth:`TrueGeometryCheck.min_distance` computes every pair on the hulls and then, for the pairs
whose hull distance is below ``threshold`` (5 mm), the triangle-mesh distance: the result is the
exact true-geometry minimum when it is below the threshold, and a lower bound (≥ threshold)
otherwise. Measured on the MotionBenchMaker ur5 (416 pairs): all pairs on the hulls 4.6 ms, all
on the meshes 0.9 s — hence the two stages. Primitive obstacles are exact in both models.
Coal reports 0 (not a depth) for intersecting triangle meshes: a true distance ≤ 0 is a collision.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import pinocchio as pin

__all__ = ["TrueGeometryCheck"]

#: Below this hull distance (m) a pair is measured on its triangle meshes.
THRESHOLD = 0.005


class _Model:
    """A robot's collision model plus the scene's obstacles, with the checked pairs."""

    def __init__(self, robot: Any, scene: Any, pairs: list[tuple[int, int]] | None) -> None:
        self.robot = robot
        self.gm = pin.GeometryModel()
        for go in robot.collision_model.geometryObjects:
            self.gm.addGeometryObject(go.copy())
        self.n_robot = len(robot.collision_model.geometryObjects)
        self.obstacles = list(scene) if scene is not None else []
        for obst in self.obstacles:
            go = pin.GeometryObject(f"obstacle:{obst.name}", 0, 0, obst.pose, obst.geometry())
            self.gm.addGeometryObject(go)
        if pairs is None:
            pairs = [(i, self.n_robot + k) for i in range(self.n_robot) for k in range(len(self.obstacles))]
            pairs += list(robot.self_collision_pairs())
        self.pairs = pairs
        for i, j in pairs:
            self.gm.addCollisionPair(pin.CollisionPair(i, j))
        self.gd = pin.GeometryData(self.gm)
        self.data = robot.model.createData()

    def update(self, q: np.ndarray) -> None:
        for k, obst in enumerate(self.obstacles):  # moving obstacles: current poses
            self.gd.oMg[self.n_robot + k] = obst.pose
        pin.framesForwardKinematics(self.robot.model, self.data, q)
        pin.updateGeometryPlacements(self.robot.model, self.data, self.gm, self.gd)
        for k, obst in enumerate(self.obstacles):
            self.gd.oMg[self.n_robot + k] = obst.pose

    def all(self, q: np.ndarray) -> np.ndarray:
        self.update(q)
        pin.computeDistances(self.gm, self.gd)
        return np.array([r.min_distance for r in self.gd.distanceResults])

    def some(self, index: np.ndarray) -> np.ndarray:
        """Distances of the pairs ``index`` at the placements of the last :meth:`update`."""
        return np.array([pin.computeDistance(self.gm, self.gd, int(k)).min_distance for k in index])


class TrueGeometryCheck:
    """Minimum distance over robot–obstacle and SRDF self pairs on the triangle meshes.

    Parameters
    ----------
    hull_robot, mesh_robot:
        The same URDF loaded with ``collision="convex"`` and ``collision="mesh"`` (same SRDF).
    scene:
        The obstacles (their current poses are read at every call).
    threshold:
        Keyword-only: pairs closer than this on the hulls are measured on the meshes (m).
    """

    def __init__(self, hull_robot: Any, mesh_robot: Any, scene: Any, *, threshold: float = THRESHOLD) -> None:
        if len(hull_robot.collision_model.geometryObjects) != len(mesh_robot.collision_model.geometryObjects):
            raise ValueError("hull_robot and mesh_robot must be the same robot (different collision geometry counts)")
        self.hull = _Model(hull_robot, scene, None)
        self.mesh = _Model(mesh_robot, scene, self.hull.pairs)
        self.threshold = float(threshold)

    @property
    def pairs(self) -> list[tuple[int, int]]:
        """Checked geometry pairs (robot geometry index, robot or obstacle geometry index)."""
        return self.hull.pairs

    def label(self, k: int) -> str:
        """``"link_a | link_b"`` (or ``"link | obstacle"``) of pair ``k``."""
        names = []
        for g in self.hull.pairs[k]:
            if g < self.hull.n_robot:
                names.append(self.hull.robot.geometry_link(g))
            else:
                names.append(self.hull.obstacles[g - self.hull.n_robot].name)
        return " | ".join(names)

    def distances(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(hull distances, true distances) of every pair; true = hull where hull ≥ threshold."""
        hull = self.hull.all(q)
        true = hull.copy()
        near = np.flatnonzero(hull < self.threshold)
        if near.size:
            self.mesh.update(q)
            true[near] = self.mesh.some(near)
        return hull, true

    def min_distance(self, q: np.ndarray) -> float:
        """True-geometry minimum distance (exact below the threshold, a lower bound above)."""
        _, true = self.distances(q)
        return float(true.min()) if true.size else float("inf")

    def phantom_self_pairs(self, *qs: np.ndarray, clearance: float = 0.0) -> list[tuple[str, str]]:
        """Self pairs closer than ``clearance`` on the hulls but not on the meshes at one of ``qs``.

        These are contacts the hull model invents (a concave link's hull over its neighbour).
        Returned as link-name pairs.
        """
        out: set[tuple[str, str]] = set()
        for q in qs:
            hull, true = self.distances(q)
            for k in np.flatnonzero((hull < clearance) & (true > clearance)):
                i, j = self.hull.pairs[k]
                if i < self.hull.n_robot and j < self.hull.n_robot:
                    a, b = self.hull.robot.geometry_link(i), self.hull.robot.geometry_link(j)
                    out.add((min(a, b), max(a, b)))
        return sorted(out)

    def true_by_label(self, q: np.ndarray) -> dict[tuple[str, str], float]:
        """True-geometry distance per (link, link-or-obstacle) pair at q (the minimum over its geometries)."""
        _, true = self.distances(q)
        out: dict[tuple[str, str], float] = {}
        for k, d in enumerate(true):
            a, b = self.label(k).split(" | ")
            key = (min(a, b), max(a, b))
            out[key] = min(out.get(key, np.inf), float(d))
        return out

    def phantoms_of(self, field: Any, *qs: np.ndarray, clearance: float = 0.0) -> list[dict[str, Any]]:
        """Pairs of another model (``field``: a DistanceField) closer than ``clearance`` where the meshes are not.

        One record per (pair, q index): ``{"pair": (a, b), "q": k, "model": d_field, "true": d_mesh}``;
        pairs are named by link (a decomposed link's parts share its name) or obstacle.
        """
        robot = field.robot
        n = len(robot.collision_model.geometryObjects)
        gm = field.geometry_model
        names = [
            robot.geometry_link(g) if g < n else gm.geometryObjects[g].name for g in range(len(gm.geometryObjects))
        ]
        out: list[dict[str, Any]] = []
        for k, q in enumerate(qs):
            d = field.pair_distances(q)
            close = np.flatnonzero(d < clearance)
            if not close.size:
                continue
            true = self.true_by_label(q)
            best: dict[tuple[str, str], float] = {}
            for p in close:
                i, j = (int(g) for g in field.pairs.pair_geoms[p])
                key = (min(names[i], names[j]), max(names[i], names[j]))
                best[key] = min(best.get(key, np.inf), float(d[p]))
            for key, dm in sorted(best.items()):
                t = true.get(key, np.inf)
                if t > clearance:
                    out.append({"pair": key, "q": k, "model": dm, "true": t})
        return out
