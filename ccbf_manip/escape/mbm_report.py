r"""``ccbf-manip mbm``: MotionBenchMaker problems on Dask, the field's result table, JSON and plot.

Example::

    ccbf-manip mbm ../shared/mbm/panda/problems --robot ../shared/mbm/panda/panda.urdf \
        --srdf ../shared/mbm/panda/panda.srdf --package-dir ../shared/mbm/panda \
        --problems 1-5 --workers 2 --json panda.json --plot panda.png

Table (per scenario and overall, per controller): success % (MπNets / robometrics: goal
reached, no environment or self collision on the true geometry, no joint-limit violation),
collision %, joint-limit violations (runs), time to goal and path length (joint space, rad)
over the successful runs as ``mean ± std, median, 75 %, 98 %``; and the RRT-Connect row:
plan success % and planning time with the same statistics.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

__all__ = ["build_parser", "format_table", "main", "plot", "run_mbm", "summarize"]

RECORD_KEYS = (
    "scenario",
    "problem",
    "controller",
    "reached",
    "collided",
    "min_distance",
    "joint_limit_violation",
    "time_to_goal",
    "path_length",
    "wall_s",
)


def run_mbm(
    specs: Sequence[Any],
    controllers: Sequence[str],
    *,
    workers: int = 2,
    scheduler: str | None = None,
    progress: bool = True,
    partial: str | Path | None = None,
) -> dict[str, Any]:
    """Plan every problem and run every controller on it: ``{"plans": [...], "runs": [...], "wall_s"}``.

    ``partial``: a JSON file rewritten (as :func:`write_json`) after every result, so that an
    interrupted sweep keeps what it finished.
    """
    from .mbm import MBM_CONTROLLERS, plan_task, rollout
    from .runner import _bar, run_two_stage

    bad = [c for c in controllers if c not in MBM_CONTROLLERS]
    if bad or not controllers:
        raise ValueError(
            f"controllers must be a non-empty subset of {','.join(MBM_CONTROLLERS)}, got {list(controllers)}"
        )
    if workers < 0:
        raise ValueError(f"workers must be >= 0, got {workers}")
    t0 = time.perf_counter()
    first = [(plan_task, (s.to_dict(),), f"mbm-plan-{s.key}") for s in specs]

    def expand(planned: dict[str, Any]) -> list[Any]:
        key = f"{planned['spec']['scenario']}/{planned['spec']['problem']:04d}"
        return [(rollout, (planned, c), f"mbm-run-{key}-{c}") for c in controllers]

    bar = _bar(len(specs) * (1 + len(controllers)), progress, "mbm")
    seen: dict[str, list[Any]] = {"plans": [], "runs": []}

    def save(stage: int, value: dict[str, Any]) -> None:
        seen["plans" if stage == 1 else "runs"].append(value)
        if partial is not None:
            plans = [{k: v for k, v in p.items() if k != "path"} for p in seen["plans"]]
            snapshot = {"controllers": list(controllers), "plans": plans, "runs": seen["runs"]}
            write_json(snapshot | {"wall_s": time.perf_counter() - t0, "workers": workers}, partial)

    plans, runs = run_two_stage(first, expand, workers=workers, scheduler=scheduler, bar=bar, on_result=save)
    order = {c: k for k, c in enumerate(controllers)}
    plans.sort(key=lambda p: (p["spec"]["scenario"], p["spec"]["problem"]))
    runs.sort(key=lambda r: (r["scenario"], r["problem"], order[r["controller"]]))
    for p in plans:
        p.pop("path", None)  # large; the runs carry what the table needs
    return {
        "controllers": list(controllers),
        "plans": plans,
        "runs": runs,
        "workers": workers if scheduler is None else 0,
        "scheduler": scheduler,
        "wall_s": time.perf_counter() - t0,
    }


def _stats(x: list[float]) -> dict[str, float]:
    if not x:
        return {"n": 0, "mean": math.nan, "std": math.nan, "median": math.nan, "p75": math.nan, "p98": math.nan}
    a = np.asarray(x, dtype=float)
    return {
        "n": int(a.size),
        "mean": float(a.mean()),
        "std": float(a.std()),
        "median": float(np.median(a)),
        "p75": float(np.percentile(a, 75)),
        "p98": float(np.percentile(a, 98)),
    }


def _group(runs: list[dict[str, Any]]) -> dict[str, Any]:
    n = len(runs)
    ok = [r for r in runs if r.get("success")]
    return {
        "n": n,
        "success": 100.0 * len(ok) / n if n else math.nan,
        "collision": 100.0 * sum(bool(r["collided"]) for r in runs) / n if n else math.nan,
        "joint_limit_violations": int(sum(bool(r["joint_limit_violation"]) for r in runs)),
        "time_to_goal": _stats([r["time_to_goal"] for r in ok]),
        "path_length": _stats([r["path_length"] for r in ok]),
        "wall_s": _stats([r["wall_s"] for r in runs]),
    }


def summarize(result: dict[str, Any]) -> dict[str, Any]:
    """Per scenario and ``"overall"``: per controller a :func:`_group` dict, plus ``"rrt_connect"``."""
    scenarios = sorted({r["scenario"] for r in result["runs"]} | {p["spec"]["scenario"] for p in result["plans"]})
    out: dict[str, Any] = {}
    for sc in [*scenarios, "overall"]:
        runs = [r for r in result["runs"] if sc == "overall" or r["scenario"] == sc]
        plans = [p for p in result["plans"] if sc == "overall" or p["spec"]["scenario"] == sc]
        entry = {c: _group([r for r in runs if r["controller"] == c]) for c in result["controllers"]}
        found = [p for p in plans if p["oracle"]["found"]]
        entry["rrt_connect"] = {
            "n": len(plans),
            "success": 100.0 * len(found) / len(plans) if plans else math.nan,
            "plan_time": _stats([p["oracle"]["time"] for p in found]),
            "path_length": _stats([p["oracle"]["path_length"] for p in found]),
        }
        out[sc] = entry
    return out


def _f(v: Any, spec: str = ".1f") -> str:
    return "—" if v is None or (isinstance(v, float) and not math.isfinite(v)) else format(v, spec)


def _s(st: dict[str, float], spec: str = ".2f") -> str:
    if not st["n"]:
        return "—"
    return (
        f"{_f(st['mean'], spec)} ± {_f(st['std'], spec)}, {_f(st['median'], spec)}, "
        f"{_f(st['p75'], spec)}, {_f(st['p98'], spec)}"
    )


def format_table(result: dict[str, Any], *, summary: dict[str, Any] | None = None, title: str = "") -> str:
    """Markdown table of :func:`summarize` (one block per scenario, then overall)."""
    from .mbm import MBM_CONTROLLERS

    s = summary if summary is not None else summarize(result)
    head = (
        "| scenario | controller | runs | success % | collision % | joint-limit viol. | "
        "time to goal (s): mean ± std, median, 75 %, 98 % | path length (rad): mean ± std, median, 75 %, 98 % |"
    )
    lines = [title, ""] if title else []
    lines += [head, "|---|---|---:|---:|---:|---:|---|---|"]
    for sc, entry in s.items():
        for c in result["controllers"]:
            g = entry[c]
            lines.append(
                f"| {sc} | {MBM_CONTROLLERS.get(c, c)} | {g['n']} | {_f(g['success'])} | {_f(g['collision'])} | "
                f"{g['joint_limit_violations']} | {_s(g['time_to_goal'])} | {_s(g['path_length'])} |"
            )
        p = entry["rrt_connect"]
        lines.append(
            f"| {sc} | OMPL RRT-Connect alone (plan found %; planning time) | {p['n']} | {_f(p['success'])} | — | — | "
            f"{_s(p['plan_time'], '.3f')} | {_s(p['path_length'])} |"
        )
    return "\n".join(lines)


def write_json(result: dict[str, Any], path: str | Path) -> Path:
    """``{"records": [one per run], "plans": [...], "summary": {...}, "wall_s", "workers"}``."""
    path = Path(path)
    records = [
        {k: r.get(k) for k in RECORD_KEYS} | {"success": r.get("success"), "status": r.get("status")}
        for r in result["runs"]
    ]
    data = {
        "controllers": result["controllers"],
        "records": records,
        "runs": result["runs"],
        "plans": result["plans"],
        "summary": summarize(result),
        "wall_s": result["wall_s"],
        "workers": result["workers"],
    }
    path.write_text(json.dumps(data, indent=1, default=_json_default))
    return path


def _json_default(o: Any) -> Any:
    if isinstance(o, (np.floating, np.integer, np.bool_)):
        return o.item()
    if isinstance(o, np.ndarray):
        return o.tolist()
    raise TypeError(f"not JSON-serialisable: {type(o).__name__}")


def plot(result: dict[str, Any], path: str | Path, *, title: str = "") -> Path:
    """Success % per scenario per controller (grouped bars), RRT-Connect's plan success beside."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from .mbm import MBM_CONTROLLERS

    s = summarize(result)
    scen = [k for k in s if k != "overall"] + ["overall"]
    series = [(MBM_CONTROLLERS.get(c, c), [s[k][c]["success"] for k in scen]) for c in result["controllers"]]
    series.append(("OMPL RRT-Connect (plan found)", [s[k]["rrt_connect"]["success"] for k in scen]))
    fig, ax = plt.subplots(figsize=(max(6.0, 1.3 * len(scen)), 4))
    width = 0.8 / len(series)
    x = np.arange(len(scen))
    for k, (label, vals) in enumerate(series):
        ax.bar(x + (k - (len(series) - 1) / 2) * width, vals, width, label=label)
    ax.set_xticks(x, scen, rotation=20)
    ax.set_ylabel("success %")
    ax.set_ylim(0, 105)
    ax.set_title(title or "MotionBenchMaker")
    ax.legend(fontsize=7, loc="lower right")
    fig.tight_layout()
    path = Path(path)
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path


def build_parser() -> argparse.ArgumentParser:
    """Options of ``ccbf-manip mbm``."""
    from .mbm import COLLISION, DURATION, MBM_CONTROLLERS, PLAN_CHECKS, PLAN_TIME, SMOOTHING

    p = argparse.ArgumentParser(
        prog="ccbf-manip mbm",
        description="MotionBenchMaker problems (MoveIt scene and request YAML files) through the "
        "safety filters and OMPL RRT-Connect, on Dask.",
    )
    p.add_argument("directory", metavar="DIR", help="folder of scenario folders with sceneNNNN.yaml / requestNNNN.yaml")
    p.add_argument("--robot", required=True, metavar="URDF", help="the robot's URDF")
    p.add_argument("--srdf", help="the robot's SRDF (disabled self-collision pairs)")
    p.add_argument("--package-dir", action="append", default=[], metavar="DIR", help="where package:// resolves")
    p.add_argument("--controllers", default=",".join(MBM_CONTROLLERS), help="comma-separated (default: all)")
    p.add_argument("--problems", default="1-50", help="problem numbers, e.g. 1-50 or 1,3,7-9 (default 1-50)")
    p.add_argument("--scenarios", default="", help="comma-separated scenario names (default: all)")
    p.add_argument("--duration", type=float, default=DURATION, help=f"simulated horizon (s, default {DURATION:g})")
    p.add_argument("--plan-time", type=float, default=PLAN_TIME, help=f"OMPL time cap (s, default {PLAN_TIME:g})")
    p.add_argument(
        "--plan-checks", type=int, default=PLAN_CHECKS, help=f"OMPL budget in validity checks (default {PLAN_CHECKS})"
    )
    p.add_argument(
        "--collision",
        default=COLLISION,
        choices=("convex", "decomposed"),
        help=f"the filter's robot geometry (default {COLLISION}; decomposed: CoACD parts, slower)",
    )
    p.add_argument(
        "--smoothing", type=float, default=SMOOTHING, help=f"softmin h for every problem (m, default {SMOOTHING:g})"
    )
    p.add_argument("--workers", type=int, default=2, help="LocalCluster processes (default 2; 0: in this process)")
    p.add_argument("--scheduler", metavar="tcp://HOST:8786", help="use an existing Dask scheduler")
    p.add_argument(
        "--json", metavar="OUT", help="write one record per run (and the summary) as JSON, updated as runs finish"
    )
    p.add_argument("--plot", metavar="OUT", help="save the success plot (PNG/PDF/SVG)")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    return p


def main(argv: Sequence[str] | None = None) -> int:
    """Run ``ccbf-manip mbm``; 0 on success, 2 on bad arguments or files."""
    args = build_parser().parse_args(list(sys.argv[1:] if argv is None else argv))
    from ..exceptions import CCBFError
    from .mbm import discover, parse_problems

    try:
        if not (args.duration > 0 and args.plan_time > 0 and args.plan_checks > 0 and args.smoothing > 0):
            raise ValueError("--duration, --plan-time, --plan-checks and --smoothing must be > 0")
        specs = discover(
            args.directory,
            urdf=args.robot,
            srdf=args.srdf,
            package_dirs=args.package_dir,
            problems=parse_problems(args.problems),
            scenarios=[s.strip() for s in args.scenarios.split(",") if s.strip()] or None,
            duration=args.duration,
            plan_time=args.plan_time,
            plan_checks=args.plan_checks,
            collision=args.collision,
            smoothing=args.smoothing,
        )
        controllers = [c.strip() for c in args.controllers.split(",") if c.strip()]
        result = run_mbm(
            specs,
            controllers,
            workers=args.workers,
            scheduler=args.scheduler,
            progress=not args.quiet,
            partial=args.json,
        )
    except (ValueError, FileNotFoundError, CCBFError) as exc:
        print(f"ccbf-manip mbm: error: {exc}", file=sys.stderr)
        return 2
    title = f"{Path(args.robot).stem}: {len(specs)} problems ({args.problems}) × {len(controllers)} controllers"
    print(format_table(result, title=title))
    per = result["wall_s"] / max(len(specs), 1)
    how = f"{result['workers']} Dask workers" if result["workers"] else (args.scheduler or "in-process")
    print(f"\nwall time {result['wall_s']:.1f} s ({how}), {per:.1f} s per problem (plan + all controllers)")
    if args.json:
        print(f"wrote {write_json(result, args.json)}")
    if args.plot:
        print(f"wrote {plot(result, args.plot, title=title)}")
    return 0
