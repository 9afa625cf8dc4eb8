r"""Escape sweep reports: per-controller outcome table, JSON file and plot.

Per controller, over the scenes the OMPL oracle solved (scenes it did not solve are listed
separately and counted against no controller; with the oracle off every scene counts):
reached / stuck / timeout / penetration (% of counted scenes), median time to goal and mean
joint-space path length (over reached runs), filter fallbacks and Ω switches. The planner's
own row gives the share of scenes solved and its median / p95 planning time (what a user would
pay for a planned path instead of a reactive filter) and its path length after shortcutting.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import numpy as np

from .._optional import require
from .rollout import CONTROLLERS
from .runner import SuiteResult

__all__ = ["format_table", "plot", "summarize", "write_json"]

_OUTCOMES = ("reached", "stuck", "timeout")


def _as_dict(result: SuiteResult | dict[str, Any]) -> dict[str, Any]:
    return result.to_dict() if isinstance(result, SuiteResult) else result


def _median(x: list[float]) -> float:
    return float(np.median(x)) if x else math.nan


def _p95(x: list[float]) -> float:
    return float(np.percentile(x, 95)) if x else math.nan


def summarize(result: SuiteResult | dict[str, Any]) -> dict[str, Any]:
    """Summary dict: ``controllers`` (one entry each), ``planner``, ``unsolvable`` (scene indices)."""
    data = _as_dict(result)
    scenes = data["scenes"]
    unsolvable = [int(s["spec"]["index"]) for s in scenes if s.get("oracle") and not s["oracle"]["found"]]
    counted = {int(s["spec"]["index"]) for s in scenes} - set(unsolvable)
    out: dict[str, Any] = {
        "robot": data["robot"],
        "suite": data["suite"],
        "seed": data["seed"],
        "scenes": len(scenes),
        "counted": len(counted),
        "unsolvable": unsolvable,
        "controllers": {},
    }
    for c in data["controllers"]:
        rows = [r for r in data["rollouts"] if r["controller"] == c and int(r["index"]) in counted]
        n = len(rows)
        reached = [r for r in rows if r["status"] == "reached"]
        entry: dict[str, Any] = {"label": CONTROLLERS.get(c, c), "n": n}
        for o in _OUTCOMES:
            entry[o] = 100.0 * sum(r["status"] == o for r in rows) / n if n else math.nan
        entry["penetration"] = 100.0 * sum(bool(r["penetration"]) for r in rows) / n if n else math.nan
        entry["median_time_to_goal"] = _median([r["time_to_goal"] for r in reached])
        entry["mean_path_length"] = float(np.mean([r["path_length"] for r in reached])) if reached else math.nan
        entry["fallbacks"] = int(sum(r["fallbacks"] for r in rows))
        entry["switches"] = int(sum(r["switches"] for r in rows))
        entry["failed"] = [int(r["index"]) for r in rows if r["status"] != "reached"]
        out["controllers"][c] = entry
    oracle = [s["oracle"] for s in scenes if s.get("oracle")]
    times = [o["time"] for o in oracle]
    found = [o for o in oracle if o["found"]]
    out["planner"] = {
        "n": len(oracle),
        "found": 100.0 * len(found) / len(oracle) if oracle else math.nan,
        "median_time": _median(times),
        "p95_time": _p95(times),
        "mean_path_length": float(np.mean([o["path_length"] for o in found])) if found else math.nan,
    }
    return out


def _f(v: float, spec: str = ".1f") -> str:
    return "—" if v is None or (isinstance(v, float) and not math.isfinite(v)) else format(v, spec)


def format_table(result: SuiteResult | dict[str, Any], *, summary: dict[str, Any] | None = None) -> str:
    """Markdown table of :func:`summarize` plus a line on unsolvable scenes."""
    s = summary if summary is not None else summarize(result)
    head = (
        "| controller | scenes | reached % | stuck % | timeout % | penetration % | median time to goal (s) "
        "| mean path length (rad) | planner time median / p95 (s) |"
    )
    lines = [
        f"{s['robot']} / {s['suite']}, seed {s['seed']}: {s['counted']} of {s['scenes']} scenes counted "
        f"(OMPL found no path in {len(s['unsolvable'])}: {s['unsolvable']})",
        "",
        head,
        "|---|---:|---:|---:|---:|---:|---:|---:|---:|",
    ]
    for c in s["controllers"].values():
        lines.append(
            f"| {c['label']} | {c['n']} | {_f(c['reached'])} | {_f(c['stuck'])} | {_f(c['timeout'])} | "
            f"{_f(c['penetration'])} | {_f(c['median_time_to_goal'], '.2f')} | "
            f"{_f(c['mean_path_length'], '.2f')} | — |"
        )
    p = s["planner"]
    if p["n"]:
        lines.append(
            f"| OMPL RRT-Connect (found %) | {p['n']} | {_f(p['found'])} | — | — | — | — | "
            f"{_f(p['mean_path_length'], '.2f')} | {_f(p['median_time'], '.3f')} / {_f(p['p95_time'], '.3f')} |"
        )
    return "\n".join(lines)


def write_json(result: SuiteResult | dict[str, Any], path: str | Path) -> Path:
    """Write the raw result and its summary to ``path`` (``{"summary": ..., "result": ...}``)."""
    path = Path(path)
    data = _as_dict(result)
    path.write_text(json.dumps({"summary": summarize(data), "result": data}, indent=1, default=_json_default))
    return path


def _json_default(o: Any) -> Any:
    if isinstance(o, (np.floating, np.integer)):
        return o.item()
    if isinstance(o, np.ndarray):
        return o.tolist()
    raise TypeError(f"not JSON-serialisable: {type(o).__name__}")


def plot(result: SuiteResult | dict[str, Any], path: str | Path) -> Path:
    """Outcome shares per controller (stacked bars) and times to goal beside planner times."""
    matplotlib = require("matplotlib", extra="plots", needed_by="ccbf_manip.escape.report.plot")
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    data = _as_dict(result)
    s = summarize(data)
    ctrls = list(s["controllers"])
    labels = [s["controllers"][c]["label"] for c in ctrls]
    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(10, 4))
    bottom = np.zeros(len(ctrls))
    colors = {"reached": "#4c9a2a", "stuck": "#d1495b", "timeout": "#edae49"}
    for o in _OUTCOMES:
        vals = np.array([s["controllers"][c][o] for c in ctrls])
        ax1.bar(labels, vals, bottom=bottom, label=o, color=colors[o])
        bottom += vals
    ax1.set_ylabel("% of counted scenes")
    ax1.set_title(f"{s['robot']} / {s['suite']} ({s['counted']} scenes)")
    ax1.legend(loc="lower right")
    counted = {int(sc["spec"]["index"]) for sc in data["scenes"]} - set(s["unsolvable"])
    series = [
        [
            r["time_to_goal"]
            for r in data["rollouts"]
            if r["controller"] == c and r["status"] == "reached" and int(r["index"]) in counted
        ]
        for c in ctrls
    ]
    names = list(labels)
    planner = [sc["oracle"]["time"] for sc in data["scenes"] if sc.get("oracle") and sc["oracle"]["found"]]
    if planner:
        series.append(planner)
        names.append("OMPL (planning)")
    ax2.boxplot([x if x else [math.nan] for x in series], tick_labels=names)
    ax2.set_ylabel("time to goal / planning time (s)")
    ax2.set_yscale("log")
    ax2.tick_params(axis="x", rotation=20)
    fig.tight_layout()
    path = Path(path)
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path
