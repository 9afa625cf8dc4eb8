r"""Automatic circulation direction: a policy choosing Ω among valid candidates (issue 12).

The paper leaves Ω to the user (§IV-B: "a different choice of Ω implies a different way to
circulate the obstacle"). :class:`AutoCirculation` picks it, call by call, from a fixed list of
valid candidates (each checked by :func:`ccbf_manip.check_omega`: ±Ω, other index pairings of
:func:`ccbf_manip.omega_from_pairs`):

* **entry choice** — when q enters the circulation band (β(D) > 0, after at least
  ``reentry`` calls outside it, or at the first call), pick the candidate whose unit tangent
  T̂_k = Ω_k N/‖Ω_k N‖ best agrees with the nominal command: argmax_k T̂_kᵀ u_d
  (u_d = −∇V; since T̂_k ⊥ N this scores the part of u_d along the obstacle). For ±Ω the scores
  are opposite, so the pick never circulates against u_d;
* **stall/orbit switch** — while in the band, V (the goal potential) must fall by a fraction
  ``progress`` over every window of ``window`` calls; if it does not, switch to the best-scoring
  candidate not yet tried in this band episode (all tried: the best one other than the current);
* **hysteresis** — after each switch the window doubles (up to ``max_window``), so switches
  become rarer and cannot chatter: at most log₂(max_window/window) + (max_window-spaced) switches.

What holds across switches: each call is a CCBF-QP with a valid Ω, so the paper's
call-by-call results hold (Theorem 1 feasibility, Theorem 2 forward invariance of D ≥ 0 under
continuous time — the barrier row does not involve Ω). What does not: the paper's convergence
argument assumes a fixed Ω; a switch can move the robot back along where it came from, and no
global reach guarantee is claimed; the benchmark measures it.

This module is the prototype used by the escape runner (``"ccbf_auto"``) through
:class:`SwitchingController`; it only calls the public :class:`ccbf_manip.CCBFController`.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np

import ccbf_manip as cm

__all__ = ["AutoCirculation", "PolicyState", "SwitchingController", "candidate_omegas"]


def _shifted_pairs(n: int, shift: int) -> list[tuple[int, int]]:
    """Adjacent pairs starting at index ``shift`` (cyclic); odd n leaves index shift−1 (mod n) out."""
    order = [(shift + k) % n for k in range(n)]
    return [(order[k], order[k + 1]) for k in range(0, n - 1, 2)]


def candidate_omegas(n: int, base: np.ndarray | None = None) -> list[np.ndarray]:
    """Valid Ω candidates: base, −base, then ± the pairings shifted by one and by two.

    ``base`` defaults to :func:`ccbf_manip.default_omega`. For n = 2 only ±base exist.
    """
    first = cm.default_omega(n) if base is None else cm.check_omega(base, n)
    out = [first, -first]
    if n >= 3:
        for shift in (1, 2):
            W = cm.omega_from_pairs(n, _shifted_pairs(n, shift))
            if not any(np.allclose(W, C) or np.allclose(-W, C) for C in out):
                out += [W, -W]
    return [cm.check_omega(W, n) for W in out]


@dataclass
class PolicyState:
    """What the policy is doing (shown in ``FilterInfo``).

    Attributes
    ----------
    index:
        Current candidate.
    switches:
        Stall switches so far; ``entries``: band entries (re-choices).
    in_band:
        β(D) > 0 at the last call.
    window:
        Current stall window (calls).
    reason:
        Why the last change happened (``"entry"``, ``"stall"`` or ``""``).
    """

    index: int = 0
    switches: int = 0
    entries: int = 0
    in_band: bool = False
    window: int = 0
    reason: str = ""
    tried: set[int] = field(default_factory=set)


class AutoCirculation:
    """Chooses Ω among ``candidates`` (see the module docstring).

    Parameters
    ----------
    candidates:
        Valid Ω matrices (:func:`candidate_omegas`); ``candidates[0]`` is used until the first
        band entry.
    potential:
        V(q), for the stall test; ``None`` disables stall switching.
    window:
        Initial stall window in calls (200 = 2 s at dt = 0.01 s).
    progress:
        Required relative decrease of V per window.
    reentry:
        Calls outside the band before an entry re-chooses Ω.
    max_window:
        Cap on the doubled window.
    """

    def __init__(
        self,
        candidates: Sequence[np.ndarray],
        *,
        potential: Callable[[np.ndarray], float] | None = None,
        window: int = 200,
        progress: float = 0.05,
        reentry: int = 50,
        max_window: int = 1600,
    ) -> None:
        if len(candidates) == 0:
            raise ValueError("candidates must hold at least one Ω")
        n = np.asarray(candidates[0]).shape[0]
        self.candidates = [cm.check_omega(W, n) for W in candidates]
        if window < 1 or max_window < window:
            raise ValueError(f"window must be >= 1 and max_window >= window, got {window}, {max_window}")
        if not 0.0 <= progress < 1.0:
            raise ValueError(f"progress must be in [0, 1), got {progress}")
        self.potential = potential
        self.window0 = int(window)
        self.progress = float(progress)
        self.reentry = int(reentry)
        self.max_window = int(max_window)
        self.reset()

    def reset(self) -> None:
        """Forget the history (start of a run)."""
        self.state = PolicyState(window=self.window0)
        self._out = self.reentry  # calls since the band was left (first call counts as an entry)
        self._t = 0
        self._t0 = 0
        self._V0 = np.inf

    def scores(self, N: np.ndarray, u_nominal: np.ndarray) -> np.ndarray:
        """T̂_kᵀ u_d for every candidate (0 where Ω_k N = 0)."""
        out = np.zeros(len(self.candidates))
        for k, W in enumerate(self.candidates):
            T = W @ N
            tn = float(np.linalg.norm(T))
            out[k] = float(T @ u_nominal) / tn if tn > 1e-9 else -np.inf
        return out

    def select(self, q: np.ndarray, N: np.ndarray, u_nominal: np.ndarray, *, beta: float) -> int:
        """The candidate index for this call."""
        st = self.state
        self._t += 1
        in_band = bool(np.isfinite(beta) and beta > 0.0 and np.any(N))
        if not in_band:
            st.in_band = False
            self._out += 1
            return st.index
        if not st.in_band and self._out >= self.reentry:
            st.index = int(np.argmax(self.scores(N, u_nominal)))
            st.tried = {st.index}
            st.entries += 1
            st.window = self.window0
            st.reason = "entry"
            self._restart(q)
        st.in_band = True
        self._out = 0
        if self.potential is not None and self._t - self._t0 >= st.window:
            V = float(self.potential(q))
            if V > (1.0 - self.progress) * self._V0:
                self._switch(q, N, u_nominal)
            else:
                self._t0, self._V0 = self._t, V
        return st.index

    def _restart(self, q: np.ndarray) -> None:
        self._t0 = self._t
        self._V0 = float(self.potential(q)) if self.potential is not None else np.inf

    def _switch(self, q: np.ndarray, N: np.ndarray, u_nominal: np.ndarray) -> None:
        st = self.state
        sc = self.scores(N, u_nominal)
        order = [int(k) for k in np.argsort(-sc, kind="stable") if int(k) != st.index]
        fresh = [k for k in order if k not in st.tried]
        if not order:
            return
        st.index = (fresh or order)[0]
        st.tried.add(st.index)
        st.switches += 1
        st.window = min(2 * st.window, self.max_window)
        st.reason = "stall"
        self._restart(q)


class SwitchingController:
    """A CCBF-QP whose Ω is chosen per call by an :class:`AutoCirculation` policy.

    Holds one :class:`ccbf_manip.CCBFController` per candidate (same field, α, β, box), runs
    the current one, lets the policy look at N, u_d and β(D), and re-runs the QP with the new Ω
    when the policy switches. Quacks like a controller for :func:`ccbf_manip.simulate`.
    """

    def __init__(self, field: cm.DistanceField, policy: AutoCirculation, **controller_options) -> None:
        self.policy = policy
        self.controllers = [
            cm.CCBFController(field, omega=W, circulation=True, **controller_options) for W in policy.candidates
        ]
        self.field = field
        self.robot = field.robot
        self.circulation = True

    def check_assumptions(self, *, goal: np.ndarray | None = None) -> None:
        """As :meth:`ccbf_manip.CCBFController.check_assumptions` (α, β do not depend on Ω)."""
        self.controllers[0].check_assumptions(goal=goal)

    def reset(self) -> None:
        """Reset the policy (start of a run)."""
        self.policy.reset()

    def filter(self, q: np.ndarray, u_nominal: np.ndarray):
        """u, info of the CCBF-QP with the policy's Ω; ``info.message`` carries the policy state."""
        k = self.policy.state.index
        u, info = self.controllers[k].filter(q, u_nominal)
        k2 = self.policy.select(q, info.N, np.asarray(u_nominal, dtype=float), beta=info.beta)
        if k2 != k:
            u, info = self.controllers[k2].filter(q, u_nominal)
        st = self.policy.state
        info.message = (info.message + "; " if info.message else "") + f"omega={st.index} switches={st.switches}"
        return u, info

    __call__ = filter
