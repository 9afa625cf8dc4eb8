"""ccbf_manip: CCBF-QP (circulation control barrier function) safety filters for URDF robots.

Data flows one way: robot + scene → distance field → controller → simulation/viewer.

>>> import ccbf_manip as cm
>>> robot = cm.load_robot("planar_4dof")
"""

from .combine import combine, load_cell
from .control import (
    ApproachSpeed,
    AutoCirculation,
    CCBFController,
    CirculationPolicy,
    FilterInfo,
    FixedOmega,
    LinearAlpha,
    LinearBeta,
    Status,
)
from .exceptions import CCBFError, ConfigurationError, PerformanceWarning
from .field import DistanceField, Evaluation, softmin
from .io import scene_file as _scene_file  # noqa: F401  installs the readers of Scene.from_dict / Scene.from_file
from .io.moveit import MotionRequest, load_motion_request, load_moveit_scene
from .nominal import GoalPotential, PathFollower
from .omega import check_omega, default_omega, omega_from_pairs, random_omega
from .registry import robot_names
from .robot import Robot, RobotLoadError, load_robot
from .scene import Box, Capsule, ConvexMesh, Cylinder, PointCloud, Scene, Sphere
from .sensors import DepthCamera, SelfFilter, self_filter
from .simulate import Trajectory, simulate
from .terms.callable import CustomTerm
from .terms.term import Term

__version__ = "0.2.0"


def __getattr__(name: str):
    """Lazy ``ccbf_manip.Viewer`` (keeps meshcat out of the package import)."""
    if name == "Viewer":
        from .viewer import Viewer

        return Viewer
    raise AttributeError(f"module 'ccbf_manip' has no attribute {name!r}")


__all__ = [
    "ApproachSpeed",
    "AutoCirculation",
    "Box",
    "CCBFController",
    "CCBFError",
    "Capsule",
    "CirculationPolicy",
    "ConfigurationError",
    "ConvexMesh",
    "CustomTerm",
    "Cylinder",
    "DepthCamera",
    "DistanceField",
    "Evaluation",
    "FilterInfo",
    "FixedOmega",
    "GoalPotential",
    "LinearAlpha",
    "LinearBeta",
    "MotionRequest",
    "PathFollower",
    "PerformanceWarning",
    "PointCloud",
    "Robot",
    "RobotLoadError",
    "Scene",
    "SelfFilter",
    "Sphere",
    "Status",
    "Term",
    "Trajectory",
    "Viewer",
    "check_omega",
    "combine",
    "default_omega",
    "load_cell",
    "load_motion_request",
    "load_moveit_scene",
    "load_robot",
    "omega_from_pairs",
    "random_omega",
    "robot_names",
    "self_filter",
    "simulate",
    "softmin",
]
