"""Shared fixtures: cached robots, random obstacle scenes, collision-free sampling.

``--runslow`` also runs the tests marked ``slow`` (robots that take seconds to load).

The tests import whichever ``ccbf_manip`` comes first on ``sys.path``: ``pytest`` (the README's
command) keeps the checkout's root off it, so an installed package is tested; ``python -m
pytest`` puts the current directory first, so run from the checkout it tests the checkout's
sources. The header line says which; ``CCBF_MANIP_TEST_INSTALLED=1`` (set by .ci/run) makes
importing the checkout's sources an error.
"""

from __future__ import annotations

import functools
import os
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

CHECKOUT = Path(__file__).resolve().parents[1]


def pytest_addoption(parser):
    parser.addoption("--runslow", action="store_true", default=False, help="also run tests marked slow")
    parser.addoption(
        "--runcorpus", action="store_true", default=False, help="also run the dev-corpus must-show tests (hours)"
    )
    parser.addoption(
        "--runheavy", action="store_true", default=False, help="also run tests marked heavy (CoACD decompositions)"
    )


def _tested_package() -> tuple[Path, bool]:
    """(directory of the imported ccbf_manip, whether it is the checkout's own sources)."""
    import ccbf_manip

    where = Path(ccbf_manip.__file__).resolve().parent
    return where, where.is_relative_to(CHECKOUT)


def pytest_configure(config):
    config.addinivalue_line("markers", "slow: slow test (robots that take seconds to load); run with --runslow")
    config.addinivalue_line(
        "markers", "corpus: the defaults' must-show thresholds on every dev-corpus robot; run with --runcorpus"
    )
    config.addinivalue_line(
        "markers", "heavy: minutes of CPU (a whole robot's CoACD decomposition, uncached); run with --runheavy"
    )
    where, checkout = _tested_package()
    if not checkout:
        # the tests' own `python -c ...` subprocesses (run from the checkout) must not put the
        # current directory first on sys.path either (Python >= 3.11)
        os.environ.setdefault("PYTHONSAFEPATH", "1")
    if checkout and os.environ.get("CCBF_MANIP_TEST_INSTALLED", "") == "1":
        raise pytest.UsageError(
            f"CCBF_MANIP_TEST_INSTALLED=1 but ccbf_manip was imported from the checkout ({where}), not from "
            "the installed package: run `pytest` (not `python -m pytest`, which puts the current directory "
            "first on sys.path) or run from outside the checkout"
        )


def pytest_report_header(config):
    from ccbf_manip.terms.coal_results import compiled_status

    where, checkout = _tested_package()
    return [f"ccbf_manip: {where} ({'the checkout' if checkout else 'installed'}); Coal: {compiled_status()}"]


def pytest_collection_modifyitems(config, items):
    corpus = pytest.mark.skip(reason="corpus: run with --runcorpus (minutes per robot)")
    slow = pytest.mark.skip(reason="slow: run with --runslow")
    heavy = pytest.mark.skip(reason="heavy: run with --runheavy (a whole robot's CoACD decomposition: > 5 min)")
    for item in items:
        if "corpus" in item.keywords and not config.getoption("--runcorpus"):
            item.add_marker(corpus)
        elif "heavy" in item.keywords and not config.getoption("--runheavy"):
            item.add_marker(heavy)
        elif "slow" in item.keywords and not config.getoption("--runslow"):
            item.add_marker(slow)


@functools.cache
def _cached_robot(name: str):
    from ccbf_manip import load_robot

    return load_robot(name)


@pytest.fixture(scope="session")
def get_robot():
    """``get_robot(name)``: a registry robot loaded once per session (treat as read-only)."""
    return _cached_robot


def random_scene(rng: np.random.Generator, center, spread, *, scale: float = 1.0, prefix: str = "obs"):
    """One random Sphere, Box (rounded or not), Cylinder and Capsule around ``center``."""
    from ccbf_manip.scene import Box, Capsule, Cylinder, Scene, Sphere

    spread = np.broadcast_to(np.asarray(spread, float), (3,))

    def pose():
        R = pin.rpy.rpyToMatrix(*rng.uniform(-np.pi, np.pi, 3))
        return pin.SE3(R, np.asarray(center, float) + rng.uniform(-spread, spread))

    s = scale
    size = tuple(rng.uniform(0.05, 0.25, 3) * s)
    rounding = float(rng.choice([0.0, 0.2 * min(size)]))
    return Scene(
        [
            Sphere(f"{prefix}_sphere", float(rng.uniform(0.03, 0.12) * s), pose=pose()),
            Box(f"{prefix}_box", size, rounding=rounding, pose=pose()),
            Cylinder(
                f"{prefix}_cylinder", float(rng.uniform(0.03, 0.1) * s), float(rng.uniform(0.1, 0.4) * s), pose=pose()
            ),
            Capsule(
                f"{prefix}_capsule", float(rng.uniform(0.03, 0.1) * s), float(rng.uniform(0.1, 0.4) * s), pose=pose()
            ),
        ]
    )


#: Where random obstacles go, per robot: (centre, half-widths of the box, size scale).
WORKSPACE = {
    "panda": ((0.3, 0.0, 0.5), 0.45, 1.0),
    "ur5": ((0.3, 0.0, 0.3), 0.45, 1.0),
    "planar_4dof": ((1.0, 0.0, 0.0), (1.3, 1.3, 0.15), 2.0),
    "point_2d": ((0.0, 0.0, 0.0), (1.0, 1.0, 0.05), 2.0),
}


def collision_free_sample(
    robot, rng, *, min_clearance: float = 0.01, self_collision: bool = True, max_tries: int = 500, **field_kwargs
):
    """(q, field): a random scene and q with every F_i > ``min_clearance``.

    The check uses a default-tolerance field (penetration queries at very tight EPA
    tolerances can fail in Coal); the returned field is built with ``field_kwargs``.
    """
    from ccbf_manip import DistanceField

    center, spread, scale = WORKSPACE[robot.name]
    for _ in range(max_tries):
        q = robot.random_configuration(rng)
        scene = random_scene(rng, center, spread, scale=scale)
        check = DistanceField(robot, scene, self_collision=self_collision)
        ev = check(q)
        if ev.min_distance > min_clearance and ev.values.min() > min_clearance and not check.constant_overlaps:
            return q, DistanceField(robot, scene, self_collision=self_collision, **field_kwargs)
    raise RuntimeError(f"no collision-free sample for {robot.name} in {max_tries} tries")


@pytest.fixture(scope="session")
def sample_free():
    """``sample_free(robot, rng, **field_kwargs) -> (q, field)``."""
    return collision_free_sample
