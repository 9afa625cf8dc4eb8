"""Paper Fig. 1: vector fields of the CBF-QP and the CCBF-QP for a point robot in the plane.

    python examples/paper_point.py [OUT_DIR] [--nx 13 --ny 11]

Writes to OUT_DIR (default ``out/``):

* ``point_vector_field.png`` — u(q) of the CBF-QP (eq. 1, left) and CCBF-QP (eq. 2, right)
  on a grid; obstacle region D < 0 in gray, goal in green, the spurious attractive points
  (end points of the stuck CBF runs) in cyan;
* ``point_start_grid.png`` — outcome from every start of a grid, with the paths;

and prints the fraction of collision-free starts that reach the goal, per controller.
No A μ ≥ b (no velocity box); the nominal u_d = −(p − p_g) is scaled to ‖u_d‖∞ ≤ 1.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

from ccbf_manip import plots
from ccbf_manip.scenarios import point
from ccbf_manip.scenarios.paper import outcome_row, outcome_table


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("out", nargs="?", default="out", help="output directory (default: out/)")
    ap.add_argument("--nx", type=int, default=13, help="start grid columns (default 13)")
    ap.add_argument("--ny", type=int, default=11, help="start grid rows (default 11)")
    args = ap.parse_args(argv)
    out = Path(args.out)
    t0 = time.perf_counter()
    sc = point.scenario()
    extent = (-3.2, 3.2, -2.7, 2.7)

    starts = point.start_grid(args.nx, args.ny)
    res = {c: point.run_grid(sc, starts, c) for c in (False, True)}
    spurious = point.spurious_points(res[False])

    rx, ry = np.linspace(extent[0], extent[1], 161), np.linspace(extent[2], extent[3], 135)
    D, F = plots.field_grid(sc.field, rx, ry, lambda x, y: np.array([x, y]))
    region = (rx, ry, D, F)

    xs, ys = np.linspace(-3.0, 3.0, 25), np.linspace(-2.5, 2.5, 21)
    panels = []
    for c, title in ((False, "CBF-QP (eq. 1), no circulation"), (True, "CCBF-QP (eq. 2), with circulation")):
        X, Y, U, V = point.vector_field(sc, c, xs, ys)
        panels.append(
            {
                "title": title,
                "X": X,
                "Y": Y,
                "U": U,
                "V": V,
                "spurious": spurious if not c else point.spurious_points(res[True]),
            }
        )
    fig = plots.plot_vector_fields(panels, goal=point.GOAL, region=region, extent=extent)
    plots.save_figure(fig, out / "point_vector_field.png")

    grid_panels = []
    for c, name in ((False, "CBF-QP"), (True, "CCBF-QP")):
        r = res[c]
        grid_panels.append(
            {
                "title": f"{name}: {r.reached.sum()}/{r.free.sum()} collision-free starts reach the goal "
                f"({100 * r.fraction():.0f} %)",
                "starts": r.starts,
                "status": r.status,
                "paths": r.paths,
                "spurious": point.spurious_points(r),
            }
        )
    fig = plots.plot_start_grid(grid_panels, goal=point.GOAL, region=region, extent=extent)
    plots.save_figure(fig, out / "point_start_grid.png", dpi=80)

    print(f"start grid {args.nx} x {args.ny} on [-3, 3] x [-2.5, 2.5], dt = {sc.dt} s, horizon {sc.duration} s")
    print("| controller | collision-free starts | reached | stuck | timeout | fraction reached | min D over all runs |")
    print("|---|---:|---:|---:|---:|---:|---:|")
    for c, name in ((False, "CBF-QP"), (True, "CCBF-QP")):
        r = res[c]
        st = np.array(r.status)
        print(
            f"| {name} | {int(r.free.sum())} | {int((st == 'reached').sum())} | {int((st == 'stuck').sum())} | "
            f"{int((st == 'timeout').sum())} | {100 * r.fraction():.1f} % | {np.nanmin(r.min_D):.4f} |"
        )
    print(f"spurious attractive points (CBF-QP): {np.round(spurious, 3).tolist()}")
    demo = [
        outcome_row("point from (−2.5, 0.3), CBF-QP", sc.run(False)),
        outcome_row("point from (−2.5, 0.3), CCBF-QP", sc.run(True)),
    ]
    print()
    print(outcome_table(demo))
    print(f"figures in {out}/ ({time.perf_counter() - t0:.1f} s)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
