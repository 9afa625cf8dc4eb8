"""A ROS-free safety loop around :class:`~ccbf_manip.control.CCBFController`.

:class:`SafetyLoop` is what a robot's control loop talks to: joint positions by name in,
a safe joint velocity and a :class:`LoopStatus` out, every step. It adds to the filter the
bookkeeping a real loop needs, and never raises on bad input:

* **Joint names.** Positions arrive by name in any order (extra names are ignored, e.g. a
  locked gripper); a message may carry a subset, the others are kept from earlier messages
  while they are fresh. A model joint never given (or given too long ago) gives a zero
  command and an ``ERROR`` status naming it. Continuous joints take their angle (the loop
  writes cos/sin into q).
* **Timeouts.** A nominal older than ``nominal_timeout`` (default 0.1 s, MoveIt Servo's
  incoming-command timeout) is replaced by zero and the filter still runs: with a moving
  obstacle a zero nominal can still give a non-zero safe command. Joint positions older than
  ``state_timeout`` (0.1 s) give a zero command and ``ERROR``; :meth:`SafetyLoop.check`
  answers the same between messages (a watchdog). A zero nominal is a normal mode: the status
  says so (``nominal_stale``, the message) at level ``OK``.
* **Bad input.** NaN/Inf, wrong-length or duplicate-name messages are dropped with a ``WARN``
  status (the next step reports it); a dropped joint state is answered from the last valid
  positions while they are fresh.
* **Obstacles.** :meth:`SafetyLoop.set_obstacle` adds or moves one; a pose update of an
  obstacle of unchanged shape moves it in place, and when its updates arrive at a steady rate
  (the last two intervals within a factor 2 of each other, each at most
  ``velocity_max_interval``) its twist is estimated by finite differences over the last
  interval, for the moving-obstacle barrier row (``CCBFController(obstacle_velocity=True)``).
  The estimate is reset to zero when the updates stop (no update for twice the last interval).
  Poses are not extrapolated between updates. Adding, removing or reshaping an obstacle
  rebuilds the field and the controller through ``controller`` (the number of terms changes;
  ~25 ms on the panda with self-collision, measured on the shared 2-core machine).

Times are seconds on one clock: ``clock`` (``time.monotonic`` by default) or the ``now`` /
``stamp`` arguments (the ROS node passes its ROS-clock time and the message stamps). Statuses
use the levels of ``diagnostic_msgs/DiagnosticStatus`` (:class:`Level`).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass
from enum import IntEnum
from typing import Any

import numpy as np

from .control import CCBFController
from .exceptions import ConfigurationError
from .field import DistanceField
from .robot import Robot
from .scene import Obstacle, Scene
from .scene.tracking import PoseTrack, same_shape

__all__ = ["JointMap", "Level", "LoopStatus", "LoopStep", "SafetyLoop", "default_controller"]

ControllerFactory = Callable[[Robot, Scene], CCBFController]


class Level(IntEnum):
    """Status level; the values of ``diagnostic_msgs/DiagnosticStatus`` (OK, WARN, ERROR)."""

    OK = 0
    WARN = 1
    ERROR = 2


@dataclass(frozen=True)
class LoopStatus:
    """What one :meth:`SafetyLoop.step` (or :meth:`SafetyLoop.check`) did.

    Attributes:
        level, message: :class:`Level` and what happened ("; "-separated; empty when all is
            well).
        filter_status: The filter's :class:`~ccbf_manip.control.Status` value (``"ok"``,
            ``"fallback"``, ...) or ``""`` when the filter did not run (zero command).
        D, closest, distance: D(q), the closest pair's label and its distance (m); NaN / ``""``
            when not run.
        latency, filter_time: Wall time of the whole step and of the ``filter`` call alone (s).
        nominal_age, state_age: Age of the nominal in use (``inf``: none yet) and of the oldest
            joint position used (s).
        nominal_stale: The nominal was older than ``nominal_timeout`` (or never given): zero
            was used.
        dropped: Messages dropped since the loop started (joint states, nominals, obstacles).
    """

    level: Level
    message: str
    filter_status: str
    D: float
    closest: str
    distance: float
    latency: float
    filter_time: float
    nominal_age: float
    state_age: float
    nominal_stale: bool
    dropped: int


@dataclass(frozen=True)
class LoopStep:
    """A step's result: the command and its status.

    ``velocity`` has size nv (model joint order, as ``ccbf-manip inspect`` prints it); zero
    unless the filter ran. ``positions`` are the joint positions (same order) the command
    was computed for (NaN where unknown); ``positions + velocity·dt`` is the position target
    one period ahead (:meth:`target`).
    """

    velocity: np.ndarray
    positions: np.ndarray
    status: LoopStatus

    def target(self, dt: float) -> np.ndarray:
        """Joint positions ``dt`` seconds ahead at the commanded velocity."""
        return self.positions + self.velocity * dt


def default_controller(
    robot: Robot, scene: Scene, *, self_collision: bool = True, smoothing: float = 0.01, clearance: float = 0.0
) -> CCBFController:
    """The loop's default filter: a CCBF-QP over D of the scene.

    D covers the scene (self-collision on by default), with δ = h ln m + clearance; the
    CCBF-QP uses the library's default gains and the URDF velocity box.
    """
    field = DistanceField(robot, scene, self_collision=self_collision, smoothing=smoothing)
    if clearance:
        field.margin = smoothing * math.log(field.m) + float(clearance)
    return CCBFController(field)


class JointMap:
    """Model joints that JointState can drive (1 velocity each) and their q indices."""

    def __init__(self, robot: Robot) -> None:
        model = robot.model
        names, iq, nq, iv = [], [], [], []
        for j in range(1, model.njoints):
            if model.nvs[j] == 0:  # a mimic joint: follows its mimicked joint
                continue
            if model.nvs[j] != 1 or model.nqs[j] not in (1, 2):
                raise ConfigurationError(
                    f"joint '{model.names[j]}' has {model.nvs[j]} velocity components ({model.joints[j].shortname()}): "
                    "a joint state cannot drive it; load the robot with base='fixed'"
                )
            names.append(model.names[j])
            iq.append(model.idx_qs[j])
            nq.append(model.nqs[j])
            iv.append(model.idx_vs[j])
        if iv != list(range(model.nv)):
            raise ConfigurationError(f"robot '{robot.name}': joint velocities are not one per joint in order")
        self.names: tuple[str, ...] = tuple(names)
        self.index = {n: k for k, n in enumerate(names)}
        nq_a = np.array(nq, dtype=int)
        iq_a = np.array(iq, dtype=int)
        self.revolute = np.flatnonzero(nq_a == 1)
        self.continuous = np.flatnonzero(nq_a == 2)
        self.q_revolute = iq_a[self.revolute]
        self.q_continuous = iq_a[self.continuous]
        self.q0 = robot.q0.copy()
        #: position limits per joint (±inf for continuous joints)
        self.lower = np.full(len(names), -np.inf)
        self.upper = np.full(len(names), np.inf)
        self.lower[self.revolute] = model.lowerPositionLimit[self.q_revolute]
        self.upper[self.revolute] = model.upperPositionLimit[self.q_revolute]
        self._cache: dict[tuple[str, ...], tuple[np.ndarray, np.ndarray]] = {}

    def __len__(self) -> int:
        return len(self.names)

    def lookup(self, names: Sequence[str]) -> tuple[np.ndarray, np.ndarray] | str:
        """(message indices, model indices) of the model joints in ``names``, or a problem."""
        key = tuple(names)
        hit = self._cache.get(key)
        if hit is not None:
            return hit
        if len(set(key)) != len(key):
            dup = sorted({n for n in key if key.count(n) > 1})
            return f"duplicate joint names {dup}"
        src = [k for k, n in enumerate(key) if n in self.index]
        dst = [self.index[key[k]] for k in src]
        out = (np.array(src, dtype=int), np.array(dst, dtype=int))
        if len(self._cache) < 16:
            self._cache[key] = out
        return out

    def positions(self, q: np.ndarray) -> np.ndarray:
        """Joint positions (model order) of q; continuous joints as atan2(sin, cos)."""
        out = np.empty(len(self.names))
        out[self.revolute] = q[self.q_revolute]
        out[self.continuous] = np.arctan2(q[self.q_continuous + 1], q[self.q_continuous])
        return out

    def configuration(self, positions: np.ndarray) -> np.ndarray:
        """Configuration q (size nq) from joint positions in model order (continuous joints: angle → cos, sin)."""
        q = self.q0.copy()
        q[self.q_revolute] = positions[self.revolute]
        if self.continuous.size:
            angle = positions[self.continuous]
            q[self.q_continuous] = np.cos(angle)
            q[self.q_continuous + 1] = np.sin(angle)
        return q


class SafetyLoop:
    """Joint-state-driven safety filter loop (module docstring).

    Args:
        robot: The robot; every joint must have one velocity (revolute, prismatic, continuous;
            mimic joints follow their joint).
        scene: Fixed obstacles (e.g. from a scene file); they are not touched by
            :meth:`remove_obstacle` / :meth:`clear_obstacles`. ``None``: none.
        controller: ``(robot, scene) -> CCBFController``, called at start and whenever
            obstacles are added, removed or reshaped. Default: :func:`default_controller`.
        nominal_timeout, state_timeout: Seconds after which the nominal is replaced by zero /
            the joint positions are stale.
        velocity_max_interval: Obstacle updates further apart than this (s) give no velocity
            estimate.
        clock: Time source when ``now`` is not given.
    """

    def __init__(
        self,
        robot: Robot,
        scene: Scene | None = None,
        *,
        controller: ControllerFactory | None = None,
        nominal_timeout: float = 0.1,
        state_timeout: float = 0.1,
        velocity_max_interval: float = 0.5,
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        for name, value in (("nominal_timeout", nominal_timeout), ("state_timeout", state_timeout)):
            if not (math.isfinite(value) and value > 0):
                raise ConfigurationError(f"{name} must be a finite number > 0 (seconds), got {value!r}")
        self.robot = robot
        self.joints = JointMap(robot)
        self.nominal_timeout = float(nominal_timeout)
        self.state_timeout = float(state_timeout)
        self.velocity_max_interval = float(velocity_max_interval)
        self.clock = clock
        self._factory: ControllerFactory = controller if controller is not None else default_controller
        self.scene = Scene(list(scene) if scene is not None else [])
        self._fixed = set(self.scene.names)
        self.controller = self._factory(robot, self.scene)
        n = len(self.joints)
        self._positions = np.full(n, np.nan)
        self._position_time = np.full(n, -math.inf)
        self._last_state_time = -math.inf
        self._nominal = np.zeros(n)
        self._nominal_time = -math.inf
        self._nominal_note = ""
        self._tracks: dict[str, PoseTrack] = {}
        self._moving: set[str] = set()
        self._events: list[str] = []
        self._self_filter: Any = None  # built with the first point cloud (set_points)
        self.dropped = 0

    @property
    def joint_names(self) -> tuple[str, ...]:
        """Model joints in command order (size nv)."""
        return self.joints.names

    @property
    def dynamic_obstacles(self) -> list[str]:
        """Names of the obstacles set by :meth:`set_obstacle` (the fixed ones excluded)."""
        return [n for n in self.scene.names if n not in self._fixed]

    # ------------------------------------------------------------------ inputs
    def _now(self, now: float | None) -> float:
        return self.clock() if now is None else float(now)

    def _drop(self, message: str) -> bool:
        self._events.append(message)
        self.dropped += 1
        return False

    def drop(self, message: str) -> None:
        """Report an input dropped before it reached the loop (e.g. an unusable marker).

        It is counted in ``dropped`` and reported as a WARN by the next step.
        """
        self._drop(message)

    def _vector(self, values: object, size: int, what: str) -> np.ndarray | str:
        try:
            v = np.asarray(values, dtype=float)
        except (TypeError, ValueError):
            return f"{what}: not a numeric vector"
        if v.shape != (size,):
            return f"{what}: {v.size} values, expected {size}"
        if not np.isfinite(v).all():
            return f"{what}: non-finite values at {np.flatnonzero(~np.isfinite(v)).tolist()}"
        return v

    def set_nominal(
        self,
        velocity: Sequence[float] | np.ndarray,
        names: Sequence[str] | None = None,
        *,
        stamp: float | None = None,
        now: float | None = None,
    ) -> bool:
        """The nominal joint velocity: size nv in model joint order, or matched by ``names``.

        With ``names``, joints not in the model are ignored; model joints not named get 0,
        with a WARN.

        Returns whether it was accepted (a dropped one is reported by the next step).
        """
        now = self._now(now)
        if names is None:
            v = self._vector(velocity, len(self.joints), "nominal dropped")
            if isinstance(v, str):
                return self._drop(v)
            note = ""
        else:
            found = self.joints.lookup(names)
            if isinstance(found, str):
                return self._drop(f"nominal dropped: {found}")
            vals = self._vector(velocity, len(names), "nominal dropped")
            if isinstance(vals, str):
                return self._drop(vals)
            src, dst = found
            v = np.zeros(len(self.joints))
            v[dst] = vals[src]
            missing = sorted(set(range(len(self.joints))) - set(dst.tolist()))
            note = f"nominal has no velocity for {[self.joints.names[k] for k in missing]}: 0 used" if missing else ""
        self._nominal = v
        self._nominal_time = now if stamp is None else float(stamp)
        self._nominal_note = note
        return True

    def set_obstacle(self, obstacle: Obstacle, *, stamp: float | None = None, now: float | None = None) -> bool:
        """Add an obstacle or update it (same name). See :meth:`update_obstacles`."""
        return self.update_obstacles([obstacle], stamp=stamp, now=now)

    def remove_obstacle(self, name: str) -> bool:
        """Remove an obstacle added by :meth:`set_obstacle` (unknown name: WARN, False)."""
        return self.update_obstacles(remove=[name])

    def clear_obstacles(self, prefix: str = "") -> bool:
        """Remove every obstacle added by :meth:`set_obstacle` whose name starts with ``prefix``."""
        names = [n for n in self.dynamic_obstacles if n.startswith(prefix)]
        return self.update_obstacles(remove=names) if names else True

    def update_obstacles(
        self,
        obstacles: Iterable[Obstacle] = (),
        *,
        remove: Iterable[str] = (),
        stamp: float | None = None,
        now: float | None = None,
    ) -> bool:
        """Apply several obstacle changes at once (one controller rebuild at most).

        An obstacle with a new name is added; one with a known name and the same shape is
        moved (its twist estimated, module docstring); a reshaped one is replaced. Fixed
        obstacles (the constructor's scene) cannot be changed. Returns False if any change
        was dropped (each reported by the next step with a WARN).
        """
        t = self._now(now) if stamp is None else float(stamp)
        ok = True
        structural: dict[str, Obstacle | None] = {}
        for name in remove:
            if name in self._fixed or name not in self.scene:
                ok = self._drop(f"obstacle '{name}' not removed: {'fixed' if name in self._fixed else 'unknown'}")
                continue
            structural[name] = None
        for obs in obstacles:
            if obs.name in self._fixed:
                ok = self._drop(f"obstacle '{obs.name}' dropped: a fixed obstacle has that name")
                continue
            if obs.name in self.scene and same_shape(self.scene[obs.name], obs) and obs.name not in structural:
                self._move(obs, t)
            else:
                structural[obs.name] = obs
        if structural:
            ok = self._rebuild(structural, t) and ok
        return ok

    def set_points(
        self, points: Any, *, name: str = "points", resolution: float = 0.02, padding: float = 0.02,
        stamp: float | None = None,
    ) -> bool:  # fmt: skip
        """Replace the sensed cloud ``name`` by world ``points`` (N, 3), self-filtered first.

        The first cloud adds a :class:`~ccbf_manip.scene.PointCloud` (one controller rebuild);
        later ones are :meth:`Scene.set_points` (no rebuild). Points within ``padding`` of the
        robot at the last joint state are removed (all of them until one arrived: unfiltered
        points would make the arm avoid its own image). Returns False when dropped.
        """
        from .scene.cloud import PointCloud, as_points
        from .sensors.self_filter import SelfFilter

        if name in self._fixed:
            return self._drop(f"points dropped: a fixed obstacle is named '{name}'")
        try:  # validated here (an empty cloud checks the resolution), voxelised once after the self filter
            pts = as_points(points)
            PointCloud(name, [], resolution=resolution)
        except Exception as exc:
            return self._drop(f"points dropped: {exc}")
        q = self._positions
        if not np.isfinite(q).all():
            pts = pts[:0]
        else:
            if self._self_filter is None or self._self_filter.padding != padding:
                self._self_filter = SelfFilter(self.robot, padding=padding)
            pts = self._self_filter(pts, self.joints.configuration(q))
        if name in self.scene and self.scene[name].kind == "points":
            self.scene.set_points(name, pts, stamp)
            return True
        changes: dict[str, Obstacle | None] = {name: PointCloud(name, pts, resolution=resolution)}
        return self._rebuild(changes, self._now(None) if stamp is None else float(stamp))

    def _move(self, obs: Obstacle, t: float) -> None:
        track = self._tracks.get(obs.name)
        twist = None if track is None else track.update(obs.pose, t, max_interval=self.velocity_max_interval)
        if track is None:
            self._tracks[obs.name] = PoseTrack(obs.pose, t)
        self.scene.set_pose(obs.name, obs.pose, velocity=twist if twist is not None else np.zeros(6))
        if twist is not None and np.any(twist):
            self._moving.add(obs.name)
        else:
            self._moving.discard(obs.name)

    def _rebuild(self, changes: dict[str, Obstacle | None], t: float) -> bool:
        kept = [o for o in self.scene if o.name not in changes]
        added = [o for o in changes.values() if o is not None]
        scene = Scene(kept + added)
        try:
            controller = self._factory(self.robot, scene)
        except Exception as exc:  # a shape Coal cannot use, a factory error: keep the old scene
            return self._drop(f"obstacles {sorted(changes)} not applied: {type(exc).__name__}: {exc}")
        self.scene, self.controller = scene, controller
        for name, obs in changes.items():
            self._tracks.pop(name, None)
            self._moving.discard(name)
            if obs is not None:
                self._tracks[name] = PoseTrack(obs.pose, t)
        return True

    def _expire_velocities(self, now: float) -> None:
        for name in [n for n in self._moving if self._tracks[n].expired(now)]:
            self.scene.set_velocity(name, np.zeros(3))
            self._moving.discard(name)

    # ------------------------------------------------------------------ step
    def step(
        self,
        positions: Sequence[float] | np.ndarray,
        names: Sequence[str] | None = None,
        *,
        stamp: float | None = None,
        now: float | None = None,
    ) -> LoopStep:
        """One control step on a joint-state message; never raises.

        The positions are given by ``names`` (``None``: all model joints in model order),
        measured at ``stamp`` (default: now).
        """
        t0 = time.perf_counter()
        now = self._now(now)
        fresh = self._read_state(positions, names, now if stamp is None else float(stamp), now)
        self._last_state_time = now
        if not fresh:  # a stale message: never act on it, whatever is stored
            return self._zero(Level.ERROR, "", now, t0)
        return self._run(now, t0)

    def check(self, *, now: float | None = None) -> LoopStep | None:
        """Watchdog between joint states: a zero-command step with ERROR, or ``None`` while fresh.

        The step is returned when the last joint state is older than ``state_timeout``.
        """
        t0 = time.perf_counter()
        now = self._now(now)
        if now - self._last_state_time <= self.state_timeout:
            return None
        age = now - self._last_state_time
        msg = (
            "no joint state yet" if math.isinf(age) else f"no joint state for {age:.3f} s (> {self.state_timeout:g} s)"
        )
        return self._zero(Level.ERROR, msg, now, t0)

    def hold(self, message: str, *, level: Level = Level.WARN) -> LoopStep:
        """A zero-command step with ``message`` (e.g. when the caller stops)."""
        return self._zero(level, message, self._now(None), time.perf_counter())

    def _read_state(self, positions: object, names: Sequence[str] | None, stamp: float, now: float) -> bool:
        """Store the message's positions; False for a stale message (a dropped one is not stale)."""
        if names is None:
            v = self._vector(positions, len(self.joints), "joint state dropped")
            if isinstance(v, str):
                self._drop(v)
                return True  # dropped, not stale: the stored positions answer
            src = dst = np.arange(len(self.joints))
            vals = v
        else:
            found = self.joints.lookup(names)
            if isinstance(found, str):
                self._drop(f"joint state dropped: {found}")
                return True  # dropped, not stale: the stored positions answer
            vals_or = self._vector(positions, len(names), "joint state dropped")
            if isinstance(vals_or, str):
                self._drop(vals_or)
                return True  # dropped, not stale: the stored positions answer
            src, dst = found
            vals = vals_or
        if now - stamp > self.state_timeout:
            self._events.append(f"joint state is {now - stamp:.3f} s old (> {self.state_timeout:g} s)")
            return False
        self._positions[dst] = vals[src]
        self._position_time[dst] = stamp
        return True

    def _run(self, now: float, t0: float) -> LoopStep:
        ages = now - self._position_time
        bad = np.flatnonzero(~(ages <= self.state_timeout))
        if bad.size:
            never = [self.joints.names[k] for k in bad if math.isinf(ages[k])]
            old = [self.joints.names[k] for k in bad if not math.isinf(ages[k])]
            parts = [f"missing joints {never}"] if never else []
            if old:
                parts.append(f"joints {old} not updated for {float(np.max(ages[bad][np.isfinite(ages[bad])])):.3f} s")
            return self._zero(Level.ERROR, "; ".join(parts), now, t0)
        self._expire_velocities(now)
        nominal_age = now - self._nominal_time
        stale = not nominal_age <= self.nominal_timeout
        ud = np.zeros(len(self.joints)) if stale else self._nominal
        notes, warn = [], False
        if stale and math.isfinite(nominal_age):  # a source gone quiet: the normal zero-nominal mode (OK)
            notes.append(f"nominal {nominal_age:.3f} s old (> {self.nominal_timeout:g} s): zero nominal")
        elif stale:
            notes.append("no nominal yet: zero nominal")
        elif self._nominal_note:  # a nominal lacking joints: an input problem (WARN)
            notes.append(self._nominal_note)
            warn = True
        q = self.joints.configuration(self._positions)
        t1 = time.perf_counter()
        try:
            u, info = self.controller.filter(q, ud)
        except Exception as exc:  # filter raises only on bad arguments; never let it reach the loop
            return self._zero(Level.ERROR, f"filter raised {type(exc).__name__}: {exc}", now, t0)
        filter_time = time.perf_counter() - t1
        level = Level.OK if info.ok and not warn else Level.WARN
        if not info.ok or info.message:
            notes.insert(0, f"filter {info.status}: {info.message}" if info.message else f"filter {info.status}")
        events = self._take_events()
        if events:
            level = max(level, Level.WARN)
        ev = info.evaluation
        status = LoopStatus(
            level=level,
            message="; ".join(events + notes),
            filter_status=str(info.status),
            D=float(info.D),
            closest=(ev.min_label or "") if ev is not None else "",
            distance=float(ev.min_distance) if ev is not None else math.nan,
            latency=time.perf_counter() - t0,
            filter_time=filter_time,
            nominal_age=nominal_age,
            state_age=float(ages.max()),
            nominal_stale=stale,
            dropped=self.dropped,
        )
        return LoopStep(np.array(u, dtype=float), self._positions.copy(), status)

    def _take_events(self) -> list[str]:
        events, self._events = self._events, []
        return events

    def _zero(self, level: Level, message: str, now: float, t0: float) -> LoopStep:
        events = self._take_events()
        ages = now - self._position_time
        status = LoopStatus(
            level=max(level, Level.WARN) if events else level,
            message="; ".join(events + ([message] if message else [])),
            filter_status="",
            D=math.nan,
            closest="",
            distance=math.nan,
            latency=time.perf_counter() - t0,
            filter_time=0.0,
            nominal_age=now - self._nominal_time,
            state_age=float(ages.max()) if ages.size else math.inf,
            nominal_stale=not (now - self._nominal_time) <= self.nominal_timeout,
            dropped=self.dropped,
        )
        return LoopStep(np.zeros(len(self.joints)), self._positions.copy(), status)
