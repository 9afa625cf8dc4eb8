"""Matplotlib figures (Agg backend when headless).

Sections: time series of a :class:`~ccbf_manip.simulate.Trajectory` (D(t), minimum
distance, ‖u − u_d‖, closest term) and the paper's figures (vector fields, arm
snapshots, configuration-space slices, drone paths).
"""

from __future__ import annotations

import os
from typing import Any

import numpy as np

from ._optional import require

matplotlib = require("matplotlib", extra="plots", needed_by="ccbf_manip.plots")

if not os.environ.get("DISPLAY") and os.environ.get("MPLBACKEND") is None:
    matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402  (after the backend choice)

__all__: list[str] = []

# ---- time series (viewer, CLI)

__all__ += ["plot_time_series", "save_time_series"]

_RUN_COLORS = ("tab:red", "tab:blue", "tab:green", "tab:purple", "tab:orange")


def _short_label(label: str) -> str:
    """'panda_link5_0 | wall' -> 'panda_link5 | wall' (drop Pinocchio's geometry suffix)."""
    import re

    return " | ".join(re.sub(r"_\d+$", "", part) for part in str(label).split(" | "))


def plot_time_series(runs, *, title: str | None = None, max_terms: int = 8):
    """D(t), minimum distance, ‖u − u_d‖ and the closest term over time.

    Args:
        runs:
            A :class:`~ccbf_manip.simulate.Trajectory` or a mapping label → trajectory (e.g.
            ``{"CBF-QP": t1, "CCBF-QP": t2}``), drawn in one figure with one colour per run.
        title:
            Figure title.
        max_terms:
            The closest-term panel shows the ``max_terms`` labels that are closest most often
            (others are grouped as "other").

    Returns:
        matplotlib.figure.Figure
    """
    from collections.abc import Mapping as _Mapping

    if not isinstance(runs, _Mapping):
        runs = {runs.meta.get("label", "run") if getattr(runs, "meta", None) else "run": runs}
    fig, axes = plt.subplots(4, 1, figsize=(8.0, 9.0), sharex=True, gridspec_kw={"height_ratios": [1.0, 1.0, 1.0, 1.3]})
    ax_D, ax_d, ax_u, ax_c = axes
    counts: dict[str, int] = {}
    for tr in runs.values():
        for lab in tr.closest:
            counts[_short_label(lab)] = counts.get(_short_label(lab), 0) + 1
    top = [lab for lab, _ in sorted(counts.items(), key=lambda kv: -kv[1])[:max_terms]]
    rows = top + (["other"] if len(counts) > len(top) else [])
    for i, (name, tr) in enumerate(runs.items()):
        c = _RUN_COLORS[i % len(_RUN_COLORS)]
        t = np.asarray(tr.t)
        s = f"{name} ({tr.status}" + (f", {tr.time_to_goal:.2f} s)" if tr.time_to_goal is not None else ")")
        ax_D.plot(t, tr.D, color=c, label=s)
        ax_d.plot(t, tr.min_distance, color=c)
        du = np.linalg.norm(np.asarray(tr.u) - np.asarray(tr.u_nominal), axis=1) if len(t) else np.zeros(0)
        ax_u.plot(t, du, color=c)
        idx = [rows.index(_short_label(lab)) if _short_label(lab) in top else len(rows) - 1 for lab in tr.closest]
        ax_c.scatter(t, np.asarray(idx) + (i - (len(runs) - 1) / 2) * 0.18, s=3, color=c, marker="s", linewidths=0)
    ax_D.axhline(0.0, color="k", lw=0.8)
    ax_D.set_ylabel("D(q)")
    ax_D.legend(loc="best", fontsize=8)
    ax_d.axhline(0.0, color="k", lw=0.8)
    ax_d.set_ylabel("min distance (m)")
    ax_u.set_ylabel("‖u − u_d‖ (rad/s)")
    ax_c.set_yticks(range(len(rows)))
    ax_c.set_yticklabels(rows, fontsize=7)
    ax_c.set_ylim(-0.6, max(len(rows) - 0.4, 0.6))
    ax_c.set_ylabel("closest term")
    ax_c.set_xlabel("t (s)")
    for ax in axes:
        ax.grid(True, alpha=0.3)
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    return fig


def save_time_series(runs, path, *, title: str | None = None, dpi: int = 90):
    """:func:`plot_time_series` saved to ``path`` (PNG, PDF or SVG by extension); returns the path."""
    from pathlib import Path as _Path

    path = _Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig = plot_time_series(runs, title=title)
    fig.savefig(path, dpi=dpi, bbox_inches="tight")
    plt.close(fig)
    return path


# ---- paper figures (reproduction)

# Everything below is used by the paper scenarios (ccbf_manip/scenarios/{point,planar_arm,
# drones}.py) and the scripts examples/paper_*.py. Figures are plain matplotlib; every
# function returns the Figure and never calls plt.show().

from collections.abc import Callable, Mapping, Sequence  # noqa: E402
from pathlib import Path  # noqa: E402

from matplotlib.patches import Circle as _Circle  # noqa: E402
from matplotlib.patches import Polygon as _Polygon  # noqa: E402

__all__ += [
    "cspace_slice",
    "field_grid",
    "obstacle_outline",
    "plot_D_runs",
    "plot_arm_snapshots",
    "plot_cspace_slices",
    "plot_drone_views",
    "plot_start_grid",
    "plot_vector_fields",
    "save_figure",
    "snapshot_indices",
]

_OUTCOME_COLORS = {"reached": "tab:green", "stuck": "tab:red", "timeout": "tab:orange", "collision": "0.6"}


def snapshot_indices(traj, k: int = 6, *, t_end: float | None = None, by: str = "time") -> np.ndarray:
    """Indices of ``k`` samples of ``traj`` over [0, t_end] (default: the whole run).

    Evenly spaced in time (``by="time"``) or in configuration-space path length (``by="path"``).
    """
    t = np.asarray(traj.t)
    t_end = float(t[-1]) if t_end is None else float(t_end)
    if by == "time":
        return np.array([int(np.argmin(np.abs(t - s))) for s in np.linspace(0.0, t_end, k)])
    if by != "path":
        raise ValueError(f"by must be 'time' or 'path', got {by!r}")
    last = int(np.argmin(np.abs(t - t_end)))
    q = np.asarray(traj.q)[: last + 1]
    s = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(q, axis=0), axis=1))])
    return np.array([int(np.searchsorted(s, v * s[-1])) if v < 1 else last for v in np.linspace(0.0, 1.0, k)])


def save_figure(fig, path: str | Path, *, dpi: int = 90) -> Path:
    """Save ``fig`` as PNG (creating the directory) and close it."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=dpi, bbox_inches="tight")
    plt.close(fig)
    return path


def plot_D_runs(
    runs: Mapping[str, Any],
    *,
    title: str | None = None,
    marks: Mapping[str, Sequence[float]] | None = None,
    ylabel: str = "D(q(t))",
):
    """D(t) of several trajectories on one axis, with the line D = 0.

    ``marks`` adds dots at given times of a run (e.g. the snapshot instants).
    """
    fig, ax = plt.subplots(figsize=(6.4, 3.0))
    for label, tr in runs.items():
        (line,) = ax.plot(tr.t, tr.D, label=label, lw=1.5)
        if marks and label in marks:
            ts = np.asarray(marks[label], dtype=float)
            ax.plot(ts, np.interp(ts, tr.t, tr.D), "o", color=line.get_color(), ms=4)
    ax.axhline(0.0, color="k", lw=0.8, ls="--")
    ax.set_xlabel("t (s)")
    ax.set_ylabel(ylabel)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=9)
    if title:
        ax.set_title(title)
    fig.tight_layout()
    return fig


def field_grid(field, xs: np.ndarray, ys: np.ndarray, q_of_xy: Callable[[float, float], np.ndarray]):
    """D and min_i F_i of ``field`` on the grid ``xs × ys`` (arrays of shape (len(ys), len(xs)))."""
    D = np.empty((len(ys), len(xs)))
    F = np.empty_like(D)
    for a, y in enumerate(ys):
        for b, x in enumerate(xs):
            ev = field.evaluate(q_of_xy(x, y), full_jacobian=False)
            D[a, b] = ev.D
            F[a, b] = float(np.min(ev.values))
    return D, F


def _draw_region(ax, xs, ys, D, F=None):
    """Gray: D < 0 (the obstacle as the controller sees it); dark gray: min F < 0."""
    X, Y = np.meshgrid(xs, ys)
    ax.contourf(X, Y, (D < 0).astype(float), levels=[0.5, 1.5], colors=["0.78"])
    if F is not None and np.any(F < 0):
        ax.contourf(X, Y, (F < 0).astype(float), levels=[0.5, 1.5], colors=["0.45"])
    if np.any(D < 0) and np.any(D > 0):
        ax.contour(X, Y, D, levels=[0.0], colors="0.3", linewidths=0.8)


def plot_vector_fields(panels: Sequence[Mapping], *, goal: Sequence[float], region=None, extent=None):
    """Side-by-side vector fields u(q) of planar controllers (paper Fig. 1).

    Each panel is a mapping with ``title``, ``X``, ``Y`` (grid), ``U``, ``V`` (the field;
    NaN where undefined) and optionally ``spurious`` (k × 2 points drawn in cyan).
    ``region = (xs, ys, D, F)`` draws the obstacle (see :func:`field_grid`). Arrows are
    normalised (direction only); their colour is the speed ‖u‖.
    """
    fig, axes = plt.subplots(1, len(panels), figsize=(5.2 * len(panels), 4.6), squeeze=False)
    for ax, p in zip(axes[0], panels, strict=False):
        if region is not None:
            _draw_region(ax, *region)
        U, V = np.asarray(p["U"]), np.asarray(p["V"])
        sp = np.hypot(U, V)
        with np.errstate(invalid="ignore", divide="ignore"):
            Un, Vn = U / sp, V / sp
        q = ax.quiver(p["X"], p["Y"], Un, Vn, sp, cmap="viridis", scale=32, width=0.004, clim=(0.0, 1.0))
        _finish_plane_axes(ax, p, goal, extent, labels=True)
    fig.colorbar(q, ax=axes[0].tolist(), shrink=0.8, label="‖u‖ (m/s)")
    return fig


def _finish_plane_axes(ax, panel: Mapping, goal: Sequence[float], extent, *, labels: bool) -> None:
    """Spurious points (cyan), goal (green), equal aspect, limits, title, axis labels, legend."""
    sp_pts = np.asarray(panel.get("spurious", np.zeros((0, 2)))).reshape(-1, 2)
    if sp_pts.size:
        ax.plot(
            sp_pts[:, 0],
            sp_pts[:, 1],
            "o",
            color="cyan",
            mec="k",
            ms=7,
            label="spurious attractive point" if labels else None,
        )
    ax.plot(goal[0], goal[1], "o", color="limegreen", mec="k", ms=9, label="goal" if labels else None)
    ax.set_aspect("equal")
    if extent is not None:
        ax.set_xlim(extent[0], extent[1])
        ax.set_ylim(extent[2], extent[3])
    ax.set_title(panel["title"], fontsize=10)
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.legend(loc="lower right", fontsize=7)


def plot_start_grid(panels: Sequence[Mapping], *, goal: Sequence[float], region=None, extent=None):
    """Outcome of every start of a grid (reached / stuck / timeout / in collision).

    Each panel: ``title``, ``starts`` (k × 2), ``status`` (k strings) and optionally
    ``paths`` (list of (K, 2) arrays, drawn faintly).
    """
    fig, axes = plt.subplots(1, len(panels), figsize=(5.0 * len(panels), 4.4), squeeze=False)
    for ax, p in zip(axes[0], panels, strict=False):
        if region is not None:
            _draw_region(ax, *region)
        for path, st in zip(p.get("paths", []), p["status"], strict=False):
            if path is not None and len(path):
                sub = np.vstack([path[::4], path[-1:]])  # decimated: keeps the PNG small
                ax.plot(sub[:, 0], sub[:, 1], color=_OUTCOME_COLORS.get(st, "k"), lw=0.5, alpha=0.35)
        starts = np.asarray(p["starts"])
        status = np.asarray(p["status"])
        for st, col in _OUTCOME_COLORS.items():
            sel = status == st
            if np.any(sel):
                ax.plot(starts[sel, 0], starts[sel, 1], "o", color=col, ms=4, label=f"{st} ({int(sel.sum())})")
        _finish_plane_axes(ax, p, goal, extent, labels=False)
    fig.tight_layout()
    return fig


def _time_colors(k: int):
    """Red (first) → blue (last), as in the paper's Fig. 2."""
    return [plt.cm.coolwarm_r(v) for v in np.linspace(0.0, 1.0, k)] if k > 1 else ["tab:red"]


def plot_arm_snapshots(
    runs: Mapping[str, Any],
    points_fn: Callable[[np.ndarray], np.ndarray],
    *,
    circles: Sequence[tuple[Sequence[float], float]] = (),
    indices: Mapping[str, Sequence[int]],
    link_width: float = 6.0,
    lim=(-1.0, 3.0, -1.0, 3.0),
):
    """Planar-arm snapshots and joint-centre paths, one column per run (paper Fig. 2).

    Snapshots in the top row, the path of the joint centres in the bottom row. ``points_fn(q)``
    gives the (k × 2) chain points.
    """
    names = list(runs)
    fig, axes = plt.subplots(2, len(names), figsize=(4.2 * len(names), 8.0), squeeze=False)
    for c, name in enumerate(names):
        tr = runs[name]
        idx = list(indices[name])
        cols = _time_colors(len(idx))
        for r in range(2):
            ax = axes[r, c]
            for centre, radius in circles:
                ax.add_patch(_Circle((centre[0], centre[1]), radius, color="0.2", zorder=1))
            ax.set_aspect("equal")
            ax.set_xlim(lim[0], lim[1])
            ax.set_ylim(lim[2], lim[3])
            ax.grid(alpha=0.3)
        for k, col in zip(idx, cols, strict=False):
            pts = points_fn(tr.q[k])
            axes[0, c].plot(
                pts[:, 0],
                pts[:, 1],
                "-",
                color=col,
                lw=link_width,
                alpha=0.75,
                solid_capstyle="butt",
                label=f"t = {tr.t[k]:.1f} s",
            )
            axes[0, c].plot(pts[:-1, 0], pts[:-1, 1], "o", color="k", ms=3)
        allpts = np.array([points_fn(q) for q in tr.q[: idx[-1] + 1]])
        for j in range(1, allpts.shape[1]):
            axes[1, c].plot(
                allpts[:, j, 0], allpts[:, j, 1], lw=1.2, label="tip" if j == allpts.shape[1] - 1 else f"joint {j + 1}"
            )
        for k, col in zip(idx, cols, strict=False):
            pts = points_fn(tr.q[k])
            axes[1, c].plot(pts[1:, 0], pts[1:, 1], "o", color=col, ms=4)
        axes[0, c].set_title(f"{name}: {tr.status}", fontsize=10)
        axes[1, c].set_title("path of the joint centres and the tip", fontsize=9)
        axes[0, c].legend(fontsize=7, loc="lower left")
        axes[1, c].legend(fontsize=7, loc="lower left")
    fig.tight_layout()
    return fig


def cspace_slice(field, q_fixed: np.ndarray, i: int, j: int, xs: np.ndarray, ys: np.ndarray):
    """D and min F on a 2-D slice of configuration space through ``q_fixed``.

    Along coordinates ``i`` (x axis, values ``xs``) and ``j`` (y axis, values ``ys``).
    """
    q = np.array(q_fixed, dtype=float)

    def q_of(x, y):
        q[i], q[j] = x, y
        return q

    return field_grid(field, xs, ys, q_of)


def plot_cspace_slices(
    slices: Sequence[Mapping],
    *,
    xs: np.ndarray,
    ys: np.ndarray,
    xlabel: str,
    ylabel: str,
    goal_xy: Sequence[float] | None = None,
    ncols: int = 3,
    title: str | None = None,
):
    """Configuration-space slices (paper Fig. 3).

    Each slice: ``title``, ``D``, ``F`` (grids), ``point`` (current (x, y)) and optionally
    ``path`` (K × 2 projected path so far). Light gray: D < 0; dark gray: min F < 0 (collision
    or joint limit).
    """
    n = len(slices)
    nrows = int(np.ceil(n / ncols))
    fig, axes = plt.subplots(nrows, ncols, figsize=(3.4 * ncols, 3.3 * nrows), squeeze=False)
    cols = _time_colors(n)
    for k, (ax, s) in enumerate(zip(axes.flat, slices, strict=False)):
        _draw_region(ax, xs, ys, s["D"], s.get("F"))
        if s.get("path") is not None:
            ax.plot(s["path"][:, 0], s["path"][:, 1], "-", color="k", lw=0.8, alpha=0.6)
        ax.plot(*s["point"], "o", color=cols[k], mec="k", ms=8)
        if goal_xy is not None:
            ax.plot(*goal_xy, "s", color="limegreen", mec="k", ms=6)
        ax.set_xlim(xs[0], xs[-1])
        ax.set_ylim(ys[0], ys[-1])
        ax.set_title(s["title"], fontsize=9)
        ax.set_xlabel(xlabel, fontsize=8)
        ax.set_ylabel(ylabel, fontsize=8)
        ax.tick_params(labelsize=7)
    for ax in list(axes.flat)[n:]:
        ax.axis("off")
    if title:
        fig.suptitle(title, fontsize=9)
        fig.tight_layout(rect=(0.0, 0.0, 1.0, 0.96))
    else:
        fig.tight_layout()
    return fig


def obstacle_outline(obstacle, axes: tuple[int, int] = (0, 1), *, samples: int = 48) -> np.ndarray:
    """Outline (k × 2) of the projection of an obstacle onto two world axes (0 = x, 1 = y, 2 = z).

    The shape draws itself: :meth:`~ccbf_manip.scene.Obstacle.outline`.
    """
    return obstacle.outline(axes, samples=samples)


#: Font sizes (pt) of the drone views (paper Figs. 6–7). The first release used 6 pt ticks and
#: 7 pt labels: at the 90 dpi of save_figure that is a 7.5 px em (6/72 × 90), too small to read
#: (the figures must read at page size). 9 pt ticks / 10 pt labels give an 11 / 12.5 px em; the panels grew from 2.9 to
#: 3.1 in to make room for them (tests/test_plots.py checks the sizes and that tick labels do not overlap).
DRONE_TICK_PT = 9
DRONE_LABEL_PT = 10


def plot_drone_views(
    traj,
    scene,
    *,
    n_drones: int,
    radius: float,
    goal: np.ndarray,
    indices: Sequence[int],
    colors: Sequence | None = None,
    box=None,
    title: str | None = None,
    views=("top", "side"),
):
    """Top, side and front views of point drones at several instants (paper Figs. 6–7).

    Top (x, y), side (y, z) and front (x, z).

    Columns are instants (``indices`` of ``traj``); each panel shows the obstacles' projections
    in black, the path of every drone so far, the drone (a disc of ``radius``) and its set-point
    (small square). ``box = (lower, upper)`` draws the workspace bounds.
    """
    colors = colors or ["tab:red", "tab:green", "tab:blue", "gold", "tab:purple", "tab:cyan", "tab:brown"]
    axes_of = {"top": (0, 1), "side": (1, 2), "front": (0, 2)}
    labels = {0: "x (m)", 1: "y (m)", 2: "z (m)"}
    idx = list(indices)
    if box is not None:
        lo, hi = np.asarray(box[0], dtype=float), np.asarray(box[1], dtype=float)
        ratios = [(hi[axes_of[v][1]] - lo[axes_of[v][1]]) / (hi[axes_of[v][0]] - lo[axes_of[v][0]]) for v in views]
    else:
        ratios = [1.0] * len(views)
    fig, axes = plt.subplots(
        len(views),
        len(idx),
        figsize=(3.1 * len(idx), 3.1 * sum(ratios) + 1.2),
        squeeze=False,
        gridspec_kw={"height_ratios": ratios},
    )
    Q = np.asarray(traj.q).reshape(len(traj.t), n_drones, 3)
    G = np.asarray(goal).reshape(n_drones, 3)
    for r, view in enumerate(views):
        a, b = axes_of[view]
        for c, k in enumerate(idx):
            ax = axes[r, c]
            for obs in scene:
                ax.add_patch(_Polygon(obs.outline((a, b)), closed=True, color="0.1", alpha=0.55, lw=0))
            for d in range(n_drones):
                col = colors[d % len(colors)]
                ax.plot(Q[: k + 1, d, a], Q[: k + 1, d, b], "-", color=col, lw=1.0)
                ax.add_patch(_Circle((Q[k, d, a], Q[k, d, b]), radius, facecolor=col, edgecolor="k", lw=0.6, zorder=3))
                ax.plot(G[d, a], G[d, b], "s", color=col, mec="k", ms=5, zorder=4)
            if box is not None:
                lo, hi = np.asarray(box[0]), np.asarray(box[1])
                ax.set_xlim(lo[a], hi[a])
                ax.set_ylim(lo[b], hi[b])
            ax.set_aspect("equal")
            ax.tick_params(labelsize=DRONE_TICK_PT)
            ax.set_xlabel(labels[a], fontsize=DRONE_LABEL_PT)
            ax.set_ylabel(labels[b], fontsize=DRONE_LABEL_PT)
            if r == 0:
                ax.set_title(f"t = {traj.t[k]:.1f} s", fontsize=DRONE_LABEL_PT + 1)
    handles = [
        plt.Line2D([], [], marker="o", ls="", color=colors[d % len(colors)], mec="k", label=f"drone {d}")
        for d in range(n_drones)
    ]
    fig.legend(handles=handles, loc="lower center", ncol=n_drones, fontsize=DRONE_LABEL_PT, frameon=False)
    if title:
        fig.suptitle(title, fontsize=DRONE_LABEL_PT + 2)
    fig.tight_layout(rect=(0.0, 0.4 / fig.get_figheight(), 1.0, 1.0), h_pad=1.0)  # 0.4 in for the legend row
    return fig
