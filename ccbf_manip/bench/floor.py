"""What every benchmark times beside the filter: the C++ floor of a step and the reference path.

The floor of a step at q is ``pinocchio.computeJointJacobians`` + ``updateGeometryPlacements``
+ ``computeDistances`` on the field's own geometry model (every pair active) + one solve of the
filter's QP by a second instance of the same backend.
"""

from __future__ import annotations

import time
import warnings

import numpy as np
import pinocchio as pin

from ..control.backends import make_solver
from ..control.filter import CCBFController
from ..control.qp import QPRows
from ..field import DistanceField
from ..robot import Robot

__all__ = [
    "NS",
    "floor_geometry_data",
    "floor_qp",
    "floor_times",
    "python_speed",
    "rate_line",
    "rates",
    "reference_path",
    "stats",
]

NS = 1e-3  # ns → µs


def reference_path(robot: Robot, steps: int, dt: float, rng: np.random.Generator, scale: float):
    """q_ref(t) = q0 + A sin(ω t + φ) per joint, kept inside the joint limits."""
    nv = robot.nv
    q0 = robot.q0
    amp = scale * rng.uniform(0.25, 0.5, nv)
    lo, hi = robot.lower, robot.upper
    if robot.nq == nv:  # keep clear of the limits
        room = np.minimum(q0 - lo, hi - q0)
        room = np.where(np.isfinite(room), room, np.inf)
        amp = np.minimum(amp, 0.8 * np.maximum(room, 0.0))
    omega = rng.uniform(0.6, 1.6, nv)
    phase = rng.uniform(0, 2 * np.pi, nv)
    t = np.arange(steps)[:, None] * dt
    dq = amp * np.sin(omega * t + phase)
    vel = amp * omega * np.cos(omega * t + phase)
    q = np.array([pin.integrate(robot.model, q0, d) for d in dq])
    return q, vel


def floor_qp(ctrl: CCBFController, name: str | None = None):
    """A second instance of the controller's QP backend (or of backend ``name``), same settings."""
    qp = make_solver(name or ctrl.solver.name, eps_abs=ctrl._eps_abs)
    qp.setup(ctrl.n, 2 + ctrl._n_user, ctrl.box)
    return qp


def floor_times(model, data, gmodel, gdata, q, ud, info, ctrl: CCBFController, rows: QPRows, qp) -> tuple:
    """One C++ floor step at q, timed (ns).

    ``computeJointJacobians``, ``updateGeometryPlacements``, ``computeDistances`` (on ``gdata``'s
    active pairs) and one solve of the filter's QP (the rows of ``info``) by ``qp``. Returns
    (kin, place, dist, qp, g) with g = −u_d.
    """
    perf = time.perf_counter_ns
    t0 = perf()
    pin.computeJointJacobians(model, data, q)
    t1 = perf()
    pin.updateGeometryPlacements(model, data, gmodel, gdata)
    t2 = perf()
    pin.computeDistances(gmodel, gdata)
    t3 = perf()
    nt = float(np.linalg.norm(info.T))
    rows.set_barrier(info.N, info.bound)
    rows.set_circulation(info.T / nt if ctrl.circulation and nt > 1e-9 else None, info.beta)
    g = -ud
    t4 = perf()
    qp.solve(g, rows.C, rows.lower)
    t5 = perf()
    return t1 - t0, t2 - t1, t3 - t2, t5 - t4, g


def floor_geometry_data(field: DistanceField) -> pin.GeometryData:
    """A GeometryData of the field's geometry model with every pair active.

    It has the field's Coal request settings (the field's own data has only the pairs it
    queried active).
    """
    gdata = pin.GeometryData(field.geometry_model)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DeprecationWarning)
        for src, dst in zip(field.geometry_data.distanceRequests, gdata.distanceRequests, strict=True):
            dst.gjk_tolerance = src.gjk_tolerance
            dst.epa_tolerance = src.epa_tolerance
            dst.gjk_initial_guess = src.gjk_initial_guess
            dst.enable_cached_gjk_guess = False
    return gdata


def stats(x: np.ndarray) -> tuple[float, float, float]:
    """Median, p95 and p99 of per-step times in ns, in µs."""
    p = np.percentile(x, [50, 95, 99]) * NS
    return float(p[0]), float(p[1]), float(p[2])


def rates(x: np.ndarray) -> dict[str, float]:
    """Loop rates of per-step times in ns, the way OSCBF reports them (Hz).

    ``mean_hz`` = 1 / mean step time, ``worst_hz`` = 1 / the longest step (the rate a loop could
    hold without ever missing a tick), ``p99_hz`` = 1 / the 99th percentile.
    """
    x = np.asarray(x, dtype=float)
    return {
        "mean_hz": 1e9 / float(x.mean()),
        "worst_hz": 1e9 / float(x.max()),
        "p99_hz": 1e9 / float(np.percentile(x, 99)),
    }


def rate_line(label: str, x: np.ndarray) -> str:
    """One printed line of :func:`rates` (and the longest step in µs)."""
    r = rates(x)
    return (
        f"  {label}: mean {r['mean_hz']:8.0f} Hz, worst case {r['worst_hz']:8.0f} Hz "
        f"(longest step {float(np.max(x)) * NS:.0f} µs), 1/p99 {r['p99_hz']:8.0f} Hz"
    )


def python_speed() -> float:
    """Seconds for a 10⁷-iteration Python loop: this machine's speed at the time of the run.

    Measured here: 0.12-0.43 s, 1.7 s when the machine was throttled; the figures scale with it.
    """
    t = time.perf_counter()
    for _ in range(10_000_000):
        pass
    return time.perf_counter() - t
