"""Record (or check) the golden file of the restructuring.

Inputs: a few hundred (q, u_d) pairs from the paper scenarios and the demos, drawn with a
fixed seed around each scenario's start/goal segment. Outputs per input: D, ∇D, the filtered
command u of the CCBF-QP and of the CBF-QP, and both statuses. The restructure is a pure move:
``tests/test_golden.py`` recomputes these and compares to 1e-12.

Coal's results depend on the process's history at the 1e-11 level (seen: loading the
registry robots first moves panda_wall's D by 1.5e-11), so the check runs in a fresh
process: ``python tests/golden/record.py --check``.

Run ``python tests/golden/record.py`` to (re)write ``tests/golden/golden.npz``; only do so
in a commit that changes behaviour on purpose, and say why in its message.
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
GOLDEN = HERE / "golden.npz"
# Run as a script, sys.path[0] is tests/golden: put this checkout's root first so that a git
# worktree checks its own ccbf_manip, not the installed one; tests/test_golden.py names the
# directory of the package it tests instead (CCBF_MANIP_UNDER_TEST: site-packages for an install).
sys.path.insert(0, os.environ.get("CCBF_MANIP_UNDER_TEST") or str(HERE.parents[1]))
PER_SCENARIO = 50


def scenarios():
    from ccbf_manip.scenarios import drones, planar_arm, point
    from ccbf_manip.scenarios.demos import load_demo

    yield "point", point.scenario()
    yield "planar_arm", planar_arm.scenario()
    yield "drones", drones.scenario()
    for name in ("panda_wall", "ur5_pillar", "z1_wall"):
        yield name, load_demo(name)


def samples(sc, rng: np.random.Generator, k: int):
    """k configurations on/around the start-goal segment and k nominal commands."""
    lo = np.asarray(sc.robot.model.lowerPositionLimit, float)
    hi = np.asarray(sc.robot.model.upperPositionLimit, float)
    s = rng.uniform(0.0, 1.0, (k, 1))
    q = (1 - s) * sc.q0 + s * sc.goal + rng.normal(0.0, 0.15, (k, sc.q0.size))
    finite = np.isfinite(lo) & np.isfinite(hi) & (hi - lo < 1e9)
    q[:, finite] = np.clip(q[:, finite], lo[finite], hi[finite])
    ud = rng.normal(0.0, 0.5, (k, sc.robot.nv))
    return q, ud


def compute() -> dict[str, np.ndarray]:
    out: dict[str, np.ndarray] = {}
    rng = np.random.default_rng(20261214)
    for name, sc in scenarios():
        q, ud = samples(sc, rng, PER_SCENARIO)
        D, G, U, UC, ST, STC = [], [], [], [], [], []
        for ctrl in (sc.ccbf, sc.cbf):
            ctrl.reset()
        for qi, ui in zip(q, ud, strict=True):
            ev = sc.field.evaluate(qi)
            D.append(ev.D)
            G.append(ev.gradient)
            u, info = sc.ccbf.filter(qi, ui)
            U.append(u)
            ST.append(str(info.status))
            u2, info2 = sc.cbf.filter(qi, ui)
            UC.append(u2)
            STC.append(str(info2.status))
        out[f"{name}/q"] = q
        out[f"{name}/ud"] = ud
        out[f"{name}/D"] = np.array(D)
        out[f"{name}/grad"] = np.array(G)
        out[f"{name}/u_ccbf"] = np.array(U)
        out[f"{name}/u_cbf"] = np.array(UC)
        out[f"{name}/status_ccbf"] = np.array(ST)
        out[f"{name}/status_cbf"] = np.array(STC)
    return out


def check(atol: float = 1e-12) -> list[str]:
    """Differences between a fresh computation and the golden file (empty: identical)."""
    old = dict(np.load(GOLDEN))
    new = compute()
    problems = []
    for key, ref in old.items():
        got = new[key]
        if ref.dtype.kind in "US":
            if list(got) != list(ref):
                problems.append(f"{key}: statuses differ")
        elif got.shape != ref.shape or not np.all(np.abs(got - ref) <= atol):
            diff = np.abs(got - ref).max() if got.shape == ref.shape else "shape"
            problems.append(f"{key}: max |difference| {diff}")
    return problems


if __name__ == "__main__":
    if "--check" in sys.argv:
        found = check()
        print("\n".join(found) if found else "golden: identical to 1e-12")
        sys.exit(1 if found else 0)
    data = compute()
    np.savez_compressed(GOLDEN, **data)
    n = sum(v.shape[0] for k, v in data.items() if k.endswith("/q"))
    print(f"wrote {GOLDEN} ({n} inputs)", file=sys.stderr)
