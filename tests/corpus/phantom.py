"""Phantom contacts from convex hulls on the corpus arms: ``collision="convex"`` against ``"mesh"``.

For each arm (the harness's recipe SRDF, generated on the default convex-hull model):

* D(q0) and the true minimum distance at q0 (the :class:`~corpus_checks.Truth` check over the
  SRDF's enabled self pairs) with convex hulls and with the triangle meshes;
* over random configurations that are collision-free for the *meshes*: the fraction that the
  hull model calls in collision (a phantom contact), the fraction with D < 0 under hulls, and
  the deepest phantom penetration.

Primitive-only robots (no mesh) have nothing to compare and report ``meshes: 0``.
Run as ``python tests/corpus/harness.py --phantom [--table K] [--robots ...]``: K (``--table``)
random configurations per arm; writes ``phantom.json`` and ``phantom.md`` in ``--out``.
"""

from __future__ import annotations

import json
import time
import warnings
from pathlib import Path
from typing import Any

import numpy as np
from corpus_checks import Truth


def _mesh_count(robot) -> int:
    import coal

    return sum(isinstance(go.geometry, coal.BVHModelBase) for go in robot.collision_model.geometryObjects)


def phantom_one(entry, counts, workdir: Path) -> dict[str, Any]:
    from harness import prepare

    import ccbf_manip as cm

    t0 = time.perf_counter()
    out: dict[str, Any] = {"name": entry.name, "kind": entry.kind}
    try:
        convex, srdf, _ = prepare(entry, counts, workdir)
        kw: dict[str, Any] = {"package_dirs": [str(d) for d in entry.package_dirs], "base": "fixed"}
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            mesh = cm.load_robot(entry.urdf, srdf=srdf, collision="mesh", **kw)
        out["meshes"] = _mesh_count(mesh)
        t_c, t_m = Truth(convex, srdf), Truth(mesh, srdf)
        f_c = cm.DistanceField(convex, cm.Scene([]), self_collision=True)
        f_m = cm.DistanceField(mesh, cm.Scene([]), self_collision=True)
        out["D_q0_convex"] = float(f_c.evaluate(convex.q0).D)
        out["D_q0_mesh"] = float(f_m.evaluate(mesh.q0).D)
        out["dmin_q0_convex"] = t_c.min_distance(convex.q0)
        out["dmin_q0_mesh"] = t_m.min_distance(mesh.q0)
        rng = np.random.default_rng(counts.seed + 5)
        valid = phantom = negative = 0
        deepest = 0.0
        for _ in range(counts.table):
            q = convex.random_configuration(rng)
            if t_m.in_collision(q):
                continue
            valid += 1
            if t_c.in_collision(q):
                phantom += 1
                deepest = min(deepest, t_c.min_distance(q))
            negative += f_c.evaluate(q).D < 0
        out.update(
            valid=valid,
            phantom_fraction=phantom / valid if valid else None,
            D_negative_fraction=negative / valid if valid else None,
            deepest_phantom=deepest,
        )
    except Exception as exc:
        out["error"] = f"{type(exc).__name__}: {str(exc)[:300]}"
    out["seconds"] = round(time.perf_counter() - t0, 1)
    return out


def _worker(args) -> dict[str, Any]:
    import contextlib
    import os

    with contextlib.suppress(OSError):
        os.nice(10)
    return phantom_one(*args)


def markdown(rows: list[dict[str, Any]]) -> str:
    lines = [
        "| arm | meshes | D(q0) convex | D(q0) mesh | d_min(q0) convex | d_min(q0) mesh | mesh-valid q | phantom | D<0 (convex) | deepest |",
        "|" + "---|" * 10,
    ]
    for r in rows:
        if "error" in r:
            lines.append(f"| {r['name']} | error: {r['error'][:80]} |" + " |" * 8)
            continue

        def pct(x):
            return "—" if x is None else f"{100 * x:.1f} %"

        lines.append(
            f"| {r['name']} | {r['meshes']} | {r['D_q0_convex']:.3f} | {r['D_q0_mesh']:.3f} | "
            f"{r['dmin_q0_convex']:.3f} | {r['dmin_q0_mesh']:.3f} | {r['valid']} | {pct(r['phantom_fraction'])} | "
            f"{pct(r['D_negative_fraction'])} | {1e3 * r['deepest_phantom']:.1f} mm |"
        )
    return "\n".join(lines) + "\n"


def run_phantom(entries, counts, out: Path, *, jobs: int = 1) -> list[dict[str, Any]]:
    out.mkdir(parents=True, exist_ok=True)
    (out / "srdf").mkdir(exist_ok=True)
    todo = [(e, counts, out / "srdf") for e in entries]
    if jobs > 1:
        import multiprocessing as mp

        with mp.get_context("spawn").Pool(jobs, maxtasksperchild=1) as pool:
            rows = pool.map(_worker, todo)
    else:
        rows = [_worker(t) for t in todo]
    (out / "phantom.json").write_text(json.dumps(rows, indent=1, default=str))
    (out / "phantom.md").write_text(markdown(rows))
    print(markdown(rows))
    return rows
