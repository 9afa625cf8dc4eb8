"""The link graph of a robot: which link pairs are joined, directly or through links without geometry.

Shared by :meth:`~ccbf_manip.robot.Robot.self_collision_pairs` and the collision-matrix
generator (:mod:`ccbf_manip.collision_matrix`), so that ``inspect`` and ``srdf`` agree on the
pairs they call ``Adjacent``.
"""

from __future__ import annotations

from collections.abc import Iterable
from typing import Any

import pinocchio as pin
from lxml import etree

__all__ = ["adjacent_link_pairs"]


def _link_edges(robot: Any) -> list[tuple[str, str]]:
    """(parent link, child link) of every URDF joint (fixed ones included, locked or not)."""
    if robot.report is not None and robot.report.xml:
        root = etree.fromstring(robot.report.xml.encode())
        edges = []
        for j in root.findall("joint"):
            p, c = j.find("parent"), j.find("child")
            if p is not None and c is not None:
                edges.append((p.get("link"), c.get("link")))
        return edges
    # no URDF text: Pinocchio's frame tree (BODY → joint frame → parent BODY)
    model = robot.model
    edges = []
    for f in model.frames:
        if f.type != pin.FrameType.BODY:
            continue
        jf = model.frames[f.parentFrame]
        parent = model.frames[jf.parentFrame]
        if parent.type == pin.FrameType.BODY and parent.name != f.name:
            edges.append((parent.name, f.name))
    return edges


def _adjacent_pairs(edges: Iterable[tuple[str, str]], with_geometry: set[str]) -> set[frozenset[str]]:
    """Link pairs joined by a joint, directly or through links without collision geometry.

    Each link with geometry is paired with its nearest ancestor that has geometry (the links
    in between, joined by fixed or moving joints, carry none). MoveIt's connection graph
    goes further and also joins the *siblings* around a link without geometry; that would
    make the five drones of ``drones5`` (chains hanging from the geometry-less ``world``)
    "adjacent" to each other, so siblings are left to the sampling here.
    """
    parent = {c: p for p, c in edges}
    out: set[frozenset[str]] = set()
    for link in with_geometry:
        up = parent.get(link)
        while up is not None and up not in with_geometry:
            up = parent.get(up)
        if up is not None:
            out.add(frozenset((link, up)))
    return out


def adjacent_link_pairs(robot: Any) -> set[frozenset[str]]:
    """The link pairs :func:`compute_collision_matrix` calls ``Adjacent`` (cached on the robot)."""
    cached = robot.__dict__.get("_adjacent_link_pairs")
    if cached is None:
        n = len(robot.collision_model.geometryObjects)
        links = {robot.geometry_link(i) for i in range(n)}
        cached = robot.__dict__["_adjacent_link_pairs"] = _adjacent_pairs(_link_edges(robot), links)
    return cached
