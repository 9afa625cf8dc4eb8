"""Robots: a Pinocchio kinematic model with its collision geometry.

:func:`load_robot` accepts any URDF path (or a registry name, see
:mod:`ccbf_manip.registry`). The URDF is first checked by
:func:`ccbf_manip.urdf_check.check_urdf` (yourdfpy validation, safe XML, mesh
resolution), then built by Pinocchio. Optional: an SRDF (disabled self-collision
pairs, named reference postures), locked joints (a reduced model, e.g. panda's
fingers) and the collision geometry treatment (meshes → convex hulls by default,
since Coal's distance on convex hulls is fast and its normals are smooth).

Honest models:

* ``base="fixed"`` (the default) bolts the URDF's root link to the world, as Pinocchio's
  ``buildModelFromUrdf`` does; ``"free"`` adds a free-flyer root joint
  (``pin.JointModelFreeFlyer``: nq = 7 + joints, nv = 6 + joints, the base pose as
  (x, y, z, quaternion)), ``"planar"`` a planar one (``pin.JointModelPlanar``: x, y, yaw as
  (cos, sin), nv = 3 + joints). A URDF does not say whether its robot is meant to float
  (legged robots and humanoids usually are), so nothing is guessed: choose ``base``.
* ``<mimic>`` joints are Pinocchio mimic joints (``buildModelFromXML(..., mimic=True)``):
  they have no configuration or velocity of their own, so nv counts only independent
  joints. ``Robot.mimic_joints`` lists them.
"""

from __future__ import annotations

import warnings
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

import coal
import numpy as np
import pinocchio as pin

from . import registry
from .attach import AttachedObject
from .attach import attach as attach_object
from .attach import detach as detach_object
from .configuration import MANIFOLD_TOLERANCE, ManifoldBlocks, as_finite_vector, check_manifold, manifold_blocks
from .grippers import expand_locks, gripper_joints
from .links import self_collision_pairs
from .posture import clear_of_self_contact, neutral_in_limits
from .urdf_check import RobotLoadError, UrdfReport, check_urdf, normalize_package_dirs, parse_srdf

__all__ = [
    "MANIFOLD_TOLERANCE",
    "ManifoldBlocks",
    "Robot",
    "RobotLoadError",
    "SelfCollisionWarning",
    "check_manifold",
    "load_robot",
    "manifold_blocks",
    "pairs_in_collision",
]

CollisionMode = Literal["convex", "mesh", "decomposed"]
BaseMode = Literal["fixed", "free", "planar"]
GripperMode = Literal["locked", "free"]
_ROOT_JOINTS = {"free": pin.JointModelFreeFlyer, "planar": pin.JointModelPlanar}


class SelfCollisionWarning(UserWarning):
    """Self-collision pairs are in collision at the reference posture q0."""


@dataclass
class Robot:
    """A fixed-base (or any) robot: Pinocchio model, geometry, limits and postures.

    Attributes:
        name:
            Robot name (registry name or the URDF's ``<robot name>``).
        model:
            The Pinocchio model (reduced if joints were locked).
        collision_model, visual_model:
            Pinocchio geometry models (collision meshes replaced by convex hulls when
            ``collision="convex"``).
        q0:
            Reference configuration: the SRDF posture named ``posture`` (or the first one),
            else the neutral configuration moved into the joint limits and, with an SRDF, clear
            of self-contact (:mod:`ccbf_manip.posture`).
        postures:
            Named SRDF postures as configuration vectors of the (reduced) model.
        disabled_pairs:
            Link-name pairs whose self-collision is disabled (SRDF).
        report:
            What the URDF check found (meshes, yourdfpy warnings).
        base:
            ``"fixed"``, ``"free"`` (free-flyer root joint ``root_joint``) or ``"planar"``.
        mimic_joints:
            Mimic joint name → (mimicked joint, multiplier, offset): q_mimic = k·q + offset.
        attached:
            Held objects by name (:meth:`attach`); their geometry is robot geometry.
        groups:
            Link → robot prefix in a combined model (:func:`ccbf_manip.combine.combine`), else empty.
        geometry_version:
            Bumped by :meth:`attach` and :meth:`detach`; collision terms rebuild when it changes.
    """

    name: str
    model: pin.Model
    collision_model: pin.GeometryModel
    visual_model: pin.GeometryModel
    q0: np.ndarray
    postures: dict[str, np.ndarray] = field(default_factory=dict)
    disabled_pairs: set[frozenset[str]] = field(default_factory=set)
    locked_joints: tuple[str, ...] = ()
    urdf_path: str | None = None
    srdf_path: str | None = None
    package_dirs: tuple[str, ...] = ()
    report: UrdfReport | None = None
    srdf_unknown_links: list[str] = field(default_factory=list)
    base: str = "fixed"
    mimic_joints: dict[str, tuple[str, float, float]] = field(default_factory=dict)
    attached: dict[str, AttachedObject] = field(default_factory=dict)
    groups: dict[str, str] = field(default_factory=dict)
    geometry_version: int = field(default=0, compare=False)
    _manifold: tuple[pin.Model, ManifoldBlocks] | None = field(default=None, init=False, repr=False, compare=False)

    @property
    def nq(self) -> int:
        """Size of a configuration vector."""
        return self.model.nq

    @property
    def nv(self) -> int:
        """Size of a velocity vector (the dimension n of the paper)."""
        return self.model.nv

    @property
    def joint_names(self) -> list[str]:
        """Names of the movable joints (universe excluded)."""
        return list(self.model.names)[1:]

    @property
    def lower(self) -> np.ndarray:
        """Lower position limits (size nq)."""
        return np.asarray(self.model.lowerPositionLimit, dtype=float).copy()

    @property
    def upper(self) -> np.ndarray:
        """Upper position limits (size nq)."""
        return np.asarray(self.model.upperPositionLimit, dtype=float).copy()

    @property
    def velocity_limit(self) -> np.ndarray:
        """URDF velocity limits (size nv); ``inf`` where the URDF gives none (0)."""
        v = np.asarray(self.model.velocityLimit, dtype=float).copy()
        v[~(v > 0)] = np.inf
        return v

    def geometry_link(self, index: int) -> str:
        """Name of the link (frame) carrying collision geometry ``index``."""
        go = self.collision_model.geometryObjects[index]
        return self.model.frames[go.parentFrame].name

    def self_collision_pairs(self) -> list[tuple[int, int]]:
        """Candidate self-collision pairs of collision geometries (:func:`ccbf_manip.links.self_collision_pairs`).

        All pairs of geometries on different joints, minus adjacent links and SRDF-disabled pairs;
        attached objects pair with every link but their touch links.
        """
        return self_collision_pairs(self)

    def attach(self, obstacle: Any, frame: str, **options: Any) -> AttachedObject:
        """Hold ``obstacle`` on ``frame``: it becomes robot geometry (:func:`ccbf_manip.attach.attach`)."""
        return attach_object(self, obstacle, frame, **options)

    def detach(self, name: str, *, q: np.ndarray | None = None) -> Any:
        """Release a held object; returns it as an obstacle at its world pose at ``q`` (:func:`~ccbf_manip.attach.detach`)."""
        return detach_object(self, name, q=q)

    def integrate(self, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        """Q ⊕ v (``pinocchio.integrate``): the configuration after moving with velocity v for 1 s.

        Raises :class:`~ccbf_manip.exceptions.ConfigurationError` (a ValueError) naming ``q``
        or ``v`` when its size is not nq or nv.
        """
        q = self.check_configuration(q)
        v = as_finite_vector(v, self.nv, name="v", owner=" (nv) for robot '{}'", robot=self.name)
        return pin.integrate(self.model, q, v)

    def random_configuration(self, rng: np.random.Generator | None = None) -> np.ndarray:
        """Uniform random configuration inside finite joint limits."""
        rng = np.random.default_rng(rng)
        lo, hi = self.lower, self.upper
        q = pin.neutral(self.model).copy()
        for j in range(1, self.model.njoints):
            idx, nq_j = self.model.idx_qs[j], self.model.nqs[j]
            if nq_j == 1:
                a, b = lo[idx], hi[idx]
                if not (np.isfinite(a) and np.isfinite(b)):
                    a, b = -np.pi, np.pi
                q[idx] = rng.uniform(a, b)
            elif nq_j == 2:  # continuous joint: (cos, sin)
                th = rng.uniform(-np.pi, np.pi)
                q[idx : idx + 2] = np.cos(th), np.sin(th)
        return q

    def check_configuration(self, q: np.ndarray, *, name: str = "q") -> np.ndarray:
        """Return ``q`` as a float vector, or raise ValueError naming the problem."""
        return as_finite_vector(q, self.nq, name=name, owner=" for robot '{}'", robot=self.name)

    def check_manifold(self, q: np.ndarray, *, name: str = "q") -> np.ndarray:
        """``q`` (a float vector of size nq) on the configuration manifold, or raise.

        The unit-norm blocks (continuous joints' (cos θ, sin θ), quaternions) must have norm 1 to
        1e-6; a smaller error is normalised away on a copy (:func:`check_manifold`).

        Raises:
            ConfigurationError: A block is off the unit sphere by more than 1e-6, naming the joint.
        """
        cached = self._manifold
        if cached is None or cached[0] is not self.model:
            cached = self._manifold = (self.model, manifold_blocks(self.model))
        return check_manifold(q, cached[1], name=name)


def _convexify(geom_model: pin.GeometryModel) -> None:
    """Replace every BVH mesh by its convex hull (Coal ``buildConvexHull``, qhull).

    Not ``buildConvexRepresentation``: that wraps the *original* (non-convex) triangles
    as a ``coal.Convex``, on which GJK's hill-climbing support search stops at local
    maxima, so distances were wrong by up to centimetres (UR5) and depended on the
    previous query through the distance functor's cached support hint.
    """
    for go in geom_model.geometryObjects:
        g = go.geometry
        if isinstance(g, coal.BVHModelBase):
            g.buildConvexHull(True, "Qt")
            go.geometry = g.convex


def _posture_vector(model: pin.Model, joints: dict[str, list[float]], base: np.ndarray) -> np.ndarray:
    q = base.copy()
    for jname, values in joints.items():
        if not model.existJointName(jname):
            continue
        j = model.getJointId(jname)
        idx, nq_j = model.idx_qs[j], model.nqs[j]
        if len(values) == nq_j:
            q[idx : idx + nq_j] = values
            lo, hi = model.lowerPositionLimit[idx], model.upperPositionLimit[idx]
            if nq_j == 1 and model.joints[j].shortname().startswith("JointModelR") and not lo <= q[idx] <= hi:
                # SRDF angle given modulo 2π (kinova: -1.5707 for limits [0.33, 5.95])
                wrapped = q[idx] + 2 * np.pi * np.ceil((lo - q[idx]) / (2 * np.pi))
                if lo <= wrapped <= hi:
                    q[idx] = wrapped
        elif nq_j == 2 and len(values) == 1:  # continuous joint given as an angle
            q[idx : idx + 2] = np.cos(values[0]), np.sin(values[0])
    return q


def load_robot(
    name_or_urdf: str | Path,
    *,
    srdf: str | Path | None = None,
    package_dirs: str | Path | Iterable[str | Path] = (),
    locked_joints: Sequence[str] | dict[str, float] | None = None,
    collision: CollisionMode = "convex",
    posture: str | None = None,
    srdf_strict: bool = True,
    name: str | None = None,
    base: BaseMode = "fixed",
    mimic: bool = True,
    grippers: GripperMode | None = None,
) -> Robot:
    """Load a robot from a URDF file or a registry name.

    Args:
        name_or_urdf:
            A registry name (see :func:`ccbf_manip.registry.robot_names`) or a path to a URDF.
        srdf:
            SRDF file: disabled self-collision pairs and named postures (``q0``).
        name:
            The robot's name (default: the registry name or the URDF's ``<robot name>``).
        package_dirs:
            Directories where ``package://NAME/...`` mesh URIs resolve (``DIR/NAME/...``); a
            single string or Path is one directory, ``~`` is expanded.
        locked_joints:
            Joint names to lock (a reduced model is built), or a mapping name → value. Locked
            at the SRDF posture value when no value is given, else at 0 (clipped to limits).
        collision:
            ``"convex"`` (default) replaces collision meshes by their convex hulls;
            ``"mesh"`` keeps the triangle meshes (slower, non-smooth normals); ``"decomposed"``
            replaces each mesh by the convex hulls of its CoACD parts (:mod:`ccbf_manip.decompose`:
            no phantom contacts from covered hollows; needs the ``[decompose]`` extra; cached).
        posture:
            Name of the SRDF posture used as ``q0`` (default: ``"default"`` or the first).
        srdf_strict:
            Raise on SRDF entries that name links the robot does not have.
        base:
            ``"fixed"`` (default: the root link is the world), ``"free"`` (free-flyer root
            joint: nv = 6 + joints) or ``"planar"`` (planar root joint: nv = 3 + joints). The
            base's configuration starts at the identity (the origin) in ``q0``.
        mimic:
            Load ``<mimic>`` joints as Pinocchio mimic joints (default); ``False`` makes them
            independent joints (the old behaviour).
        grippers:
            ``"locked"`` (the default for a URDF) also locks the gripper joints
            (:func:`~ccbf_manip.grippers.gripper_joints`: mimic groups, short prismatic leaf joints,
            leaf joints named finger/gripper/jaw/claw) at their q0 value, so that a gripper's
            velocity limit, range and always-close pairs do not break the filter's defaults;
            ``"free"`` keeps them movable. A registry name locks what its entry lists (``None``).
            Locking a driving joint locks its mimic joints too; locking only a mimic joint raises.
    """
    key = str(name_or_urdf)
    if registry.is_registered(key):
        spec = registry.robot_spec(key)
        urdf, srdf_default, pkgs_default = registry.resolve_paths(key)
        return load_robot(
            urdf,
            srdf=srdf if srdf is not None else srdf_default,
            package_dirs=tuple(pkgs_default) + normalize_package_dirs(package_dirs),
            locked_joints=spec.locked_joints if locked_joints is None else locked_joints,
            collision=collision,
            posture=posture,
            srdf_strict=spec.srdf_strict,
            name=key,
            base=base,
            mimic=mimic,
            grippers="free" if grippers is None else grippers,
        )
    if registry.is_cell(key):
        raise RobotLoadError(f"'{key}' is a cell of several robots: load it with ccbf_manip.load_cell('{key}')")
    path = Path(name_or_urdf)
    if not path.suffix and not path.exists():
        raise RobotLoadError(
            f"unknown robot '{key}': not a registered name and not a file. "
            f"Known robots: {', '.join(registry.robot_names())}"
        )
    if collision not in ("convex", "mesh", "decomposed"):
        raise ValueError(f"collision must be 'convex', 'mesh' or 'decomposed', got {collision!r}")
    if base not in ("fixed", "free", "planar"):
        raise ValueError(f"base must be 'fixed', 'free' or 'planar', got {base!r}")
    if grippers not in (None, "locked", "free"):
        raise ValueError(f"grippers must be 'locked' or 'free', got {grippers!r}")
    pkgs = tuple(str(p) for p in normalize_package_dirs(package_dirs))
    report = check_urdf(path, package_dirs=pkgs)
    try:
        full = _build_model(report.xml, base=base, mimic=mimic)
        cmodel = pin.buildGeomFromUrdfString(full, report.xml, pin.COLLISION, package_dirs=list(pkgs))
        vmodel = pin.buildGeomFromUrdfString(full, report.xml, pin.VISUAL, package_dirs=list(pkgs))
    except Exception as exc:  # Pinocchio's own parse errors
        raise RobotLoadError(f"Pinocchio could not build URDF {path}: {exc}") from None
    link_names = [f.name for f in full.frames]
    info = parse_srdf(srdf, link_names=link_names, strict=srdf_strict) if srdf else None
    postures_full = {}
    base_full = neutral_in_limits(full)
    if info:
        postures_full = {k: _posture_vector(full, v, base_full) for k, v in info.postures.items()}
    with_grippers = _with_grippers(full, locked_joints) if grippers != "free" else locked_joints
    try:
        model, cmodel, vmodel, locked = _lock(full, cmodel, vmodel, with_grippers, postures_full, posture, base_full)
    except RobotLoadError as exc:
        if with_grippers is locked_joints:
            raise
        # e.g. a joint and a link both named "gripper": Pinocchio cannot reduce the model
        warnings.warn(
            f"could not lock the gripper joints {sorted(set(with_grippers or ()) - set(locked_joints or ()))} ({exc}); "
            "they stay free. Pass grippers='free' to silence this, or locked_joints to choose",
            stacklevel=2,
        )
        model, cmodel, vmodel, locked = _lock(full, cmodel, vmodel, locked_joints, postures_full, posture, base_full)
    if collision == "convex":
        _convexify(cmodel)
    elif collision == "decomposed":
        from .decompose import decompose_geometry_model

        cmodel = decompose_geometry_model(cmodel)
    postures = {k: _reduce_q(full, model, v) for k, v in postures_full.items()}
    q0 = _pick_posture(postures, posture, neutral_in_limits(model), key)
    robot = Robot(
        name=name or report.robot_name or path.stem,
        model=model,
        collision_model=cmodel,
        visual_model=vmodel,
        q0=q0,
        postures=postures,
        disabled_pairs=info.disabled_pairs if info else set(),
        locked_joints=locked,
        urdf_path=str(path),
        srdf_path=str(srdf) if srdf else None,
        package_dirs=pkgs,
        report=report,
        srdf_unknown_links=info.unknown_links if info else [],
        base=base,
        mimic_joints=_mimic_joints(model),
    )
    if srdf and posture is None and not postures:  # neutral q0: moved clear of self-contact (posture.py)
        robot.q0 = clear_of_self_contact(model, cmodel, robot.self_collision_pairs(), robot.q0)
    # one computeCollisions at q0 over the self pairs: 0.8 ms of panda's 0.5 s load, 1.4 ms of so101's 2.9 s
    via_registry = bool(name) and registry.is_registered(str(name))  # then called from load_robot(NAME): one more frame
    warn_if_q0_in_collision(robot, source=str(name) if via_registry else key, stacklevel=4 if via_registry else 3)
    return robot


def _build_model(xml: str, *, base: str, mimic: bool) -> pin.Model:
    """Pinocchio model of ``xml`` with the root joint of ``base`` (none when fixed).

    Pinocchio only builds a mimic joint whose mimicked joint comes earlier in its joint
    order (urdfdom visits sibling joints by name): romeo's finger joints mimic a later
    joint and are refused ("The parent joint of the mimic joint is not in the kinematic
    tree"). Then the mimic joints are loaded as independent joints, with a warning.
    """
    args = (xml,) if base == "fixed" else (xml, _ROOT_JOINTS[base]())
    if not mimic or "<mimic" not in xml:
        return pin.buildModelFromXML(*args)
    try:
        return pin.buildModelFromXML(*args, mimic=True)
    except ValueError as exc:
        model = pin.buildModelFromXML(*args)
        warnings.warn(
            f"Pinocchio could not load the URDF's mimic joints ({exc}); they are independent joints "
            f"(nv = {model.nv}). Pass mimic=False to silence this.",
            stacklevel=3,
        )
        return model


def _mimic_joints(model: pin.Model) -> dict[str, tuple[str, float, float]]:
    """Mimic joint name → (mimicked joint name, multiplier, offset)."""
    out = {}
    for a, b in zip(model.mimicking_joints, model.mimicked_joints, strict=True):
        jm = model.joints[a].extract()
        out[model.names[a]] = (model.names[b], float(jm.scaling), float(jm.offset))
    return out


def _pick_posture(postures: dict[str, np.ndarray], posture: str | None, fallback: np.ndarray, key: str) -> np.ndarray:
    if posture is not None:
        if posture not in postures:
            raise RobotLoadError(f"robot '{key}' has no posture '{posture}'; known postures: {sorted(postures)}")
        return postures[posture].copy()
    if "default" in postures:
        return postures["default"].copy()
    if postures:
        return next(iter(postures.values())).copy()
    return fallback


def _with_grippers(full: pin.Model, locked_joints):
    """``locked_joints`` plus the gripper joints not already in it."""
    extra = [n for n in gripper_joints(full) if not (locked_joints and n in locked_joints)]
    if not extra:
        return locked_joints
    if isinstance(locked_joints, dict):
        return {**locked_joints, **dict.fromkeys(extra)}
    return [*(locked_joints or ()), *extra]


def _lock(full, cmodel, vmodel, locked_joints, postures_full, posture, base_full):
    if not locked_joints:
        return full, cmodel, vmodel, ()
    values = dict(locked_joints) if isinstance(locked_joints, dict) else {n: None for n in locked_joints}
    unknown = [n for n in values if not full.existJointName(n)]
    if unknown:
        raise RobotLoadError(
            f"locked_joints names unknown joint(s) {unknown}; the robot's joints are {list(full.names)[1:]}"
        )
    values = {n: values.get(n) for n in expand_locks(full, values)}  # a driving joint locks its mimics
    ref = _pick_posture(postures_full, posture if posture in postures_full else None, base_full, "")
    ids = []
    for n, v in values.items():
        j = full.getJointId(n)
        ids.append(j)
        if v is not None and full.nqs[j] > 0:  # a mimic joint has no q of its own
            idx = full.idx_qs[j]
            ref[idx] = float(v)
    try:
        model, (cm, vm) = pin.buildReducedModel(full, [cmodel, vmodel], ids, ref)
    except Exception as exc:
        raise RobotLoadError(f"Pinocchio could not lock joints {list(values)}: {exc}") from None
    return model, cm, vm, tuple(values)


def _reduce_q(full: pin.Model, reduced: pin.Model, q_full: np.ndarray) -> np.ndarray:
    if reduced is full:
        return q_full.copy()
    q = pin.neutral(reduced).copy()
    for j in range(1, reduced.njoints):
        jf = full.getJointId(reduced.names[j])
        q[reduced.idx_qs[j] : reduced.idx_qs[j] + reduced.nqs[j]] = q_full[
            full.idx_qs[jf] : full.idx_qs[jf] + full.nqs[jf]
        ]
    return q


# ------------------------------------------------------------ self-collision at q0


def pair_geometry_data(
    robot: Robot, pairs: Sequence[tuple[int, int]], *, contact: bool = False
) -> tuple[pin.GeometryModel, pin.GeometryData]:
    """A copy of the collision model with only ``pairs`` active, one contact per pair."""
    gm = robot.collision_model.copy()
    gm.removeAllCollisionPairs()
    for i, j in pairs:
        gm.addCollisionPair(pin.CollisionPair(i, j))
    gd = pin.GeometryData(gm)
    for req in gd.collisionRequests:
        req.num_max_contacts = 1
        req.enable_contact = contact
    return gm, gd


def collide_pairs(robot: Robot, gm, gd, data, q: np.ndarray, count: int) -> np.ndarray:
    """Coal's boolean collision test of every active pair of ``gm`` at q."""
    pin.computeCollisions(robot.model, data, gm, gd, q, False)
    return np.fromiter((r.isCollision() for r in gd.collisionResults), dtype=bool, count=count)


def pairs_in_collision(robot: Robot, q: np.ndarray | None = None) -> list[tuple[str, str, float]]:
    """Self-collision candidate pairs (:meth:`Robot.self_collision_pairs`) in collision at ``q``.

    One :func:`pinocchio.computeCollisions` call (``q`` defaults to ``robot.q0``).

    Returns:
        list of (link1, link2, depth):
            Link pairs (once each, sorted) with the largest penetration depth Coal reports
            over their geometry pairs (metres, ≥ 0; NaN if Coal gives no contact).
    """
    q = robot.check_configuration(robot.q0 if q is None else q, name="q")
    pairs = robot.self_collision_pairs()
    if not pairs:
        return []
    gm, gd = pair_geometry_data(robot, pairs, contact=True)
    hit = collide_pairs(robot, gm, gd, robot.model.createData(), q, len(pairs))
    found: dict[tuple[str, str], float] = {}
    for k in map(int, np.flatnonzero(hit)):
        i, j = pairs[k]
        a, b = sorted((robot.geometry_link(i), robot.geometry_link(j)))
        res = gd.collisionResults[k]
        depth = float(abs(res.getContact(0).penetration_depth)) if res.numContacts() else float("nan")
        prev = found.get((a, b))
        found[(a, b)] = depth if prev is None or not depth <= prev else prev
    return [(a, b, d) for (a, b), d in sorted(found.items())]


def warn_if_q0_in_collision(robot: Robot, *, source: str, stacklevel: int = 3) -> None:
    """Warn (:class:`SelfCollisionWarning`) when self-collision pairs collide at ``robot.q0``.

    ``source`` is the robot as the user named it (registry name or URDF path), used in the
    suggested ``ccbf-manip srdf`` command.
    """
    hits = pairs_in_collision(robot)
    if not hits:
        return
    shown = ", ".join(f"{a}–{b} ({d * 1e3:.1f} mm)" if np.isfinite(d) else f"{a}–{b}" for a, b, d in hits[:8])
    more = f" and {len(hits) - 8} more" if len(hits) > 8 else ""
    given = f"the SRDF {robot.srdf_path} leaves" if robot.srdf_path else "no SRDF was given, so"
    fix = f"ccbf-manip srdf {source} -o {robot.name}.srdf" + (f" --srdf {robot.srdf_path}" if robot.srdf_path else "")
    if source == robot.urdf_path:  # not a registry name: the options load_robot was given
        fix += "".join(f" --package-dir {d}" for d in robot.package_dirs)
        fix += "".join(f" --lock {j}" for j in robot.locked_joints)
    warnings.warn(
        f"robot '{robot.name}': {given} {len(hits)} self-collision link pair(s) in collision at q0: "
        f"{shown}{more}. With self_collision=True, D(q0) < 0. Generate a collision matrix with: {fix} "
        f"(then load_robot(..., srdf='{robot.name}.srdf'))",
        SelfCollisionWarning,
        stacklevel=stacklevel,
    )
