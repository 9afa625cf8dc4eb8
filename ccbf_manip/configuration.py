"""Configuration vectors: finite-size checks and the unit-norm blocks of the configuration manifold.

:class:`~ccbf_manip.robot.Robot` checks every q through these (``Robot.check_configuration``,
``Robot.check_manifold``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import pinocchio as pin

from .exceptions import ConfigurationError

__all__ = ["MANIFOLD_TOLERANCE", "ManifoldBlocks", "as_finite_vector", "check_manifold", "manifold_blocks"]


#: | ‖(c, s)‖ − 1 | (continuous joints) or | ‖quaternion‖ − 1 | accepted in a configuration.
#: pinocchio.integrate keeps these norms to ~1e-16 per step, so 1e-6 leaves room for ~1e9 steps.
MANIFOLD_TOLERANCE = 1e-6


@dataclass(frozen=True)
class ManifoldBlocks:
    """Configuration entries that must have unit norm: one (start, size, joint name) per joint."""

    starts: np.ndarray
    sizes: np.ndarray
    names: tuple[str, ...]
    #: flat indices of the entries, and the block of each entry (for a vectorised norm)
    index: np.ndarray = field(repr=False)
    block: np.ndarray = field(repr=False)


def manifold_blocks(model: pin.Model) -> ManifoldBlocks:
    """The unit-norm blocks of ``model``'s configuration (continuous joints, free-flyer/spherical quaternions).

    A continuous revolute joint (``JointModelRUB*``) stores (cos θ, sin θ); a free-flyer,
    spherical or planar joint stores a unit quaternion / (cos θ, sin θ) in its last entries.
    """
    blocks: list[tuple[int, int, str]] = []
    for j in range(1, model.njoints):
        short = model.joints[j].shortname()
        iq, nq = model.idx_qs[j], model.nqs[j]
        if short.startswith("JointModelRUB"):
            blocks.append((iq, 2, model.names[j]))
        elif short in ("JointModelFreeFlyer", "JointModelSpherical"):
            blocks.append((iq + nq - 4, 4, model.names[j]))
        elif short == "JointModelPlanar":
            blocks.append((iq + 2, 2, model.names[j]))
    starts = [b[0] for b in blocks]
    sizes = [b[1] for b in blocks]
    names = [b[2] for b in blocks]
    s, n = np.array(starts, dtype=int), np.array(sizes, dtype=int)
    index = np.concatenate([np.arange(a, a + b) for a, b in zip(s, n, strict=True)]) if s.size else np.zeros(0, int)
    block = np.repeat(np.arange(s.size), n)
    return ManifoldBlocks(s, n, tuple(names), index, block)


def check_manifold(q: np.ndarray, blocks: ManifoldBlocks, *, name: str = "q") -> np.ndarray:
    """Q with its unit-norm blocks checked, and projected onto the unit sphere when needed.

    Kinematics of an off-manifold q use non-orthonormal "rotations", on which Coal's distances
    contradict themselves (docs/terms.md, "Consistency"). A block whose norm is off by more than
    ``MANIFOLD_TOLERANCE`` (1e-6) raises :class:`ConfigurationError`; a smaller error (rounded
    or integrated q: seen, a kinova start rounded to 6 decimals had norm 1 + 5e-7, and every
    self pair contradicted itself at tolerance 1e-10) is removed by normalising the block,
    on a copy, when it exceeds 1e-12. Cost: ~3 µs when the model has such joints, nothing otherwise.
    """
    if blocks.index.size == 0:
        return q
    sq = np.bincount(blocks.block, weights=q[blocks.index] ** 2, minlength=blocks.starts.size)
    norm = np.sqrt(sq)
    err = np.abs(norm - 1.0)
    if np.all(err <= 1e-12):
        return q
    if np.all(err <= MANIFOLD_TOLERANCE):  # NaN fails this test too
        q = q.copy()
        q[blocks.index] /= norm[blocks.block]
        return q
    bad = np.flatnonzero(~(err <= MANIFOLD_TOLERANCE))
    detail = ", ".join(
        f"joint '{blocks.names[b]}' entries {blocks.starts[b]}..{blocks.starts[b] + blocks.sizes[b] - 1} "
        f"have norm {math.sqrt(sq[b]):.6g}"
        for b in bad[:3]
    )
    raise ConfigurationError(
        f"{name} is not a valid configuration: {detail} (must be 1: (cos θ, sin θ) of a continuous joint "
        "or a unit quaternion). Use robot.random_configuration, robot.integrate or pinocchio.normalize(model, q)."
    )


def as_finite_vector(value, size: int, *, name: str, owner: str = "", robot: str = "") -> np.ndarray:
    """``value`` as a float vector of ``size`` finite entries.

    ``owner`` (formatted with ``robot`` only when raising, so that the hot path builds no
    string) ends the shape error, e.g. ``" for robot '{}'"``.

    Raises:
        ConfigurationError:
            (a ValueError) naming ``name`` and the expected size.
    """
    try:
        v = np.asarray(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise ConfigurationError(f"{name} must be a numeric vector of size {size}: {exc}") from None
    if v.shape != (size,):
        raise ConfigurationError(f"{name} has shape {v.shape}, expected ({size},){owner.format(robot)}")
    # a finite sum of finite entries first (a list sum: ~0.5 µs against ~3 µs for np.isfinite(v).all(),
    # nq = 9, three calls per filter step); a sum that overflows or a NaN/inf entry: the exact test
    if not math.isfinite(sum(v.tolist())) and not np.isfinite(v).all():
        bad = np.flatnonzero(~np.isfinite(v)).tolist()
        raise ConfigurationError(f"{name} contains non-finite values at indices {bad}")
    return v
