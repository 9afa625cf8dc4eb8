r"""Scenario files: a robot, its obstacles, start, goal, field, controller, nominal and simulation options.

``ccbf-manip demo NAME`` and ``ccbf-manip run FILE.toml`` load them with :func:`load_scenario`
(re-exported by :mod:`ccbf_manip.scenarios.demos`); the demos' files are
``ccbf_manip/scenarios/*.toml``.

Format (every section but ``[[obstacle]]`` is optional unless noted)::

    [demo]                      # name, title, description (free text)
    [robot]                     # required: name = "panda" (registry or a cell: "dual_panda") or urdf = "file.urdf"
                                # srdf, package_dirs, locked_joints, collision = "convex"
                                # base = "fixed" | "free" | "planar", grippers = "locked" | "free"
                                # disable_collisions = [["linkA", "linkB"], ...]
    [start]  q = [...]          # required (size nq)
    [goal]   q = [...]          # required (size nq)
    [field]                     # smoothing h, margin δ or clearance (δ = h ln m + clearance),
                                # self_collision, joint_limits, joint_limit_gain, squared
    [controller]                # alpha = η (α(D) = −η D), beta = [a, b] (β(D) = a − b D),
                                # velocity_limit = "urdf" | number | [..], omega_pairs = [[i, j], ...],
                                # omega_sign = ±1, circulation = true
    [nominal]                   # gain c, power p (V = Σ c|e_i|^p), saturation (‖u_d‖∞ cap)
    [simulation]                # dt, duration, goal_tolerance, stuck_speed, stuck_time
    [viewer]                    # camera = [x, y, z], frame = "tool0"
    [[obstacle]]                # see ccbf_manip.io.scene_file (sphere, box, cylinder, capsule, mesh)
    [[attach]]                  # obstacle = "box" (an [[obstacle]] name: held, not an obstacle),
                                # frame = "panda_hand_tcp", pose = [x, y, z] (in frame; default:
                                # where it is at [start] q), touch_links = [...] (ccbf_manip.attach)

Errors name the file, the section and the key (:class:`~ccbf_manip.exceptions.ScenarioFormatError`);
obstacle errors come from :mod:`ccbf_manip.io.scene_file` with a line number.
"""

from __future__ import annotations

import math
import re
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from ..combine import load_cell
from ..control.filter import CCBFController
from ..control.gains import LinearAlpha, LinearBeta
from ..exceptions import ScenarioFormatError
from ..field import DistanceField
from ..nominal import GoalPotential
from ..omega import default_omega, omega_from_pairs
from ..registry import is_cell
from ..robot import Robot, load_robot
from ..scenarios.paper import DemoScenario
from ..scene import Scene
from .scene_file import scene_from_dict, scene_from_toml_data
from .toml_locator import TomlLocator

try:  # Python >= 3.11
    import tomllib
except ModuleNotFoundError:  # pragma: no cover
    import tomli as tomllib

__all__ = ["ScenarioFormatError", "load_scenario"]

_SECTIONS = {
    "demo": {"name", "title", "description"},
    "robot": {
        "name",
        "urdf",
        "srdf",
        "package_dirs",
        "locked_joints",
        "collision",
        "posture",
        "disable_collisions",
        "base",
        "grippers",
    },
    "start": {"q"},
    "goal": {"q"},
    "field": {"smoothing", "margin", "clearance", "self_collision", "joint_limits", "joint_limit_gain", "squared"},
    "controller": {"alpha", "beta", "velocity_limit", "omega_pairs", "omega_sign", "circulation"},
    "nominal": {"gain", "power", "saturation"},
    "simulation": {"dt", "duration", "goal_tolerance", "stuck_speed", "stuck_time"},
    "viewer": {"camera", "frame"},
    "obstacle": None,  # checked by ccbf_manip.io.scene_file
    "attach": None,  # checked by _attach
}


class _Source:
    """The scenario's name in messages and the lines of its keys (a file's; none for a mapping)."""

    def __init__(self, name: str, *, path: Path | None = None, locator: TomlLocator | None = None) -> None:
        self.name, self.path, self.locator = name, path, locator
        self.overridden: set[tuple[str, str]] = set()  # section__key overrides: not in the file

    def __str__(self) -> str:
        return self.name

    def line(self, section: str, key: str | None = None) -> int | None:
        """Line of ``[section] key`` (of the header if the key is absent) in the file, if known."""
        if self.locator is None or (key is not None and (section, key) in self.overridden):
            return None
        return self.locator.table(section, key)

    def where(self, section: str, key: str | None = None) -> str:
        """``"<file>, line <n>"`` (or ``"<file>"`` when the line is unknown)."""
        line = self.line(section, key)
        return f"{self.name}, line {line}" if line is not None else self.name

    def error(self, message: str, *, section: str | None = None, key: str | None = None) -> ScenarioFormatError:
        """``"<where>: <message>"`` with the file, line and key attached."""
        line = self.line(section, key) if section is not None else None
        prefix = f"{self.name}, line {line}" if line is not None else self.name
        return ScenarioFormatError(f"{prefix}: {message}", path=self.path, line=line, key=key)


def _fail(src: _Source, section: str, key: str | None, msg: str) -> ScenarioFormatError:
    where = f"[{section}]" + (f" {key}" if key else "")
    return src.error(f"{where}: {msg}", section=section, key=key)


def _flag(src: _Source, section: str, key: str, value: Any) -> bool:
    if not isinstance(value, bool):
        raise _fail(src, section, key, f"must be true or false, got {value!r}")
    return value


def _text(src: _Source, section: str, key: str, value: Any) -> str:
    if not isinstance(value, str):
        raise _fail(src, section, key, f"must be a string, got {value!r}")
    return value


def _texts(src: _Source, section: str, key: str, value: Any) -> list[str]:
    if not (isinstance(value, (list, tuple)) and all(isinstance(v, str) for v in value)):
        raise _fail(src, section, key, f"must be a list of strings, got {value!r}")
    return list(value)


def _vector(src: _Source, section: str, key: str, value: Any, n: int | None = None) -> np.ndarray:
    flat = value if isinstance(value, (list, tuple)) else []
    try:
        if isinstance(value, (str, bytes)) or any(isinstance(v, (bool, str)) for v in flat):
            raise TypeError  # np.asarray would turn true into 1.0 and "1" into 1.0
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise _fail(src, section, key, f"must be a list of numbers, got {value!r}") from None
    if arr.ndim != 1 or (n is not None and arr.size != n) or not np.all(np.isfinite(arr)):
        exp = f" of {n} finite numbers" if n is not None else " of finite numbers"
        raise _fail(src, section, key, f"must be a list{exp}, got {value!r}")
    return arr


def _number(src: _Source, section: str, key: str, value: Any, *, positive: bool = True) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise _fail(src, section, key, f"must be a number, got {value!r}")
    if positive and not value > 0:
        raise _fail(src, section, key, f"must be > 0, got {value!r}")
    return float(value)


def load_scenario(
    source: str | Path | Mapping[str, Any],
    *,
    base_dir: str | Path | None = None,
    duration: float | None = None,
    **overrides: Any,
) -> DemoScenario:
    """Build a :class:`DemoScenario` from a scene file (or an already-parsed mapping).

    Args:
        source:
            A TOML file path, or a mapping with the same structure.
        base_dir:
            Directory for relative paths in a mapping (URDF, meshes); a file's own directory
            otherwise.
        duration:
            Override ``[simulation] duration``.
        overrides:
            ``section__key=value`` overrides, e.g. ``controller__beta=[0.4, 8.0]``.

    Raises:
        ScenarioFormatError:
            Unknown sections or keys, wrong types, missing start/goal, bad sizes — naming the file,
            the section and the key. Obstacle errors come from :mod:`ccbf_manip.io.scene_file`
            with a line number. Assumption checks of the controller (β(0) < r, β(D(q_g)) < 0)
            raise ValueError with the values involved.
    """
    if isinstance(source, Mapping):
        data = {k: (dict(v) if isinstance(v, Mapping) else v) for k, v in source.items()}
        src = _Source("<scenario>")
        base = Path(base_dir) if base_dir is not None else Path.cwd()
        scene = scene_from_dict(data, base_dir=base) if data.get("obstacle") else Scene()
        path = None
    else:
        path = Path(source)
        if not path.is_file():
            raise FileNotFoundError(f"scene file not found: {path}")
        text = path.read_text(encoding="utf-8")
        try:
            data = tomllib.loads(text)
        except tomllib.TOMLDecodeError as exc:
            m = re.search(r"line (\d+)", str(exc))
            line = int(m.group(1)) if m else None
            raise ScenarioFormatError(f"{path}: invalid TOML: {exc}", path=path, line=line) from None
        entries = data.get("obstacle", [])
        src = _Source(
            str(path), path=path, locator=TomlLocator(text, len(entries) if isinstance(entries, list) else -1)
        )
        base = path.parent
        scene = scene_from_toml_data(data, text=text, path=path) if data.get("obstacle") else Scene()
    for key, value in overrides.items():
        if "__" not in key:
            raise TypeError(f"unexpected override {key!r}; use section__key=value")
        sec, k = key.split("__", 1)
        data.setdefault(sec, {})[k] = value
        src.overridden.add((sec, k))
    for sec, value in data.items():
        if sec not in _SECTIONS:
            raise src.error(f"unknown section [{sec}]; known: {', '.join(sorted(_SECTIONS))}", section=sec)
        allowed = _SECTIONS[sec]
        if allowed is None:
            continue
        if not isinstance(value, Mapping):
            raise src.error(f"[{sec}] must be a table", section=sec)
        bad = sorted(set(value) - allowed)
        if bad:
            raise _fail(src, sec, bad[0], f"unknown key; allowed: {', '.join(sorted(allowed))}")
    for sec in ("robot", "start", "goal"):
        if sec not in data:
            raise src.error(f"missing required section [{sec}]")

    robot = _load_robot(src, data["robot"], base)
    q0 = _vector(src, "start", "q", data["start"].get("q"), robot.nq)
    goal = _vector(src, "goal", "q", data["goal"].get("q"), robot.nq)
    q0 = robot.check_configuration(q0, name=f"{src.where('start', 'q')}: [start] q")
    goal = robot.check_configuration(goal, name=f"{src.where('goal', 'q')}: [goal] q")
    _attach(src, data.get("attach", []), robot, scene, q0)

    fopt = dict(data.get("field", {}))
    h = _number(src, "field", "smoothing", fopt.get("smoothing", 0.01))
    field_kw: dict[str, Any] = dict(
        smoothing=h,
        self_collision=_flag(src, "field", "self_collision", fopt.get("self_collision", True)),
        joint_limits=_flag(src, "field", "joint_limits", fopt.get("joint_limits", True)),
        squared=_flag(src, "field", "squared", fopt.get("squared", False)),
    )
    if "joint_limit_gain" in fopt:
        field_kw["joint_limit_gain"] = _number(src, "field", "joint_limit_gain", fopt["joint_limit_gain"])
    if "margin" in fopt and "clearance" in fopt:
        raise _fail(src, "field", "margin", "give margin or clearance, not both")
    dfield = DistanceField(robot, scene, **field_kw)  # δ = h ln m by default
    if "margin" in fopt or "clearance" in fopt:
        margin = (
            _number(src, "field", "margin", fopt["margin"], positive=False)
            if "margin" in fopt
            else h * math.log(dfield.m) + _number(src, "field", "clearance", fopt["clearance"], positive=False)
        )
        dfield = DistanceField(robot, scene, margin=margin, **field_kw)

    copt = dict(data.get("controller", {}))
    eta = _number(src, "controller", "alpha", copt.get("alpha", 1.0))
    beta = copt.get("beta", [0.5, None])
    if not isinstance(beta, (list, tuple)) or len(beta) != 2:
        raise _fail(src, "controller", "beta", f"must be [a, b] (β(D) = a − b·D), got {beta!r}")
    a = _number(src, "controller", "beta", beta[0])
    Dg = dfield(goal).D
    b = _number(src, "controller", "beta", beta[1]) if beta[1] is not None else a / (0.5 * Dg) if Dg > 0 else None
    if b is None:
        raise _fail(src, "controller", "beta", f"D(q_goal) = {Dg:.4g} ≤ 0: the goal is not collision-free")
    vlim = copt.get("velocity_limit", "urdf")
    if isinstance(vlim, list):
        vlim = _vector(src, "controller", "velocity_limit", vlim, robot.nv)
    elif vlim != "urdf":
        vlim = _number(src, "controller", "velocity_limit", vlim)
    if "omega_pairs" in copt:
        try:
            omega = omega_from_pairs(robot.nv, [tuple(p) for p in copt["omega_pairs"]])
        except (TypeError, ValueError) as exc:
            raise _fail(src, "controller", "omega_pairs", str(exc)) from None
    else:
        omega = default_omega(robot.nv)
    sign = copt.get("omega_sign", 1)
    if isinstance(sign, bool) or sign not in (1, -1):
        raise _fail(src, "controller", "omega_sign", f"must be 1 or -1, got {sign!r}")
    omega = sign * omega
    ctrl_kw = dict(omega=omega, alpha=LinearAlpha(eta), beta=LinearBeta(a, b), velocity_limit=vlim)
    ccbf = CCBFController(dfield, circulation=True, goal=goal, **ctrl_kw)
    cbf = CCBFController(dfield, circulation=False, goal=goal, **ctrl_kw)

    nopt = dict(data.get("nominal", {}))
    sat = nopt.get("saturation", 1.0)
    nominal = GoalPotential(
        goal,
        gain=_number(src, "nominal", "gain", nopt.get("gain", 0.5)),
        power=_number(src, "nominal", "power", nopt.get("power", 2.0)),
        saturation=None if sat in (None, False, 0) else _number(src, "nominal", "saturation", sat),
        robot=robot,
    )
    sopt = dict(data.get("simulation", {}))
    dt = _number(src, "simulation", "dt", sopt.pop("dt", 0.01))
    dur = _number(src, "simulation", "duration", sopt.pop("duration", 20.0)) if duration is None else float(duration)
    sim_options = {k: _number(src, "simulation", k, v) for k, v in sopt.items()}
    sim_options.setdefault("goal_tolerance", 0.02)

    demo = dict(data.get("demo", {}))
    if "circulation" in copt:
        _flag(src, "controller", "circulation", copt["circulation"])
    for key in ("name", "title", "description"):
        if key in demo:
            _text(src, "demo", key, demo[key])
    vopt = dict(data.get("viewer", {}))
    if "frame" in vopt:
        _text(src, "viewer", "frame", vopt["frame"])
    if "camera" in vopt:
        vopt["camera"] = _vector(src, "viewer", "camera", vopt["camera"], 3).tolist()
    name = str(demo.get("name", path.stem if path else "scenario"))
    notes = {
        "h": h,
        "margin": dfield.margin,
        "m": dfield.m,
        "eta": eta,
        "beta": (a, b),
        "D_goal": Dg,
        "D_start": dfield(q0).D,
        "velocity_limit": vlim,
        "omega_pairs": copt.get("omega_pairs", "default"),
        "self_collision": field_kw["self_collision"],
    }
    return DemoScenario(
        name=name,
        robot=robot,
        scene=scene,
        field=dfield,
        ccbf=ccbf,
        cbf=cbf,
        nominal=nominal,
        q0=q0,
        goal=goal,
        dt=dt,
        duration=dur,
        sim_options=sim_options,
        notes=notes,
        title=str(demo.get("title", name)),
        description=str(demo.get("description", "")),
        viewer_options=vopt,
        source=path,
    )


def _load_robot(src: _Source, ropt: Mapping[str, Any], base: Path) -> Robot:
    if ("name" in ropt) == ("urdf" in ropt):
        raise _fail(src, "robot", None, "give exactly one of name (a registered robot) and urdf (a file)")
    for key in ("name", "urdf", "srdf", "collision", "base", "grippers"):
        if key in ropt:
            _text(src, "robot", key, ropt[key])
    for key in ("package_dirs", "locked_joints"):
        if key in ropt and not isinstance(ropt[key], Mapping):
            _texts(src, "robot", key, ropt[key])
    if not isinstance(ropt.get("disable_collisions", []), list):
        raise _fail(
            src, "robot", "disable_collisions", f"must be a list of [link, link], got {ropt['disable_collisions']!r}"
        )
    kw: dict[str, Any] = {}
    for key in ("locked_joints", "collision", "posture", "base", "grippers"):
        if key in ropt:
            kw[key] = ropt[key]
    if "package_dirs" in ropt:
        kw["package_dirs"] = [str(base / p) for p in ropt["package_dirs"]]
    if "srdf" in ropt:
        kw["srdf"] = str(base / ropt["srdf"])
    target = ropt["name"] if "name" in ropt else str(base / ropt["urdf"])
    try:
        if "name" in ropt and is_cell(target):  # several robots in one model (dual_panda, dual_ur5)
            robot = load_cell(target, **{k: v for k, v in kw.items() if k in ("collision", "grippers")})
        else:
            robot = load_robot(target, **kw)
    except ValueError as exc:  # a bad base / grippers / collision value: name the key
        bad = next((k for k in ("base", "grippers", "collision") if k in ropt and repr(ropt[k]) in str(exc)), None)
        if bad is None:
            raise
        raise _fail(src, "robot", bad, str(exc)) from None
    for pair in ropt.get("disable_collisions", []):
        if not (isinstance(pair, list) and len(pair) == 2 and all(isinstance(p, str) for p in pair)):
            raise _fail(src, "robot", "disable_collisions", f"entries must be [link, link], got {pair!r}")
        frames = {f.name for f in robot.model.frames}
        unknown = [p for p in pair if p not in frames]
        if unknown:
            raise _fail(src, "robot", "disable_collisions", f"unknown link(s) {unknown}")
        robot.disabled_pairs.add(frozenset(pair))
    return robot


def _attach(src: _Source, entries: Any, robot: Robot, scene: Scene, q0: np.ndarray) -> None:
    """``[[attach]]``: move the named obstacles from the scene onto the robot (:mod:`ccbf_manip.attach`)."""
    if not isinstance(entries, list) or not all(isinstance(e, Mapping) for e in entries):
        raise src.error("[[attach]] must be an array of tables", section="attach")
    for entry in entries:
        bad = sorted(set(entry) - {"obstacle", "frame", "pose", "touch_links"})
        if bad:
            raise _fail(src, "attach", bad[0], "unknown key; allowed: frame, obstacle, pose, touch_links")
        for key in ("obstacle", "frame"):
            if key not in entry:
                raise _fail(src, "attach", None, f"missing key '{key}'")
        name = _text(src, "attach", "obstacle", entry["obstacle"])
        if name not in scene:
            raise _fail(src, "attach", "obstacle", f"no [[obstacle]] named '{name}'; obstacles: {scene.names}")
        pose = entry.get("pose")
        touch = _texts(src, "attach", "touch_links", entry["touch_links"]) if "touch_links" in entry else None
        obstacle = scene.remove(name)
        try:
            robot.attach(obstacle, _text(src, "attach", "frame", entry["frame"]), pose=pose, q=q0, touch_links=touch)
        except ValueError as exc:
            raise _fail(src, "attach", None, str(exc)) from None
