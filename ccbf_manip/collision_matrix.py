"""Self-collision matrix: which link pairs to disable, the way MoveIt's Setup Assistant decides.

A link pair (two links that carry collision geometry) is disabled for one of four reasons,
checked in this order (MoveIt's ``computeDefaultCollisions``):

``Adjacent``
    The links are joined by a joint, directly or through links without collision geometry
    (e.g. panda's ``link7`` and ``hand`` through the empty ``link8``). They touch at the
    joint by construction. Unlike MoveIt, two *siblings* of a link without geometry are not
    adjacent (see :func:`_adjacent_pairs`); the sampling decides them.
``Default``
    In collision at the robot's reference posture q0.
``Always``
    In collision in at least ``always_fraction`` (default 0.95, MoveIt's
    ``min_collision_fraction``) of the random samples.
``Never``
    In collision in none of the random samples (MoveIt samples 10000 configurations).

Samples are uniform within the joint limits (continuous joints: uniform angle). A link pair
is in collision in a sample when any of its geometry pairs is (Coal's boolean collision
test through :func:`pinocchio.computeCollisions`, no distance needed). "Never" is a
statistical statement: a pair seen in collision in 1 of 10000 samples is kept, one that
collides only in a region no sample visited is disabled. That is MoveIt's trade-off too;
:attr:`CollisionMatrix.pairs` reports each pair's collision fraction so the rare ones can be
checked.

Measured on this machine (2 shared cores), 10000 samples: panda (17 geometries, 91 geometry
pairs) 0.8–1.2 s, ur10 (27 pairs) 0.5 s — so the default is MoveIt's 10000.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pinocchio as pin
from lxml import etree

from .links import _adjacent_pairs, _link_edges, adjacent_link_pairs
from .robot import Robot, SelfCollisionWarning, pairs_in_collision
from .robot import collide_pairs as _collide
from .robot import pair_geometry_data as _geometry_data
from .urdf_check import parse_xml

__all__ = [
    "REASONS",
    "CollisionMatrix",
    "LinkPair",
    "SelfCollisionWarning",
    "adjacent_link_pairs",
    "compute_collision_matrix",
    "pairs_in_collision",
    "sample_configurations",
]

#: Disable reasons, in the order they are decided (MoveIt's SRDF ``reason`` attribute values).
REASONS = ("Adjacent", "Default", "Always", "Never")


@dataclass(frozen=True)
class LinkPair:
    """One pair of links carrying collision geometry.

    Attributes:
        link1, link2:
            Link names (sorted).
        reason:
            One of :data:`REASONS`, or ``None`` when the pair stays enabled.
        fraction:
            Fraction of the samples in which the pair is in collision (NaN for adjacent pairs,
            which are not sampled).
        in_collision_at_q0:
            Whether the pair is in collision at q0.
        geometry_pairs:
            Number of geometry pairs between the two links.
    """

    link1: str
    link2: str
    reason: str | None
    fraction: float
    in_collision_at_q0: bool
    geometry_pairs: int

    @property
    def key(self) -> frozenset[str]:
        """The pair as the frozenset used by :attr:`ccbf_manip.robot.Robot.disabled_pairs`."""
        return frozenset((self.link1, self.link2))


@dataclass
class CollisionMatrix:
    """Result of :func:`compute_collision_matrix`.

    Attributes:
        robot_name:
            Written as the SRDF ``<robot name>``.
        pairs:
            Every link pair with geometry on both links, sorted by link names.
        samples, seed, always_fraction:
            The options used.
        q0:
            The reference posture the ``Default`` test used.
        seconds:
            Wall time of the whole computation.
        link_names:
            Every link of the robot (to filter a base SRDF written for a bigger robot).
    """

    robot_name: str
    pairs: list[LinkPair]
    samples: int
    seed: int | None
    always_fraction: float
    q0: np.ndarray
    seconds: float
    link_names: list[str] = field(default_factory=list)

    def disabled(self) -> dict[frozenset[str], str]:
        """Disabled link pairs → reason."""
        return {p.key: p.reason for p in self.pairs if p.reason is not None}

    def enabled(self) -> list[LinkPair]:
        """The pairs left for the distance field."""
        return [p for p in self.pairs if p.reason is None]

    def counts(self) -> dict[str, int]:
        """Number of pairs per reason, plus ``"enabled"`` and ``"total"``."""
        out = {r: 0 for r in REASONS}
        for p in self.pairs:
            if p.reason is not None:
                out[p.reason] += 1
        out["enabled"] = sum(p.reason is None for p in self.pairs)
        out["total"] = len(self.pairs)
        return out

    def to_srdf(self, *, base: str | Path | None = None) -> str:
        """The SRDF text: ``<disable_collisions link1 link2 reason>`` for every disabled pair.

        Args:
            base:
                An existing SRDF whose content (groups, ``group_state`` postures, its own
                ``disable_collisions``) is kept; pairs it already disables are not repeated.
                Its ``disable_collisions`` entries that name links this robot does not have
                (an SRDF written for a bigger robot) are dropped.
        """
        known = set(self.link_names) | {n for p in self.pairs for n in (p.link1, p.link2)}
        if base is not None:
            root = _parse_keeping_comments(base)
            root.attrib["name"] = root.get("name") or self.robot_name
            for c in list(root.iter(etree.Comment)):
                if (c.text or "").strip().startswith(_STAMP):
                    c.getparent().remove(c)
            present: set[frozenset[str]] = set()
            for el in list(root.iter("disable_collisions")):
                a, b = el.get("link1"), el.get("link2")
                if a not in known or b not in known:
                    el.getparent().remove(el)
                else:
                    present.add(frozenset((a, b)))
        else:
            root = etree.Element("robot", name=self.robot_name)
            present = set()
        stamp = etree.Comment(
            f" {_STAMP} {self.samples} samples, seed {self.seed}, "
            f"'Always' = in collision in >= {self.always_fraction:g} of the samples "
        )
        first = next(root.iter("disable_collisions"), None)
        if first is not None:
            first.addprevious(stamp)
        else:
            root.append(stamp)
        for p in self.pairs:
            if p.reason is not None and p.key not in present:
                etree.SubElement(root, "disable_collisions", link1=p.link1, link2=p.link2, reason=p.reason)
        etree.indent(root, space="  ")
        return '<?xml version="1.0"?>\n' + etree.tostring(root, encoding="unicode") + "\n"

    def write_srdf(self, path: str | Path, *, base: str | Path | None = None) -> Path:
        """Write :meth:`to_srdf` to ``path`` (parent directories created); return the path."""
        out = Path(path)
        out.parent.mkdir(parents=True, exist_ok=True)
        out.write_text(self.to_srdf(base=base))
        return out


_STAMP = "generated by ccbf-manip srdf:"


def _parse_keeping_comments(source: str | Path) -> etree._Element:
    """The SRDF root with its comments: vetted by :func:`parse_xml` (no entities), then re-read."""
    parse_xml(source, what="SRDF")
    text_given = isinstance(source, str) and source.lstrip().startswith("<")
    data = str(source).encode() if text_given else Path(source).read_bytes()
    parser = etree.XMLParser(resolve_entities=False, no_network=True, load_dtd=False, remove_comments=False)
    return etree.fromstring(data, parser)


# ------------------------------------------------------------------------------ links
# ------------------------------------------------------------------------------ sampling
def sample_configurations(model: pin.Model, count: int, rng: np.random.Generator) -> np.ndarray:
    """``count`` configurations drawn uniformly within the joint limits, shape (count, nq).

    1-DoF joints: uniform in [lower, upper] (in [−π, π] when a limit is infinite);
    continuous joints (cos θ, sin θ): θ uniform; spherical and free-flyer rotations: uniform
    unit quaternions (free-flyer and planar translations stay at 0: self-collision does not
    depend on them).
    """
    q = np.tile(pin.neutral(model), (count, 1))
    lo, hi = np.asarray(model.lowerPositionLimit), np.asarray(model.upperPositionLimit)
    for j in range(1, model.njoints):
        i, nq_j, kind = model.idx_qs[j], model.nqs[j], model.joints[j].shortname()
        if nq_j == 1:
            a, b = lo[i], hi[i]
            if not (np.isfinite(a) and np.isfinite(b)):
                a, b = -np.pi, np.pi
            q[:, i] = rng.uniform(a, b, count)
        elif nq_j == 2 or kind == "JointModelPlanar":  # (cos, sin) last
            th = rng.uniform(-np.pi, np.pi, count)
            q[:, i + nq_j - 2] = np.cos(th)
            q[:, i + nq_j - 1] = np.sin(th)
        elif kind in ("JointModelSpherical", "JointModelFreeFlyer"):
            quat = rng.normal(size=(count, 4))
            q[:, i + nq_j - 4 : i + nq_j] = quat / np.linalg.norm(quat, axis=1, keepdims=True)
    return q


def _geometry_link_pairs(robot: Robot) -> tuple[list[str], dict[frozenset[str], list[tuple[int, int]]]]:
    """Links with geometry, and link pair → geometry pairs (different links only)."""
    n = len(robot.collision_model.geometryObjects)
    link_of = [robot.geometry_link(i) for i in range(n)]
    out: dict[frozenset[str], list[tuple[int, int]]] = {}
    for i in range(n):
        for j in range(i + 1, n):
            if link_of[i] != link_of[j]:
                out.setdefault(frozenset((link_of[i], link_of[j])), []).append((i, j))
    return sorted(set(link_of)), out


# ------------------------------------------------------------------------------ main
def compute_collision_matrix(
    robot: Robot,
    *,
    samples: int = 10000,
    seed: int | None = 0,
    always_fraction: float = 0.95,
    q0: np.ndarray | None = None,
    progress: bool = False,
) -> CollisionMatrix:
    """Decide, for every link pair, whether self-collision checking is disabled and why.

    Args:
        robot:
            The robot as it will be used (locked joints stay locked: their links are sampled
            at their locked values).
        samples:
            Random configurations (MoveIt's default 10000; ~1 s for a 7-DoF arm here).
        seed:
            Seed of :func:`numpy.random.default_rng`; the same seed gives the same matrix.
        always_fraction:
            A pair in collision in at least this fraction of the samples is ``Always``
            (MoveIt's ``min_collision_fraction``, 0.95).
        q0:
            Reference posture for ``Default`` (default ``robot.q0``).
        progress:
            Show a tqdm progress bar over the samples.

    Returns:
        CollisionMatrix:
            Every link pair with its reason (or ``None``) and collision fraction.
    """
    if isinstance(samples, bool) or not isinstance(samples, (int, np.integer)) or samples < 1:
        raise ValueError(f"samples must be an integer >= 1, got {samples!r}")
    if not (0.0 < always_fraction <= 1.0):
        raise ValueError(f"always_fraction must be in (0, 1], got {always_fraction!r}")
    t0 = time.perf_counter()
    q_ref = robot.check_configuration(robot.q0 if q0 is None else q0, name="q0")
    links, geo = _geometry_link_pairs(robot)
    adjacent = _adjacent_pairs(_link_edges(robot), set(links))
    keys = sorted(geo, key=sorted)
    sampled = [k for k in keys if k not in adjacent]
    flat = [gp for k in sampled for gp in geo[k]]
    owner = np.array([s for s, k in enumerate(sampled) for _ in geo[k]], dtype=int)
    gm, gd = _geometry_data(robot, flat)
    data = robot.model.createData()
    at_q0 = np.zeros(len(sampled), dtype=bool)
    hits = np.zeros(len(sampled), dtype=np.int64)
    if flat:
        at_q0 = np.bincount(owner, weights=_collide(robot, gm, gd, data, q_ref, len(flat)), minlength=len(sampled)) > 0
        hits = _sample_hits(robot, gm, gd, data, owner, len(sampled), samples, seed, progress)
    frac = hits / samples
    out = []
    s_of = {k: s for s, k in enumerate(sampled)}
    for k in keys:
        a, b = sorted(k)
        if k in adjacent:
            out.append(LinkPair(a, b, "Adjacent", float("nan"), False, len(geo[k])))
            continue
        s = s_of[k]
        reason = (
            "Default" if at_q0[s] else "Always" if frac[s] >= always_fraction else "Never" if hits[s] == 0 else None
        )
        out.append(LinkPair(a, b, reason, float(frac[s]), bool(at_q0[s]), len(geo[k])))
    return CollisionMatrix(
        robot_name=(robot.report.robot_name if robot.report is not None else "") or robot.name,
        pairs=out,
        samples=int(samples),
        seed=seed,
        always_fraction=float(always_fraction),
        q0=q_ref.copy(),
        seconds=time.perf_counter() - t0,
        link_names=[f.name for f in robot.model.frames if f.type == pin.FrameType.BODY],
    )


def _sample_hits(robot, gm, gd, data, owner, n_pairs, samples, seed, progress) -> np.ndarray:
    """Per link pair: in how many samples any of its geometry pairs collides."""
    from tqdm.auto import tqdm

    rng = np.random.default_rng(seed)
    hits = np.zeros(n_pairs, dtype=np.int64)
    batch = 1000  # configurations drawn at once: (1000, nq) floats, and a tqdm update per 1000
    with tqdm(total=samples, disable=not progress, desc="self-collision samples", unit="q") as bar:
        for start in range(0, samples, batch):
            qs = sample_configurations(robot.model, min(batch, samples - start), rng)
            for q in qs:
                hits += np.bincount(owner, weights=_collide(robot, gm, gd, data, q, owner.size), minlength=n_pairs) > 0
            bar.update(len(qs))
    return hits
