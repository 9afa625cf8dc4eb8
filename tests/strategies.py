"""Hypothesis strategies and helpers for the hardening / property tests.

* :func:`serial_chain_urdf` writes a random serial-chain URDF (revolute, continuous or
  prismatic joints about arbitrary axes, one primitive collision shape per link:
  box, cylinder, sphere, or a *capsule* built from a cylinder and two end spheres —
  Pinocchio's URDF parser has no ``<capsule>`` element, it silently drops it, so
  :mod:`ccbf_manip.urdf_check` refuses the tag);
* :func:`chain_specs` / :func:`obstacle_specs` are hypothesis strategies for those;
* :func:`load_urdf_text` loads URDF text through the public :func:`load_robot`;
* :func:`point_robot_urdf` is an n-DoF prismatic "point" robot (no geometry), used with
  custom terms to get a configuration-space obstacle in any dimension.
"""

from __future__ import annotations

import math
import os
import tempfile
from dataclasses import dataclass

import numpy as np
from contract.fd import central_differences
from hypothesis import strategies as st

import ccbf_manip as cm

__all__ = [
    "ChainSpec",
    "LinkSpec",
    "chain_specs",
    "fd_jacobian",
    "load_urdf_text",
    "make_obstacles",
    "obstacle_specs",
    "point_robot_urdf",
    "serial_chain_urdf",
    "unit_vectors",
]

_INERTIAL = (
    '<inertial><mass value="0.1"/><inertia ixx="1e-4" iyy="1e-4" izz="1e-4" ixy="0" ixz="0" iyz="0"/></inertial>'
)


@dataclass(frozen=True)
class LinkSpec:
    """One joint + link of a serial chain."""

    joint: str  # "revolute" | "continuous" | "prismatic"
    axis: tuple[float, float, float]
    length: float  # offset of the next joint along the link's x axis
    shape: str  # "box" | "cylinder" | "sphere" | "capsule"
    size: float  # thickness / radius of the link geometry
    rpy: tuple[float, float, float]  # fixed rotation of the joint frame


@dataclass(frozen=True)
class ChainSpec:
    links: tuple[LinkSpec, ...]

    @property
    def n(self) -> int:
        return len(self.links)


def _fmt(v) -> str:
    return " ".join(f"{float(x):.9g}" for x in v)


def _collision(link: LinkSpec) -> str:
    """Collision elements of a link: the shape spans the link from 0 to ``length`` in x."""
    L, s = link.length, link.size
    mid = f'<origin xyz="{L / 2:.9g} 0 0" rpy="0 {math.pi / 2:.9g} 0"/>'  # z axis -> x axis
    if link.shape == "box":
        return f'<collision><origin xyz="{L / 2:.9g} 0 0"/><geometry><box size="{L:.9g} {2 * s:.9g} {2 * s:.9g}"/></geometry></collision>'
    if link.shape == "cylinder":
        return f'<collision>{mid}<geometry><cylinder radius="{s:.9g}" length="{L:.9g}"/></geometry></collision>'
    if link.shape == "sphere":
        return f'<collision><origin xyz="{L:.9g} 0 0"/><geometry><sphere radius="{s:.9g}"/></geometry></collision>'
    if link.shape == "capsule":  # cylinder + two end spheres (URDF has no capsule)
        return (
            f'<collision>{mid}<geometry><cylinder radius="{s:.9g}" length="{L:.9g}"/></geometry></collision>'
            f'<collision><origin xyz="0 0 0"/><geometry><sphere radius="{s:.9g}"/></geometry></collision>'
            f'<collision><origin xyz="{L:.9g} 0 0"/><geometry><sphere radius="{s:.9g}"/></geometry></collision>'
        )
    raise ValueError(link.shape)


def serial_chain_urdf(spec: ChainSpec, *, name: str = "chain") -> str:
    """URDF text of a serial chain ``base -> l1 -> ... -> ln``."""
    parts = [f'<?xml version="1.0"?>\n<robot name="{name}">', '<link name="base"/>']
    parent, offset = "base", 0.0
    for k, link in enumerate(spec.links, start=1):
        parts.append(f'<link name="l{k}">{_INERTIAL}{_collision(link)}</link>')
        limit = ""
        if link.joint == "revolute":
            limit = '<limit lower="-2.5" upper="2.5" velocity="1.5" effort="10"/>'
        elif link.joint == "prismatic":
            limit = '<limit lower="-0.5" upper="0.5" velocity="1.0" effort="10"/>'
        else:
            limit = '<limit velocity="1.5" effort="10"/>'
        parts.append(
            f'<joint name="j{k}" type="{link.joint}"><parent link="{parent}"/><child link="l{k}"/>'
            f'<origin xyz="{offset:.9g} 0 0" rpy="{_fmt(link.rpy)}"/><axis xyz="{_fmt(link.axis)}"/>{limit}</joint>'
        )
        parent, offset = f"l{k}", link.length
    parts.append("</robot>")
    return "\n".join(parts)


def point_robot_urdf(n: int, *, velocity: float = 1.0, limit: float = 10.0, sphere: float | None = None) -> str:
    """n prismatic joints (axes cycling x, y, z): q is a point in R^n.

    No geometry, unless ``sphere`` gives the radius of a collision sphere on the last link
    (its centre is then at (q0, q1, q2) for n = 3).
    """
    axes = ("1 0 0", "0 1 0", "0 0 1")
    parts = [f'<?xml version="1.0"?>\n<robot name="point_{n}">', '<link name="base"/>']
    parent = "base"
    for k in range(n):
        geom = ""
        if sphere is not None and k == n - 1:
            geom = f'<collision><geometry><sphere radius="{sphere:.9g}"/></geometry></collision>'
        parts.append(f'<link name="p{k}">{_INERTIAL}{geom}</link>')
        parts.append(
            f'<joint name="x{k}" type="prismatic"><parent link="{parent}"/><child link="p{k}"/>'
            f'<axis xyz="{axes[k % 3]}"/><limit lower="-{limit}" upper="{limit}" velocity="{velocity}" effort="1"/></joint>'
        )
        parent = f"p{k}"
    parts.append("</robot>")
    return "\n".join(parts)


def load_urdf_text(text: str, **kwargs) -> cm.Robot:
    """Write URDF text to a temporary file and load it with :func:`ccbf_manip.load_robot`."""
    fd, path = tempfile.mkstemp(suffix=".urdf", prefix="ccbf_hyp_")
    try:
        with os.fdopen(fd, "w") as fh:
            fh.write(text)
        return cm.load_robot(path, **kwargs)
    finally:
        os.unlink(path)


# ------------------------------------------------------------------ strategies
def unit_vectors() -> st.SearchStrategy[tuple[float, float, float]]:
    """Unit 3-vectors (joint axes), away from the zero vector."""
    comp = st.floats(-1.0, 1.0, allow_nan=False)

    def normalise(v):
        r = math.sqrt(sum(x * x for x in v))
        return (0.0, 0.0, 1.0) if r < 0.2 else tuple(x / r for x in v)

    return st.tuples(comp, comp, comp).map(normalise)


_angles = st.floats(-math.pi, math.pi, allow_nan=False)

links = st.builds(
    LinkSpec,
    joint=st.sampled_from(["revolute", "revolute", "continuous", "prismatic"]),
    axis=unit_vectors(),
    length=st.floats(0.1, 0.5),
    shape=st.sampled_from(["box", "cylinder", "sphere", "capsule"]),
    size=st.floats(0.02, 0.06),
    rpy=st.tuples(_angles, _angles, _angles),
)


def chain_specs(min_n: int = 2, max_n: int = 9) -> st.SearchStrategy[ChainSpec]:
    """Random serial chains with ``min_n ... max_n`` joints."""
    return st.lists(links, min_size=min_n, max_size=max_n).map(lambda ls: ChainSpec(tuple(ls)))


_coord = st.floats(-1.2, 1.2, allow_nan=False)
_position = st.tuples(_coord, _coord, _coord)
_rpy = st.tuples(_angles, _angles, _angles)


@st.composite
def obstacle_specs(draw, *, max_count: int = 3, kinds=("sphere", "box", "cylinder", "capsule", "mesh")):
    """A list of ``(kind, position, rpy, params)`` obstacle descriptions."""
    count = draw(st.integers(1, max_count))
    out = []
    for _ in range(count):
        kind = draw(st.sampled_from(list(kinds)))
        pos, rpy = draw(_position), draw(_rpy)
        if kind == "sphere":
            params = (draw(st.floats(0.05, 0.3)),)
        elif kind == "box":
            params = tuple(draw(st.floats(0.05, 0.5)) for _ in range(3))
        elif kind in ("cylinder", "capsule"):
            params = (draw(st.floats(0.05, 0.25)), draw(st.floats(0.05, 0.5)))
        else:  # random convex point cloud
            seed = draw(st.integers(0, 2**31 - 1))
            params = (seed, draw(st.floats(0.1, 0.4)))
        out.append((kind, pos, rpy, params))
    return out


def make_obstacles(specs) -> cm.Scene:
    """Build a :class:`ccbf_manip.Scene` from :func:`obstacle_specs` output."""
    scene = cm.Scene()
    for k, (kind, pos, rpy, params) in enumerate(specs):
        pose = {"position": list(pos), "rpy": list(rpy)}
        name = f"{kind}{k}"
        if kind == "sphere":
            obs = cm.Sphere(name, params[0], pose=pose)
        elif kind == "box":
            obs = cm.Box(name, params, pose=pose)
        elif kind == "cylinder":
            obs = cm.Cylinder(name, *params, pose=pose)
        elif kind == "capsule":
            obs = cm.Capsule(name, *params, pose=pose)
        else:
            rng = np.random.default_rng(params[0])
            pts = rng.standard_normal((12, 3))
            pts = params[1] * pts / np.linalg.norm(pts, axis=1, keepdims=True)
            obs = cm.ConvexMesh.from_points(name, pts, pose=pose)
        scene.add(obs)
    return scene


# ------------------------------------------------------------------ finite differences
def fd_jacobian(fun, model, q: np.ndarray, eps: float) -> np.ndarray:
    """Central finite differences of ``fun(q) -> (m,)`` in the tangent space (m × nv)."""
    return central_differences(fun, q, eps, model)
