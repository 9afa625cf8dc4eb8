"""Paper §V-A, Figs. 2–4: the 4-DoF planar arm around a circle, CBF-QP vs CCBF-QP.

    python examples/paper_arm.py [OUT_DIR] [--no-slices] [--printed-horizon SECONDS] [--omega-sweep]

Writes to OUT_DIR (default ``out/``):

* ``arm_snapshots.png`` — six snapshots of the arm and the path of the joint centres,
  without (left) and with (right) circulation (Fig. 2);
* ``arm_D.png`` — D(t) of both runs, plus the run with the Ω printed in the paper (Fig. 4);
* ``arm_cspace.png`` — (q2, q4) slices of configuration space at the six instants of the
  CCBF run, obstacle region in gray (Fig. 3);
* ``arm_printed_omega.png`` — the run with the printed Ω (which circulates without
  converging under N = ∇D/‖∇D‖, T = ΩN; see docs/paper.md);

and prints the outcome table. ``--omega-sweep`` also runs the CCBF-QP with the 16 matrices
±SΩS, S = diag(1, ±1, ±1, ±1), Ω the printed matrix (≈ 35 s), the sign study of docs/paper.md.
"""

from __future__ import annotations

import argparse
import itertools
import time
from pathlib import Path

import numpy as np

from ccbf_manip import plots
from ccbf_manip.omega import paper_arm_omega
from ccbf_manip.scenarios import planar_arm
from ccbf_manip.scenarios.paper import outcome_row, outcome_table


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("out", nargs="?", default="out", help="output directory (default: out/)")
    ap.add_argument("--no-slices", action="store_true", help="skip the configuration-space slices (≈5 s)")
    ap.add_argument("--grid", type=int, default=60, help="C-space slice resolution (default 60)")
    ap.add_argument("--printed-horizon", type=float, default=60.0, help="horizon of the printed-Ω run (default 60 s)")
    ap.add_argument("--omega-sweep", action="store_true", help="also run the 16 sign variants ±SΩS (≈ 35 s)")
    args = ap.parse_args(argv)
    out = Path(args.out)
    t0 = time.perf_counter()

    sc = planar_arm.scenario()  # Ω = −(printed Ω): the convergent reading
    cbf = sc.run(circulation=False)
    ccbf = sc.run(circulation=True)
    printed = planar_arm.scenario(omega="printed").run(circulation=True, duration=args.printed_horizon)
    runs = {"CBF-QP (no circulation)": cbf, "CCBF-QP (Ω = −Ω_paper)": ccbf}

    idx = {
        "CBF-QP (no circulation)": plots.snapshot_indices(cbf, 6),
        "CCBF-QP (Ω = −Ω_paper)": plots.snapshot_indices(ccbf, 6),
    }
    circle = [(planar_arm.CIRCLE_CENTER, planar_arm.CIRCLE_RADIUS)]
    fig = plots.plot_arm_snapshots(
        runs, planar_arm.joint_positions, circles=circle, indices=idx, lim=(-1.2, 3.0, -1.2, 3.0)
    )
    plots.save_figure(fig, out / "arm_snapshots.png")

    fig = plots.plot_arm_snapshots(
        {"CCBF-QP, printed Ω": printed},
        planar_arm.joint_positions,
        circles=circle,
        indices={"CCBF-QP, printed Ω": plots.snapshot_indices(printed, 6)},
        lim=(-2.0, 3.0, -2.0, 3.0),
    )
    plots.save_figure(fig, out / "arm_printed_omega.png")

    marks = {k: runs[k].t[v] for k, v in idx.items()}
    fig = plots.plot_D_runs(
        {**runs, "CCBF-QP, printed Ω (no convergence)": printed},
        marks=marks,
        title="4-DoF arm: D(q(t)) (h = 0.04, δ = 0.15, squared distances)",
    )
    plots.save_figure(fig, out / "arm_D.png")

    if not args.no_slices:
        xs = ys = np.linspace(-np.pi, np.pi, args.grid)
        slices = []
        for k in idx["CCBF-QP (Ω = −Ω_paper)"]:
            q = ccbf.q[k]
            D, F = plots.cspace_slice(sc.field, q, 1, 3, xs, ys)
            slices.append(
                {
                    "title": f"t = {ccbf.t[k]:.1f} s, q1 = {np.degrees(q[0]):.0f}°, q3 = {np.degrees(q[2]):.0f}°",
                    "D": D,
                    "F": F,
                    "point": (q[1], q[3]),
                    "path": ccbf.q[: k + 1][:, [1, 3]],
                }
            )
        fig = plots.plot_cspace_slices(
            slices,
            xs=xs,
            ys=ys,
            xlabel="q2 (rad)",
            ylabel="q4 (rad)",
            goal_xy=(sc.goal[1], sc.goal[3]),
            title="CCBF-QP: (q2, q4) slices through q(t) at the snapshot instants "
            "(light gray D < 0, dark gray min F < 0, green: goal)",
        )
        plots.save_figure(fig, out / "arm_cspace.png")

    rows = [
        outcome_row("arm, CBF-QP", cbf),
        outcome_row("arm, CCBF-QP (−Ω, default)", ccbf),
        outcome_row(f"arm, CCBF-QP (printed Ω, {args.printed_horizon:g} s)", printed),
    ]
    print(outcome_table(rows))
    print(f"\nCBF final q = {np.round(cbf.q[-1], 3)}, closest term: {cbf.closest[-1]}")
    if args.omega_sweep:
        print("\n| S = diag(...) | sign | status | time to goal (s) | final error (rad) |")
        print("|---|---:|---|---:|---:|")
        W = paper_arm_omega()
        for signs in itertools.product((1, -1), repeat=3):
            S = np.diag((1,) + signs)
            for sg in (1, -1):
                tr = planar_arm.scenario(omega=sg * S @ W @ S).run(circulation=True, duration=60.0)
                ttg = "—" if tr.time_to_goal is None else f"{tr.time_to_goal:.2f}"
                print(f"| {(1,) + signs} | {'+' if sg > 0 else '−'} | {tr.status} | {ttg} | {tr.final_error:.3f} |")
    print(f"figures in {out}/ ({time.perf_counter() - t0:.1f} s)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
