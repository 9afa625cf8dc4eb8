"""The pair set of a collision-pair term: its geometry model, its pairs and their per-pair data."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any

import numpy as np
import pinocchio as pin

from . import exclusion, invariance, refine, scaling
from ._common import ExcludedPair

__all__ = ["PairSet", "mimic_map", "support_masks"]


def support_masks(model: pin.Model) -> np.ndarray:
    """masks[j, k] = 1 when velocity k moves joint j (k is in j's support); row 0 = universe.

    The columns are Pinocchio's *extended* velocities (``model.nvExtended``, one block per
    joint including mimic joints; equal to nv without mimic joints), the columns of ``data.J``.
    """
    masks = np.zeros((model.njoints, model.nvExtended))
    for j in range(1, model.njoints):
        for s in model.supports[j][1:]:
            masks[j, model.idx_vExtendeds[s] : model.idx_vExtendeds[s] + model.nvExtendeds[s]] = 1.0
    return masks


def mimic_map(model: pin.Model) -> np.ndarray | None:
    """E (nvExtended × nv, 0/1) with J = J_ext E, or ``None`` when the model has no mimic joint.

    A mimic joint's extended column of ``data.J`` already carries its multiplier (measured:
    the finite-difference test in tests/terms/test_collision.py); E adds it to the column of the
    mimicked joint's velocity (``model.idx_vs`` of a mimic joint is its mimicked joint's).
    """
    if model.nvExtended == model.nv and not len(model.mimicking_joints):
        return None
    E = np.zeros((model.nvExtended, model.nv))
    for j in range(1, model.njoints):
        for c in range(model.nvExtendeds[j]):
            E[model.idx_vExtendeds[j] + c, model.idx_vs[j] + c] = 1.0
    return E


class PairSet:
    """Robot geometries × obstacles (and self pairs), minus the excluded ones, in one geometry model.

    Robot–obstacle pairs come first (geometry 1 on the robot, geometry 2 the obstacle), then
    self pairs. Immutable once built; a scene whose obstacles are replaced gets a new one.

    Args:
        robot: The robot (its collision model is copied).
        scene: Obstacles (``None``: none).
        self_collision: Add the robot's self-collision pairs.
        robot_geometries: Indices or names of the robot geometries to use (``None``: all).
        keeps_fixed_pairs: Whether an obstacle keeps its pairs that cannot move (see exclusion).
        self_pair_scale: Scale the always-close self pairs (:mod:`.scaling`); ``False``: every factor 1.
        plateau_lift: Lift the plateau pairs' F near their peak (:mod:`.scaling`); ``False``: no lift.
        masks: Support masks of the robot model (:func:`support_masks`).
        tolerance: Coal's GJK tolerance, for the report of the excluded pairs.
        epa_tolerance: Coal's EPA tolerance, likewise.
    """

    def __init__(
        self,
        robot: Any,
        scene: Any,
        *,
        self_collision: bool,
        robot_geometries: Sequence[int | str] | None,
        keeps_fixed_pairs: Callable[[Any], bool],
        masks: np.ndarray,
        tolerance: float,
        epa_tolerance: float,
        self_pair_scale: bool = True,
        plateau_lift: bool = True,
    ) -> None:
        gm = robot.collision_model.copy()
        gm.removeAllCollisionPairs()  # Coal results are indexed by *our* pairs (appendModel adds its own)
        self.robot_ids = _select_geometries(robot, robot_geometries)
        #: obstacle name → geometry id, in the order of :attr:`pair_obstacle`'s indices
        self.obstacle_ids: dict[str, int] = {}
        keep: set[int] = set()
        # point clouds are the rows of their own term (cloud.py), not Coal pairs here
        obstacles = [o for o in (list(scene) if scene is not None else []) if o.kind != "points"]
        for obs in obstacles:
            go = pin.GeometryObject(obs.name, 0, 0, pin.SE3(obs.pose), obs.geometry())
            self.obstacle_ids[obs.name] = oid = gm.addGeometryObject(go)
            if keeps_fixed_pairs(obs):
                keep.add(oid)
        self.obstacle_names = list(self.obstacle_ids)
        candidates = [(i, oid) for i in self.robot_ids for oid in self.obstacle_ids.values()]
        if self_collision:
            sel = set(self.robot_ids)
            candidates += [(i, j) for i, j in robot.self_collision_pairs() if i in sel and j in sel]
        gos = gm.geometryObjects
        joints = np.array([[gos[i].parentJoint, gos[j].parentJoint] for i, j in candidates], dtype=int).reshape(-1, 2)
        support = exclusion.relative_support(masks, joints)
        kept, pairs, fixed = exclusion.split_pairs(candidates, support, keep)
        # moving pairs whose distance no joint can change (invariance.py): out of D too; pairs
        # of obstacles that move in time or keep their fixed pairs are not tested
        moving = {self.obstacle_ids[o.name] for o in obstacles if np.any(o.velocity)}
        test = kept & np.array([j not in keep and j not in moving for _, j in candidates], dtype=bool)
        constant, constant_report = invariance.constant_pairs(
            robot, gm, candidates, test, set(self.obstacle_ids.values()), tolerance=tolerance
        )
        kept = kept & ~constant
        pairs = [p for p, k in zip(candidates, kept, strict=True) if k]
        #: obstacles with pairs left out as invariant: re-tested when they move (CollisionPairs.sync)
        self.invariant_obstacles = {gos[j].name for (_, j), c in zip(candidates, constant, strict=True) if c} & set(
            self.obstacle_ids
        )
        #: pairs left out of D (constant distance), with their distance at robot.q0
        self.excluded: list[ExcludedPair] = (
            exclusion.report(robot, gm, fixed, tolerance=tolerance, epa_tolerance=epa_tolerance) + constant_report
        )
        for i, j in pairs:
            gm.addCollisionPair(pin.CollisionPair(i, j))
        self.geometry_model = gm
        self.pairs = pairs
        self.pair_geoms = np.array(pairs, dtype=int).reshape(-1, 2)
        self.pair_joints = joints[kept]
        self.labels = [f"{gos[i].name} | {gos[j].name}" for i, j in pairs]
        #: s_b − s_a per pair (P × nvExtended)
        self.pair_masks = np.ascontiguousarray(support[kept], dtype=float)
        #: pairs whose witnesses are refined exactly (a cylinder: see refine.py)
        self.refined = np.array([refine.refinable(gos[i].geometry, gos[j].geometry) for i, j in pairs], dtype=bool)
        self.any_refined = bool(self.refined.any())
        #: per pair: index of its obstacle in :attr:`obstacle_names`, −1 for self pairs
        index = {gid: k for k, gid in enumerate(self.obstacle_ids.values())}
        self.pair_obstacle = np.array([index.get(j, -1) for _, j in pairs], dtype=int)
        #: per-pair factor on F (:mod:`.scaling`; always-close self pairs), ``None`` when all are 1
        self.pair_scale: np.ndarray | None = None
        own = [k for k, (_, j) in enumerate(pairs) if j not in index]
        if self_pair_scale and own:
            scale = np.ones(len(pairs))
            scale[own] = scaling.self_pair_scales(robot, gm, [pairs[k] for k in own])
            if np.any(scale != 1.0):
                self.pair_scale = scale
        #: per-pair lift a_i and peak m_i of the plateau pairs (:mod:`.scaling`), ``None`` when none has one
        self.pair_lift: np.ndarray | None = None
        self.pair_peak: np.ndarray | None = None
        #: static obstacles with a lifted pair: the lifts are dropped when they move (CollisionPairs.sync)
        self.lifted_obstacles: set[str] = set()
        if plateau_lift and pairs:
            self._lift_plateaus(robot, gm, own, moving, keep)

    def _lift_plateaus(
        self, robot: Any, gm: pin.GeometryModel, own: list[int], moving: set[int], keep: set[int]
    ) -> None:
        """Find the plateau pairs (self pairs; static obstacles' pairs near the world) and their lifts."""
        n = len(self.pairs)
        plateau, peak = np.zeros(n, dtype=bool), np.ones(n)
        if own:
            plateau[own], peak[own] = scaling.self_pair_plateaus(robot, gm, [self.pairs[k] for k in own])
        joints = np.count_nonzero(self.pair_masks, axis=1)
        near = [
            k for k, (_, j) in enumerate(self.pairs)
            if self.pair_obstacle[k] >= 0 and j not in moving and j not in keep and joints[k] <= scaling.PLATEAU_MAX_JOINTS
        ]  # fmt: skip
        if near:
            plateau[near], peak[near] = scaling.obstacle_plateaus(robot, gm, [self.pairs[k] for k in near])
        factor = self.pair_scale if self.pair_scale is not None else np.ones(n)
        lift = scaling.plateau_lifts(plateau, np.where(plateau, peak, 1.0), factor)
        if np.any(lift > 0):
            self.pair_lift, self.pair_peak = lift, np.where(lift > 0, peak, 1.0)
            self.lifted_obstacles = {self.obstacle_names[int(o)] for o in self.pair_obstacle[lift > 0] if o >= 0}


def _select_geometries(robot: Any, selection: Sequence[int | str] | None) -> list[int]:
    gos = robot.collision_model.geometryObjects
    if selection is None:
        return list(range(len(gos)))
    names = [g.name for g in gos]
    out = []
    for s in selection:
        if isinstance(s, str):
            if s not in names:
                raise ValueError(f"robot_geometries: unknown geometry '{s}'; known: {names}")
            out.append(names.index(s))
        else:
            out.append(int(s))
    return out
