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

__all__ = ["adjacent_link_pairs", "self_collision_pairs"]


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
        held = set(getattr(robot, "attached", {}))  # attached objects are not links of the graph
        gos = robot.collision_model.geometryObjects
        links = {robot.geometry_link(i) for i in range(len(gos)) if gos[i].name not in held}
        cached = robot.__dict__["_adjacent_link_pairs"] = _adjacent_pairs(_link_edges(robot), links)
    return cached


def self_collision_pairs(robot: Any) -> list[tuple[int, int]]:
    """Candidate self-collision pairs of collision geometries (:meth:`Robot.self_collision_pairs`).

    All pairs of geometries on different joints, minus those on adjacent joints (parent/child in
    the kinematic tree, which touch at their shared joint), minus the link pairs joined through
    links without geometry (``ccbf-manip srdf``'s Adjacent) and minus the SRDF-disabled link
    pairs. Adjacency only counts within one robot of a combined model (``robot.groups``: link →
    robot prefix; two arms' links are never adjacent). Attached objects (``robot.attached``) pair
    with every link except their touch links and the geometries on their own joint
    (:mod:`ccbf_manip.attach`).
    """
    gos = robot.collision_model.geometryObjects
    parents = robot.model.parents
    held = getattr(robot, "attached", {})
    groups = getattr(robot, "groups", {})
    links = [robot.geometry_link(i) for i in range(len(gos))]
    # the links `ccbf-manip srdf` calls Adjacent (joined through links without geometry) too,
    # so that `inspect` and `srdf` agree on which pairs are checked
    adjacent = adjacent_link_pairs(robot)
    pairs = []
    for i in range(len(gos)):
        for j in range(i + 1, len(gos)):
            ji, jj = gos[i].parentJoint, gos[j].parentJoint
            if ji == jj:
                continue
            a, b = held.get(gos[i].name), held.get(gos[j].name)
            if a is not None or b is not None:
                partner, holder = (links[j], a) if b is None else (links[i], b) if a is None else ("", None)
                if holder is not None and partner in holder.touch_links:
                    continue
                pairs.append((i, j))
                continue
            one_robot = groups.get(links[i]) == groups.get(links[j])
            if one_robot and (parents[ji] == jj or parents[jj] == ji):
                continue
            key = frozenset((links[i], links[j]))
            if key in robot.disabled_pairs or (one_robot and key in adjacent):
                continue
            pairs.append((i, j))
    return pairs
