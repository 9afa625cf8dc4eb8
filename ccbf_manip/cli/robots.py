"""``ccbf-manip robots``, ``inspect`` and ``srdf``.

The registry, a robot's model checks, and its self-collision matrix.
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

import numpy as np

from ._common import _listed, _table

_BASES = {
    "fixed": "fixed (the root link is the world; load_robot(..., base='free' | 'planar') to float it)",
    "free": "free (free-flyer root joint: 6 base velocities, Ω mixes the base twist and the joints)",
    "planar": "planar (planar root joint: x, y, yaw velocities, Ω mixes them with the joints)",
}


def cmd_robots(args: argparse.Namespace) -> int:
    """``ccbf-manip robots``: list the registry; returns the exit status."""
    import pinocchio as pin

    from .. import registry

    rows = []
    for name in registry.robot_names():
        spec = registry.robot_spec(name)
        try:
            urdf, srdf, _ = registry.resolve_paths(name)
            model = pin.buildModelFromUrdf(str(urdf))  # kinematics only: fast
            locked = [j for j in spec.locked_joints if model.existJointName(j)]
            nv = model.nv - sum(model.nvs[model.getJointId(j)] for j in locked)
            nq = model.nq - sum(model.nqs[model.getJointId(j)] for j in locked)
            dof = f"{nv}" + (f" (nq {nq})" if nq != nv else "")
            has_srdf = "yes" if srdf is not None and Path(srdf).is_file() else "no"
        except Exception as exc:  # missing example-robot-data, broken file
            dof, has_srdf = "?", "?"
            spec = registry.RobotSpec(spec.urdf, description=f"unavailable: {exc}")
        rows.append((name, dof, spec.source, has_srdf, spec.description))
    print(_table(rows, ("name", "DoF", "source", "SRDF", "description")))
    print("\nLoad one with ccbf_manip.load_robot(NAME); details: ccbf-manip inspect NAME")
    return 0


def _print_model_checks(robot, *, shown: int | None) -> None:
    """Base, mimic joints, fixed pairs left out of D, q0 on a limit."""
    from ..terms.collision import CollisionPairs

    print(f"\nbase: {_BASES.get(robot.base, robot.base)}")
    mimic = [f"{a} = {k:g}·{b} + {o:g}" for a, (b, k, o) in robot.mimic_joints.items()]
    print(f"mimic joints: {len(mimic)}" + (f" ({_listed(mimic, shown)})" if mimic else ""))
    world = [go.name for go in robot.collision_model.geometryObjects if go.parentJoint == 0]
    if world:
        print(
            f"geometries fixed to the world: {len(world)} ({_listed(world, shown)}); "
            "their pairs with static obstacles are left out of D (constant distance)"
        )
    else:
        print("geometries fixed to the world: 0")
    pairs = CollisionPairs(robot, None, self_collision=True)
    fixed = [f"{e.label}: {e.distance:+.4f} m" for e in pairs.excluded]
    print(f"fixed self pairs excluded: {len(fixed)}" + ("\n  " + _listed(fixed, shown, "\n  ") if fixed else ""))
    # self pairs in collision at q0 and always-colliding pairs: listed with the self-collision pairs below
    print(f"joints at a limit in q0: {', '.join(_joints_at_limit(robot)) or 'none'}")


def _print_reach(robot, args, *, shown: int | None) -> None:
    """The largest D with self-collision on (no obstacle), the terms that cap it, the reader."""
    import pinocchio as pin

    from ..field import DistanceField
    from ..terms.coal_results import compiled_status

    field = DistanceField(robot, None, self_collision=True)
    rng_state = np.random.get_state()
    np.random.seed(0)  # pin.randomConfiguration draws from NumPy's global generator
    try:
        best, tops = -np.inf, np.full(field.m, -np.inf)
        for _ in range(300):
            q = pin.randomConfiguration(robot.model) if np.all(np.isfinite(robot.upper)) else robot.q0
            ev = field.evaluate(q)
            tops = np.maximum(tops, ev.values)
            if np.all(field.pair_distances(q) > 0):
                best = max(best, ev.D)
    finally:
        np.random.set_state(rng_state)
    d0 = field.evaluate(robot.q0).D
    order = np.argsort(tops)[: 3 if shown is not None else 10]
    caps = ", ".join(f"{field.labels[k]} (at most {tops[k]:.3f})" for k in order)
    largest = f"{best:+.4f}" if np.isfinite(best) else "none of them is collision-free"
    print(f"\nD with self-collision on, no obstacle: D(q0) = {d0:+.4f}; largest over 300 random q: {largest}")
    print(f"  terms that cap it (largest F over the samples): {caps}")
    plateaus = field.pairs.plateau_pairs
    if plateaus:
        shown_p = plateaus if shown is None else plateaus[:5]
        more = f" (+{len(plateaus) - len(shown_p)} more)" if len(shown_p) < len(plateaus) else ""
        print(f"  plateau pairs (flat at their largest distance; F lifted near it): {', '.join(shown_p)}{more}")
    if not d0 > 0:
        print("  → D(q0) <= 0: CCBFController cannot start from q0 without recovering; fix the pairs above in the SRDF")
    if best < 0.05:
        print(
            "  → the default circulation band adapts (it ends at min(0.05, D(q_goal)/2)); to widen it, disable a capping "
            "pair that cannot collide (SRDF disable_collisions) or lock the joint of a capping limit (--lock)"
        )
    print(f"Coal reader: {compiled_status()}")


def _joints_at_limit(robot) -> list[str]:
    """1-DoF joints whose q0 value is on (within 1e-9 of) a finite position limit."""
    model, out = robot.model, []
    for j in range(1, model.njoints):
        if model.nqs[j] != 1:
            continue
        i = model.idx_qs[j]
        lo, hi, v = model.lowerPositionLimit[i], model.upperPositionLimit[i], robot.q0[i]
        if hi - lo < 1e9 and (abs(v - lo) < 1e-9 or abs(v - hi) < 1e-9):
            out.append(f"{model.names[j]} ({'lower' if abs(v - lo) < 1e-9 else 'upper'})")
    return out


def cmd_inspect(args: argparse.Namespace) -> int:
    """``ccbf-manip inspect``: a robot's model checks and self-collision state; returns the exit status."""
    import warnings

    from ..collision_matrix import compute_collision_matrix
    from ..omega import check_omega, default_omega, omega_kernel
    from ..robot import SelfCollisionWarning, load_robot, pairs_in_collision

    kw: dict[str, Any] = {}
    if args.srdf:
        kw["srdf"] = args.srdf
    if args.package_dir:
        kw["package_dirs"] = args.package_dir
    if args.lock is not None:
        kw["locked_joints"] = args.lock
    with warnings.catch_warnings():  # printed below, with the always-colliding pairs
        warnings.simplefilter("ignore", SelfCollisionWarning)
        robot = load_robot(args.robot, base=args.base, **kw)
    model = robot.model
    print(f"robot {robot.name}: nq = {robot.nq}, nv = n = {robot.nv}")
    print(f"  URDF: {robot.urdf_path}")
    print(
        f"  SRDF: {robot.srdf_path or '—'}"
        + (f" (unknown links ignored: {robot.srdf_unknown_links})" if robot.srdf_unknown_links else "")
    )
    if robot.locked_joints:
        print(f"  locked joints: {', '.join(robot.locked_joints)}")
    print(
        f"  reference posture q0 = {np.array2string(robot.q0, precision=3, max_line_width=200)}"
        + (f"  (SRDF postures: {', '.join(robot.postures)})" if robot.postures else "")
    )

    print("\njoints")
    rows = []
    vel = np.asarray(model.velocityLimit)
    for j in range(1, model.njoints):
        iq, iv, nq_j = model.idx_qs[j], model.idx_vs[j], model.nqs[j]
        kind = model.joints[j].shortname().replace("JointModel", "")
        if nq_j == 1:
            lo, hi = model.lowerPositionLimit[iq], model.upperPositionLimit[iq]
            lim = f"[{lo:+.3f}, {hi:+.3f}]"
        else:
            lim = "continuous" if nq_j == 2 else f"nq = {nq_j}"
        v = vel[iv : iv + model.nvs[j]]
        rows.append((j, model.names[j], kind, lim, ", ".join(f"{x:.3g}" for x in v) if np.all(v > 0) else "none"))
    print(_table(rows, ("#", "name", "type", "position limits (rad or m)", "velocity limit")))
    _print_model_checks(robot, shown=None if args.all_pairs else 5)

    print("\ncollision geometry")
    geoms: list[tuple[Any, ...]] = []
    for i, go in enumerate(robot.collision_model.geometryObjects):
        g = go.geometry
        desc = type(g).__name__
        if hasattr(g, "num_points"):
            desc += f" ({g.num_points} vertices)"
        geoms.append((i, go.name, robot.geometry_link(i), desc))
    print(_table(geoms, ("#", "geometry", "link", "shape")))

    pairs = robot.self_collision_pairs()
    ng = len(robot.collision_model.geometryObjects)
    total = ng * (ng - 1) // 2
    print(
        f"\nself-collision pairs: {len(pairs)} of {total} geometry pairs "
        f"(adjacent links and {len(robot.disabled_pairs)} SRDF-disabled link pairs removed)"
    )
    names = [go.name for go in robot.collision_model.geometryObjects]
    shown = pairs if args.all_pairs else pairs[:12]
    for i, j in shown:
        print(f"  {names[i]} | {names[j]}")
    if len(pairs) > len(shown):
        print(f"  ... {len(pairs) - len(shown)} more (--all-pairs)")
    hits = pairs_in_collision(robot)
    live = {frozenset((robot.geometry_link(i), robot.geometry_link(j))) for i, j in pairs}
    cmx = compute_collision_matrix(robot, samples=500, seed=0)  # panda: ~50 ms
    always = [p for p in cmx.pairs if p.key in live and p.fraction >= cmx.always_fraction]
    print("  in collision at q0: " + (", ".join(f"{a}–{b} ({d * 1e3:.1f} mm)" for a, b, d in hits) or "none"))
    print(
        f"  always in collision (≥ {cmx.always_fraction:g} of {cmx.samples} random samples): "
        + (", ".join(f"{p.link1}–{p.link2} ({p.fraction:.0%})" for p in always) or "none")
    )
    if hits or always:
        opts = "".join(f" --package-dir {d}" for d in args.package_dir) + "".join(
            f" --lock {j}" for j in args.lock or ()
        )
        print(
            f"  → self_collision=True cannot work as is; run: ccbf-manip srdf {args.robot} -o {robot.name}.srdf{opts}"
        )

    _print_reach(robot, args, shown=None if args.all_pairs else 5)

    n = robot.nv
    omega = check_omega(default_omega(n), n)
    k = omega_kernel(omega)
    print(f"\nΩ (default_omega({n}), n {'even' if n % 2 == 0 else 'odd'}):")
    if k is None:
        print("  skew-symmetric and orthonormal: T = ΩN is a unit tangent for every N (paper §IV-B)")
    else:
        kk = int(np.argmax(np.abs(k)))
        print(
            f"  skew-symmetric, orthonormal on a {n - 1}-dimensional subspace, kernel k = e_{kk} "
            f"(joint '{robot.joint_names[kk] if kk < len(robot.joint_names) else kk}'): T = 0 when N = ±k (paper §IV-C)"
        )
    pairs_txt = [(i, int(np.flatnonzero(omega[i] > 0.5)[0])) for i in range(n) if np.any(omega[i] > 0.5)]
    print("  pairs (Ω[i, j] = +1): " + ", ".join(f"({i}, {j})" for i, j in pairs_txt))
    if n <= 8:
        for row in omega:
            print("   " + " ".join(" 0" if abs(v) < 0.5 else f"{round(v):+d}" for v in row))

    rep = robot.report
    print("\nURDF check (yourdfpy + mesh resolution)")
    if rep is not None:
        print(f"  {rep.links} links, {rep.joints} joints, {len(rep.meshes)} meshes resolved")
        if rep.warnings:
            print(f"  {len(rep.warnings)} warning(s):")
            for w in rep.warnings[: (None if args.all_pairs else 10)]:
                print(f"    - {w}")
            if not args.all_pairs and len(rep.warnings) > 10:
                print(f"    ... {len(rep.warnings) - 10} more")
        else:
            print("  no warnings")
    return 0


def cmd_srdf(args: argparse.Namespace) -> int:
    """``ccbf-manip srdf``: compute a self-collision matrix and write it as an SRDF; returns the exit status."""
    import warnings

    from ..collision_matrix import REASONS, compute_collision_matrix
    from ..robot import SelfCollisionWarning, load_robot

    kw: dict[str, Any] = {"package_dirs": args.package_dir}
    if args.srdf:
        kw["srdf"] = args.srdf
    if args.lock is not None:
        kw["locked_joints"] = args.lock
    with warnings.catch_warnings():  # the pairs it names are what this command fixes
        warnings.simplefilter("ignore", SelfCollisionWarning)
        robot = load_robot(args.robot, **kw)
    ng = len(robot.collision_model.geometryObjects)
    print(f"robot {robot.name}: nq = {robot.nq}, {ng} collision geometries; SRDF kept: {robot.srdf_path or '—'}")
    print(
        f"sampling {args.samples} configurations (seed {args.seed}), 'Always' = in collision in ≥ {args.always:g} of them"
    )
    cm = compute_collision_matrix(
        robot, samples=args.samples, seed=args.seed, always_fraction=args.always, progress=not args.quiet
    )
    out = cm.write_srdf(args.output, base=robot.srdf_path)
    counts = cm.counts()
    meaning = {
        "Adjacent": "joined by a joint (possibly through links without geometry)",
        "Default": "in collision at q0",
        "Always": f"in collision in ≥ {args.always:g} of the samples",
        "Never": "in collision in none of the samples",
    }
    rows = [(r, counts[r], meaning[r]) for r in REASONS] + [
        ("enabled", counts["enabled"], "checked by the distance field")
    ]
    print()
    print(_table(rows, ("reason", "link pairs", "meaning")))
    notes = [p for p in cm.pairs if p.reason == "Default" and p.fraction < args.always]
    for p in notes[:12]:
        print(
            f"  note: {p.link1}–{p.link2} is in collision at q0 but only in {p.fraction:.1%} of the samples: "
            "a collision-free q0 (SRDF group_state) would keep it checked"
        )
    if len(notes) > 12:
        print(f"  note: {len(notes) - 12} more pairs like these")
    rare = [p for p in cm.enabled() if p.fraction * args.samples <= 10]
    if rare:
        more = f", ... {len(rare) - 12} more" if len(rare) > 12 else ""
        print(
            f"  kept, seen in collision in ≤ 10 samples (fewer samples could have called them 'Never'): {len(rare)}: "
            + ", ".join(f"{p.link1}–{p.link2} ({round(p.fraction * args.samples)})" for p in rare[:12])
            + more
        )
    print(
        f"\nwrote {out}: {sum(counts[r] for r in REASONS)} of {counts['total']} link pairs disabled ({cm.seconds:.1f} s)"
    )
    pkgs = [str(d) for d in args.package_dir or ()]
    locks = list(args.lock or ())
    py = f"load_robot({str(args.robot)!r}, srdf={str(out)!r}" + (f", package_dirs={pkgs!r}" if pkgs else "")
    py += (f", locked_joints={locks!r}" if locks else "") + ")"
    cli = f"ccbf-manip inspect {args.robot} --srdf {out}" + "".join(f" --package-dir {d}" for d in pkgs)
    cli += "".join(f" --lock {j}" for j in locks)
    print(f"use it: {py}  or  {cli}")
    return 0
