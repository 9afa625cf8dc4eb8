r"""Obstacle scenes: primitive and convex-mesh obstacles placed in the world.

* :mod:`.poses` -- :func:`as_se3` (every accepted pose form, validated), conversions.
* :mod:`.shapes` -- :class:`Obstacle` and the shapes; each owns its parameters, its file
  schema, its Coal geometry and its drawing data (a new shape is one class there).
* :mod:`.cloud` -- :class:`PointCloud`, sensed points as voxel spheres (certified lower bound).
* :mod:`.scene` -- :class:`Scene`, the container with version counters for cached consumers.

Scene files and dicts are read by :mod:`ccbf_manip.io.scene_file`.
"""

from __future__ import annotations

from ..exceptions import ObstacleError, SceneFormatError
from .cloud import PointCloud
from .geometry import DrawingSpec
from .poses import QUATERNION_TOL, ROTATION_TOL, as_se3, pose_to_dict, se3_to_transform
from .scene import Scene
from .shapes import OBSTACLE_TYPES, Box, Capsule, Cone, ConvexMesh, Cylinder, Obstacle, Sphere

__all__ = [
    "OBSTACLE_TYPES",
    "QUATERNION_TOL",
    "ROTATION_TOL",
    "Box",
    "Capsule",
    "Cone",
    "ConvexMesh",
    "Cylinder",
    "DrawingSpec",
    "Obstacle",
    "ObstacleError",
    "PointCloud",
    "Scene",
    "SceneFormatError",
    "Sphere",
    "as_se3",
    "pose_to_dict",
    "se3_to_transform",
]
