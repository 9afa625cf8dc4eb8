"""Registry of robots loadable by name.

Two sources:

* ``example-robot-data`` (the PyPI wheel ships only data under
  ``cmeel.prefix/share/example-robot-data/robots`` and no Python loader): the
  fixed-base arms below, located with :mod:`importlib.metadata`. Mesh URIs are
  ``package://example-robot-data/robots/...``, so the package directory passed to
  Pinocchio is ``.../cmeel.prefix/share``.
* our own ``robots/`` directory (the paper's point robot, planar arm and drones),
  shipped as package data ``ccbf_manip/robots`` so that it also works after a
  non-editable install.
"""

from __future__ import annotations

import importlib.metadata
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

__all__ = [
    "CellPart",
    "CellSpec",
    "RobotSpec",
    "cell_names",
    "cell_spec",
    "erd_share_dir",
    "is_cell",
    "is_registered",
    "own_robots_dir",
    "resolve_paths",
    "robot_names",
    "robot_spec",
]


@dataclass(frozen=True)
class RobotSpec:
    """How to load one registered robot.

    Attributes:
        urdf, srdf:
            Paths relative to the source root (example-robot-data ``robots/`` or ours).
        source:
            ``"example-robot-data"`` or ``"ccbf_manip"``.
        locked_joints:
            Joints locked by default (grippers), for arm work.
        srdf_strict:
            False where the SRDF was written for a bigger robot than the URDF.
        srdf_source:
            Where ``srdf`` lives when not in ``source``: ``"ccbf_manip"`` for the collision
            matrices we generated (``robots/srdf/``, ``ccbf-manip srdf``) for example-robot-data robots.
        description:
            One line for ``ccbf-manip robots``.
    """

    urdf: str
    srdf: str | None = None
    source: str = "example-robot-data"
    locked_joints: tuple[str, ...] = ()
    srdf_strict: bool = True
    description: str = ""
    srdf_source: str | None = None
    extra: dict[str, Any] = field(default_factory=dict)


_ERD = "example-robot-data"
_SPECS: dict[str, RobotSpec] = {
    "panda": RobotSpec(
        "panda_description/urdf/panda.urdf",
        "panda_description/srdf/panda.srdf",
        locked_joints=("panda_finger_joint1", "panda_finger_joint2"),
        description="Franka Panda, 7-DoF arm (fingers locked), collision meshes as convex hulls",
    ),
    "panda_collision": RobotSpec(
        "panda_description/urdf/panda_collision.urdf",
        "panda_description/srdf/panda.srdf",
        locked_joints=("panda_finger_joint1", "panda_finger_joint2"),
        description="Franka Panda, 7-DoF, primitive (sphere/cylinder) collision model",
    ),
    "ur3": RobotSpec(
        "ur_description/urdf/ur3_robot.urdf",
        "srdf/ur3.srdf",
        srdf_source="ccbf_manip",
        description="Universal Robots UR3, 6-DoF",
    ),
    "ur5": RobotSpec(
        "ur_description/urdf/ur5_robot.urdf", "ur_description/srdf/ur5.srdf", description="Universal Robots UR5, 6-DoF"
    ),
    "ur10": RobotSpec(
        "ur_description/urdf/ur10_robot.urdf",
        "srdf/ur10.srdf",
        srdf_source="ccbf_manip",
        description="Universal Robots UR10, 6-DoF",
    ),
    "kinova": RobotSpec(
        "kinova_description/robots/kinova.urdf",
        "kinova_description/srdf/kinova.srdf",
        description="Kinova Jaco2 j2s6s200, 6-DoF (three continuous joints)",
    ),
    "z1": RobotSpec(
        "z1_description/urdf/z1.urdf",
        "srdf/z1.srdf",
        srdf_source="ccbf_manip",
        locked_joints=("jointGripper",),
        description="Unitree Z1, 6-DoF (gripper locked)",
    ),
    "so100": RobotSpec(
        "so_arm_description/urdf/so100.urdf",
        "srdf/so100.srdf",
        srdf_source="ccbf_manip",
        description="SO-100 arm, 6-DoF incl. gripper (Pinocchio cannot lock it: link and joint are both 'gripper')",
    ),
    "so101": RobotSpec(
        "so_arm_description/urdf/so101.urdf",
        "srdf/so101.srdf",
        srdf_source="ccbf_manip",
        locked_joints=("gripper",),
        description="SO-101 arm, 5-DoF (gripper locked)",
    ),
    "xarm7": RobotSpec(
        "xarm_description/urdf/xarm7.urdf", "xarm_description/srdf/xarm7.srdf", description="UFactory xArm7, 7-DoF"
    ),
    "talos_left_arm": RobotSpec(
        "talos_data/robots/talos_left_arm.urdf",
        "talos_data/srdf/talos.srdf",
        locked_joints=("gripper_left_joint",),
        srdf_strict=False,
        description="TALOS left arm, 6-DoF (gripper locked; full-robot SRDF filtered)",
    ),
    "point_2d": RobotSpec(
        "point_2d.urdf", source="ccbf_manip", description="Planar point robot (paper Fig. 1), 2 prismatic joints"
    ),
    "planar_4dof": RobotSpec("planar_4dof.urdf", source="ccbf_manip", description="4-DoF planar arm (paper Sec. V-A)"),
    "drones5": RobotSpec(
        "drones5.urdf",
        "srdf/drones5.srdf",
        source="ccbf_manip",
        description="Five point drones in 3-D (paper Sec. V-B), n = 15",
    ),
}


@dataclass(frozen=True)
class CellPart:
    """One robot of a cell: a registry name, its name prefix and its base pose (metres, radians)."""

    robot: str
    prefix: str
    position: tuple[float, float, float] = (0.0, 0.0, 0.0)
    rpy: tuple[float, float, float] = (0.0, 0.0, 0.0)


@dataclass(frozen=True)
class CellSpec:
    """Several registered robots in one model (:func:`ccbf_manip.combine.load_cell`)."""

    parts: tuple[CellPart, ...]
    description: str = ""


_CELLS: dict[str, CellSpec] = {
    "dual_panda": CellSpec(
        (CellPart("panda", "left_", (0.0, 0.45, 0.0)), CellPart("panda", "right_", (0.0, -0.45, 0.0))),
        description="Two Franka Pandas side by side, 0.9 m apart (n = 14)",
    ),
    "dual_ur5": CellSpec(
        (
            CellPart("ur5", "left_", (0.0, 0.5, 0.0)),
            CellPart("ur5", "right_", (0.0, -0.5, 0.0), (0.0, 0.0, 3.141592653589793)),
        ),
        description="Two UR5 facing each other across a shared workspace, 1.0 m apart (n = 12)",
    ),
}


def cell_names() -> list[str]:
    """Names of the registered cells (several robots in one model), sorted."""
    return sorted(_CELLS)


def is_cell(name: str) -> bool:
    """True when ``name`` is a registered cell."""
    return name in _CELLS


def cell_spec(name: str) -> CellSpec:
    """The :class:`CellSpec` of ``name``; KeyError listing the known cells."""
    try:
        return _CELLS[name]
    except KeyError:
        raise KeyError(f"unknown cell '{name}'. Known cells: {', '.join(cell_names())}") from None


def erd_share_dir() -> Path:
    """The ``cmeel.prefix/share`` directory of the installed example-robot-data wheel."""
    try:
        dist = importlib.metadata.distribution(_ERD)
    except importlib.metadata.PackageNotFoundError:
        raise FileNotFoundError("example-robot-data is not installed: pip install example-robot-data") from None
    share = Path(str(dist.locate_file("cmeel.prefix/share")))
    if not (share / _ERD / "robots").is_dir():
        raise FileNotFoundError(f"example-robot-data is installed but {share / _ERD / 'robots'} is missing")
    return share


def own_robots_dir() -> Path:
    """Our ``robots/`` directory: package data when installed, the repo folder otherwise."""
    here = Path(__file__).resolve().parent
    for cand in (here / "robots", here.parent / "robots"):
        if (cand / "point_2d.urdf").is_file():
            return cand
    raise FileNotFoundError(f"ccbf_manip robots directory not found next to {here}")


def robot_names() -> list[str]:
    """All registered names, sorted."""
    return sorted(_SPECS)


def is_registered(name: str) -> bool:
    """True when ``name`` is a registry name."""
    return name in _SPECS


def robot_spec(name: str) -> RobotSpec:
    """The :class:`RobotSpec` of ``name``; KeyError listing the known names."""
    try:
        return _SPECS[name]
    except KeyError:
        raise KeyError(f"unknown robot '{name}'. Known robots: {', '.join(robot_names())}") from None


def resolve_paths(name: str) -> tuple[Path, Path | None, tuple[Path, ...]]:
    """(URDF path, SRDF path or None, package_dirs) of a registered robot."""
    spec = robot_spec(name)
    if spec.source == _ERD:
        share = erd_share_dir()
        root = share / _ERD / "robots"
        pkgs: tuple[Path, ...] = (share,)
    else:
        root = own_robots_dir()
        pkgs = (root,)
    srdf_root = own_robots_dir() if spec.srdf_source == "ccbf_manip" else root
    return root / spec.urdf, (srdf_root / spec.srdf if spec.srdf else None), pkgs
