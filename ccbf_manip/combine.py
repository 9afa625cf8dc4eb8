"""Several robots in one model: one Pinocchio model, one collision model, one filter over all joints.

:func:`combine` prefixes every joint, frame (link) and geometry name of each robot with its prefix,
appends the robots one after the other to an empty model at their base placements
(:func:`pinocchio.appendModel`, for the kinematic, collision and visual models) and merges what
the robots know about themselves: the SRDF-disabled link pairs (prefixed), the SRDF postures that
every robot names, locked and mimic joints. ``Robot.groups`` maps each link to its robot's prefix;
two robots' links are never *adjacent*, so every inter-robot geometry pair is a self-collision
candidate (docs/attach.md). The joint vector is the robots' joint vectors one after the other,
so Ω and the odd-n fallback act over the combined joint set like over any robot.

Cells by name (:func:`load_cell`, ``load_cell("dual_panda")``) are registry data
(:func:`ccbf_manip.registry.cell_spec`).
"""

from __future__ import annotations

import warnings
from collections.abc import Sequence
from typing import Any

import numpy as np
import pinocchio as pin

from . import registry
from .links import adjacent_link_pairs
from .robot import Robot, load_robot, warn_if_q0_in_collision
from .scene.poses import as_se3

__all__ = ["combine", "default_prefixes", "load_cell"]


def default_prefixes(robots: Sequence[Any]) -> list[str]:
    """``"<name>_"`` per robot, ``"<name><k>_"`` when names repeat (two pandas: panda0_, panda1_)."""
    names = [r.name for r in robots]
    return [f"{n}{names[:k].count(n)}_" if names.count(n) > 1 else f"{n}_" for k, n in enumerate(names)]


def combine(
    *robots: Any,
    placements: Sequence[Any] | None = None,
    prefixes: Sequence[str] | None = None,
    name: str | None = None,
) -> Any:
    """One :class:`~ccbf_manip.robot.Robot` made of ``robots`` (two or more), each at its base placement.

    Args:
        robots: The robots (not modified). Attached objects come along as attached objects.
        placements: World pose of each robot's base (anything :func:`~ccbf_manip.scene.as_se3`
            accepts: ``[x, y, z]``, a 4×4 matrix, an SE3, ``{"position", "rpy"}``). Required:
            robots at one origin would overlap.
        prefixes: Name prefix of each robot (default :func:`default_prefixes`); must be distinct.
        name: The combined robot's name (default: the names joined by ``+``).

    Returns:
        The combined robot: ``nq``/``nv`` the sums, ``q0`` the robots' q0 one after the other,
        ``disabled_pairs`` the prefixed union, ``groups`` link → prefix.

    Raises:
        ValueError: Fewer than two robots, a missing/misshaped placement, or repeated prefixes.
    """
    if len(robots) < 2:
        raise ValueError(f"combine needs two or more robots, got {len(robots)}")
    if placements is None or len(placements) != len(robots):
        got = "none" if placements is None else len(placements)
        raise ValueError(
            f"combine: placements must give one base pose per robot ({len(robots)}), got {got}; "
            "robots at the same origin overlap"
        )
    prefixes = list(default_prefixes(robots) if prefixes is None else prefixes)
    if (
        len(prefixes) != len(robots)
        or len(set(prefixes)) != len(prefixes)
        or not all(isinstance(p, str) and p for p in prefixes)
    ):
        raise ValueError(f"combine: prefixes must be {len(robots)} distinct non-empty strings, got {prefixes!r}")
    poses = [as_se3(p, what=f"combine placements[{k}]") for k, p in enumerate(placements)]
    model, cmodel, vmodel = pin.Model(), pin.GeometryModel(), pin.GeometryModel()
    for robot, prefix, pose in zip(robots, prefixes, poses, strict=True):
        m, cm, vm = _prefixed(robot, prefix)
        model_c, cmodel = pin.appendModel(model, m, cmodel, cm, 0, pose)
        model, vmodel = pin.appendModel(model, m, vmodel, vm, 0, pose)
        assert model.nq == model_c.nq
    cmodel.removeAllCollisionPairs()  # appendModel pairs every geometry of A with every one of B
    model.name = name or "+".join(r.name for r in robots)
    groups = {f"{p}{f.name}": p for r, p in zip(robots, prefixes, strict=True) for f in r.model.frames[1:]}
    q0 = _stack(model, robots, prefixes, [r.q0 for r in robots])
    common = set.intersection(*(set(r.postures) for r in robots))
    postures = {k: _stack(model, robots, prefixes, [r.postures[k] for r in robots]) for k in sorted(common)}
    combined = Robot(
        name=model.name,
        model=model,
        collision_model=cmodel,
        visual_model=vmodel,
        q0=q0,
        postures=postures,
        disabled_pairs={
            frozenset(p + link for link in pair)
            for r, p in zip(robots, prefixes, strict=True)
            for pair in r.disabled_pairs
        },
        locked_joints=tuple(p + j for r, p in zip(robots, prefixes, strict=True) for j in r.locked_joints),
        package_dirs=tuple(dict.fromkeys(d for r in robots for d in r.package_dirs)),
        base="fixed" if all(r.base == "fixed" for r in robots) else "mixed",
        mimic_joints={
            p + j: (p + b, k, o)
            for r, p in zip(robots, prefixes, strict=True)
            for j, (b, k, o) in r.mimic_joints.items()
        },
        groups=groups,
    )
    combined.__dict__["_adjacent_link_pairs"] = _adjacent(robots, prefixes)
    for r, p in zip(robots, prefixes, strict=True):
        for rec in r.attached.values():
            combined.attached[p + rec.name] = type(rec)(
                p + rec.name, rec.obstacle, p + rec.frame, rec.pose, frozenset(p + t for t in rec.touch_links)
            )
    warn_if_q0_in_collision(combined, source=combined.name, stacklevel=3)
    return combined


def load_cell(name: str, **options: Any) -> Any:
    """The registered cell ``name`` (:func:`ccbf_manip.registry.cell_spec`): its robots loaded and combined.

    ``options`` go to every robot's :func:`~ccbf_manip.robot.load_robot` (e.g. ``collision``).
    """
    cell = registry.cell_spec(name)
    with warnings.catch_warnings():  # each arm alone is checked by its own entry
        warnings.simplefilter("ignore")
        robots = [load_robot(part.robot, **options) for part in cell.parts]
    return combine(
        *robots,
        placements=[{"position": list(p.position), "rpy": list(p.rpy)} for p in cell.parts],
        prefixes=[p.prefix for p in cell.parts],
        name=name,
    )


def _prefixed(robot: Any, prefix: str) -> tuple[pin.Model, pin.GeometryModel, pin.GeometryModel]:
    """Copies of the robot's models with every joint, frame and geometry name prefixed."""
    m = robot.model.copy()
    for j in range(1, m.njoints):
        m.names[j] = prefix + m.names[j]
    for k in range(1, m.nframes):  # frame 0 is the universe, which appendModel merges
        f = m.frames[k]
        f.name = prefix + f.name
        m.frames[k] = f
    out = []
    for gm in (robot.collision_model, robot.visual_model):
        g = gm.copy()
        for go in g.geometryObjects:
            go.name = prefix + go.name
        g.removeAllCollisionPairs()
        out.append(g)
    return m, out[0], out[1]


def _stack(
    model: pin.Model, robots: Sequence[Any], prefixes: Sequence[str], vectors: Sequence[np.ndarray]
) -> np.ndarray:
    """The combined configuration made of one configuration per robot (matched by joint name)."""
    q = pin.neutral(model).copy()
    for r, p, v in zip(robots, prefixes, vectors, strict=True):
        for j in range(1, r.model.njoints):
            jc = model.getJointId(p + r.model.names[j])
            n = r.model.nqs[j]
            q[model.idx_qs[jc] : model.idx_qs[jc] + n] = v[r.model.idx_qs[j] : r.model.idx_qs[j] + n]
    return q


def _adjacent(robots: Sequence[Any], prefixes: Sequence[str]) -> set[frozenset[str]]:
    """Each robot's own Adjacent link pairs (from its URDF's link graph), prefixed."""
    return {
        frozenset(p + link for link in pair)
        for r, p in zip(robots, prefixes, strict=True)
        for pair in adjacent_link_pairs(r)
    }
