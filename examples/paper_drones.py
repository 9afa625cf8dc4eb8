"""Paper §V-B, Figs. 6–8: five drones (n = 15) among trees and a wall, CBF-QP vs CCBF-QP.

    python examples/paper_drones.py [OUT_DIR]

Writes to OUT_DIR (default ``out/``):

* ``drones_ccbf.png`` — top (x, y) and side (y, z) views of the CCBF-QP run at five instants
  (Fig. 6): paths so far, drones as discs, set-points as squares, obstacles in black;
* ``drones_cbf.png`` — the CBF-QP run (no circulation) at three instants, ending at a
  spurious equilibrium (Fig. 7);
* ``drones_front.png`` — front (x, z) view of the stuck CBF-QP run's last instant (walls and cross);
* ``drones_D.png`` — D(t) of both runs (Fig. 8);

and prints the outcome table (and the per-drone final errors).
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

from ccbf_manip import plots
from ccbf_manip.scenarios import drones
from ccbf_manip.scenarios.paper import outcome_row, outcome_table


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("out", nargs="?", default="out", help="output directory (default: out/)")
    args = ap.parse_args(argv)
    out = Path(args.out)
    t0 = time.perf_counter()

    sc = drones.scenario()
    cbf = sc.run(circulation=False)
    ccbf = sc.run(circulation=True)
    kw = dict(n_drones=drones.N_DRONES, radius=drones.RADIUS, goal=sc.goal, box=drones.BOX)

    t_end = ccbf.time_to_goal if ccbf.time_to_goal is not None else None
    idx = plots.snapshot_indices(ccbf, 5, t_end=t_end, by="path")
    fig = plots.plot_drone_views(ccbf, sc.scene, indices=idx, title=f"CCBF-QP (with circulation): {ccbf.status}", **kw)
    plots.save_figure(fig, out / "drones_ccbf.png")

    idx_cbf = plots.snapshot_indices(cbf, 3, by="path")
    fig = plots.plot_drone_views(cbf, sc.scene, indices=idx_cbf, title=f"CBF-QP (no circulation): {cbf.status}", **kw)
    plots.save_figure(fig, out / "drones_cbf.png")

    fig = plots.plot_drone_views(cbf, sc.scene, indices=[len(cbf.t) - 1], views=("front",), title="CBF-QP, end", **kw)
    plots.save_figure(fig, out / "drones_front.png")

    fig = plots.plot_D_runs(
        {"CBF-QP (no circulation)": cbf, "CCBF-QP": ccbf},
        marks={"CCBF-QP": ccbf.t[idx]},
        title="five drones: D(q(t)) (m = 90, h = 0.01, δ = 0.13)",
    )
    plots.save_figure(fig, out / "drones_D.png")

    print(outcome_table([outcome_row("drones, CBF-QP", cbf), outcome_row("drones, CCBF-QP", ccbf)]))
    for name, tr in (("CBF-QP", cbf), ("CCBF-QP", ccbf)):
        err = np.linalg.norm(drones.positions(tr.q[-1]) - drones.positions(sc.goal), axis=1)
        print(f"{name}: per-drone final error (m) {np.round(err, 3).tolist()}, last closest term: {tr.closest[-1]}")
    print(f"figures in {out}/ ({time.perf_counter() - t0:.1f} s)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
