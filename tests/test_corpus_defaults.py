"""The dev corpus (robots outside the registry) and the defaults' must-show thresholds on it.

Fast: the manifest is complete (source, commit, licence, kind), every vendored entry has its
licence file and loads, every other entry's kinematic tree builds. Slow (``--runslow``): every
example-robot-data and MBM entry loads with its meshes. Corpus (``--runcorpus``, minutes per
robot, not run by CI; the last measured table is in docs/corpus.md): the
harness (``tests/corpus/harness.py``) at a small count meets the must-show thresholds on every
available robot: D(q0) > 0, the default controller constructs for every collision-free random
goal, ``simulate`` reaches the goals in free space and around an obstacle on the way without
penetrating, and on the arms the table scene has ‖∇D‖ ≥ 1e-3 and an overlapping box never gets
``ok`` with motion.
"""

from __future__ import annotations

import json
import sys
import warnings
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).parent / "corpus"))

import harness

ENTRIES = harness.load_manifest()
VENDORED = [e for e in ENTRIES if e.raw["vendored"]]
EXTERNAL = [e for e in ENTRIES if not e.raw["vendored"]]
KINDS = {
    "arm",
    "arm+gripper",
    "dual arm",
    "mobile manipulator",
    "quadruped",
    "quadruped+arm",
    "biped",
    "humanoid",
    "hand",
}
BASES = {"fixed", "free", "planar"}

#: Counts for CI: every threshold is a fraction, so the 3 runs per scene must all reach.
CI_COUNTS = harness.Counts(goals=20, pairs=3, table=100, overlap_steps=60, srdf_samples=2000, duration=20.0, seed=0)


def _ids(entries):
    return [e.name for e in entries]


def test_manifest_is_complete():
    raw = json.loads(harness.MANIFEST.read_text())["robots"]
    names = [r["name"] for r in raw]
    assert len(names) == len(set(names)), "duplicate robot names"
    assert len(names) >= 20
    from ccbf_manip import robot_names

    assert not set(names) & set(robot_names()), "the corpus is for robots outside the registry"
    for r in raw:
        assert r["kind"] in KINDS, r["name"]
        assert r["base"] in BASES, r["name"]
        assert r["source"]["repo"] and r["source"]["commit"] and r["licence"], r["name"]
        assert isinstance(r["locked_joints"], list), r["name"]


@pytest.mark.parametrize("entry", VENDORED, ids=_ids(VENDORED))
def test_vendored_entry_loads(entry):
    from ccbf_manip import load_robot

    folder = entry.urdf.parent
    assert (folder / "LICENSE").is_file(), f"{entry.name}: vendored without its licence"
    assert entry.urdf.is_file()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # q0 self-collision warnings: the generated SRDF fixes them
        robot = load_robot(entry.urdf, package_dirs=[str(d) for d in entry.package_dirs])
    assert robot.nv > 0
    assert len(robot.collision_model.geometryObjects) > 0


def test_vendored_data_is_small():
    total = sum(p.stat().st_size for p in harness.CORPUS.rglob("*") if p.is_file())
    assert total < 20e6, f"tests/data/corpus is {total / 1e6:.1f} MB"


@pytest.mark.parametrize("entry", EXTERNAL, ids=_ids(EXTERNAL))
def test_external_entry_kinematics_load(entry):
    # fast: the file is where the manifest says and its kinematic tree builds (meshes: slow test)
    if not entry.available:
        pytest.skip(f"{entry.urdf} is not on this machine")
    import pinocchio as pin

    model = pin.buildModelFromUrdf(str(entry.urdf))
    assert model.nv > 0
    assert all(d.is_dir() for d in entry.package_dirs)
    if entry.srdf:
        assert entry.srdf.is_file()


@pytest.mark.slow
@pytest.mark.parametrize("entry", EXTERNAL, ids=_ids(EXTERNAL))
def test_external_entry_loads(entry):
    if not entry.available:
        pytest.skip(f"{entry.urdf} is not on this machine")
    from ccbf_manip import load_robot

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        robot = load_robot(entry.urdf, package_dirs=[str(d) for d in entry.package_dirs])
    assert robot.nv > 0


@pytest.mark.corpus
@pytest.mark.timeout(3600)
@pytest.mark.parametrize("entry", ENTRIES, ids=_ids(ENTRIES))
def test_defaults_meet_the_must_show_thresholds(entry, tmp_path):
    if not entry.available:
        pytest.skip(f"{entry.urdf} is not on this machine")
    res = harness.measure(entry, CI_COUNTS, tmp_path)
    missed = harness.failures(res)
    assert not missed, f"{entry.name}: " + "; ".join(missed)
