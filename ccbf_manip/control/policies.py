"""Circulation policies: who picks Ω (paper eq. 2, T = ΩN) at each filter step.

The paper fixes Ω once ("a different choice of Ω implies a different way to circulate the
obstacle"); :class:`FixedOmega` is that. A policy may instead pick Ω per step from the state
(e.g. switch to −Ω on a stall). Every step is still a CCBF-QP with a valid Ω, so
the paper's safety and feasibility results (Theorem 1) hold call by call, provided the
policy only returns matrices that pass :func:`~ccbf_manip.omega.check_omega` (the
controller does not re-check them on the hot path).
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Iterator, Mapping
from typing import Any, Protocol, runtime_checkable

import numpy as np

from ..field import Evaluation
from ..omega import check_omega
from .lookahead import Lookahead

__all__ = ["AutoCirculation", "CirculationPolicy", "FixedOmega", "PolicyState", "candidate_omegas"]


class PolicyState(Mapping[str, Any]):
    """A read-only, picklable mapping: what a policy shows in ``FilterInfo.policy``.

    (``types.MappingProxyType`` is read-only but cannot be pickled, and FilterInfo records
    travel between processes, e.g. Dask workers.)
    """

    __slots__ = ("_data",)
    _data: dict[str, Any]

    def __init__(self, data: Mapping[str, Any] | None = None, /, **items: Any) -> None:
        object.__setattr__(self, "_data", {**(data or {}), **items})

    def __getitem__(self, key: str) -> Any:
        return self._data[key]

    def __iter__(self) -> Iterator[str]:
        return iter(self._data)

    def __len__(self) -> int:
        return len(self._data)

    def __setattr__(self, name: str, value: Any) -> None:
        raise AttributeError("PolicyState is read-only")

    def __reduce__(self) -> tuple[type[PolicyState], tuple[dict[str, Any]]]:
        return (PolicyState, (self._data,))

    def __repr__(self) -> str:
        return f"PolicyState({self._data!r})"


EMPTY_STATE = PolicyState()


@runtime_checkable
class CirculationPolicy(Protocol):
    """Picks Ω for each filter step.

    ``omega`` is called once per :meth:`~ccbf_manip.control.filter.CCBFController.filter`
    step in which N is defined (not on ``"degenerate_gradient"`` steps or when D/∇D are not
    finite), before T = ΩN is built, with the configuration, the distance-field evaluation,
    the nominal command and β(D) (−∞ for the CBF-QP). ``reset`` is called by the
    controller's ``reset`` (a new run). ``state`` is shown in ``FilterInfo.policy``: keep it
    small and read-only (a mapping).
    """

    def reset(self) -> None:
        """Forget everything learnt from earlier steps."""
        ...

    def omega(self, q: np.ndarray, evaluation: Evaluation, u_nominal: np.ndarray, *, beta: float) -> np.ndarray:
        """Ω (nv × nv, valid for :func:`~ccbf_manip.omega.check_omega`) for this step."""
        ...

    @property
    def state(self) -> Mapping[str, Any]:
        """A small read-only view of the policy's state (shown in ``FilterInfo.policy``)."""
        ...


class FixedOmega:
    """The same Ω at every step (the paper's choice; ``omega=ndarray`` of the controller).

    Args:
        omega:
            Ω, validated by :func:`~ccbf_manip.omega.check_omega` (skew-symmetric, orthonormal for
            even n, rank n − 1 for odd n).
        n:
            Expected size (the robot's nv), if known.
    """

    def __init__(self, omega: np.ndarray, *, n: int | None = None) -> None:
        self.matrix = check_omega(omega, n)
        self.matrix.setflags(write=False)

    def reset(self) -> None:
        """Nothing to forget."""

    def omega(self, q: np.ndarray, evaluation: Evaluation, u_nominal: np.ndarray, *, beta: float) -> np.ndarray:
        """The fixed Ω."""
        return self.matrix

    @property
    def state(self) -> Mapping[str, Any]:
        """Empty: a fixed Ω has no state."""
        return EMPTY_STATE

    def __repr__(self) -> str:
        return f"FixedOmega(n={self.matrix.shape[0]})"


# ----------------------------------------------------------------------------------------
# automatic circulation direction
# ----------------------------------------------------------------------------------------
def _shifted_pairs(n: int, shift: int) -> list[tuple[int, int]]:
    """Adjacent index pairs starting at ``shift`` (cyclic); odd n leaves index shift − 1 (mod n) out."""
    order = [(shift + k) % n for k in range(n)]
    return [(order[k], order[k + 1]) for k in range(0, n - 1, 2)]


def candidate_omegas(n: int, base: np.ndarray | None = None) -> list[np.ndarray]:
    """Valid Ω candidates for :class:`AutoCirculation`: base, −base, then ± other pairings.

    The other pairings are the paper's index-pairing recipe (§IV-B/C,
    :func:`~ccbf_manip.omega.omega_from_pairs`) on the adjacent pairs shifted by one and by two
    (for odd n they leave a different joint in the kernel). ``base`` defaults to
    :func:`~ccbf_manip.omega.default_omega`. n = 2 has only ±base.
    """
    from ..omega import default_omega, omega_from_pairs

    first = default_omega(n) if base is None else check_omega(base, n)
    out = [first, -first]
    if n >= 3:
        for shift in (1, 2):
            W = omega_from_pairs(n, _shifted_pairs(n, shift))
            if not any(np.allclose(W, C) or np.allclose(-W, C) for C in out):
                out += [W, -W]
    return [check_omega(W, n) for W in out]


class AutoCirculation:
    r"""Chooses Ω per step among valid candidates: entry choice, stall switch, hysteresis.

    * **entry** — at the first call in the circulation band β(D) > 0 (and, with ``reentry``, at
      later entries after ``reentry`` calls outside it, until the first switch): with a
      look-ahead (``nominal`` or ``lookahead`` given; what ``omega="auto"`` does when the
      controller has a goal), the candidate whose short fixed-Ω rollout of the CCBF-QP scores
      best (:class:`~ccbf_manip.control.lookahead.Lookahead`: 5 s, min V + final V), over all
      candidates (``entry_pair=True``: over {Ω_cur, −Ω_cur}); without, from {Ω_cur, −Ω_cur} the
      one whose unit tangent T̂ = ΩN/‖ΩN‖ best agrees with the nominal command: argmax T̂ᵀu_d
      (u_d = −∇V; T̂ ⊥ N, so this scores the part of u_d along the obstacle, and ±Ω have
      opposite scores). Measured (panda ``single``, 40 scenes, 20 s): agreement reaches 90 %
      (seed 1); the 5 s look-ahead over the pair 97.5 / 95 / 95 % (seeds 0 / 1 / 2), over all
      candidates 100 % on each (a wrong side often looks as good for the first seconds: V
      falls along both tangents before one turns away). Over all candidates the paper's
      planar arm with its printed Ω first takes another pairing (lowest V within 5 s) that
      stalls; the untried-first switch order below brings it to −Ω, which arrives;
    * **orbit** — q is sampled every ``sample_every`` calls (in the band or not: measured on the
      panda ``single`` suite, an orbit can leave and re-enter the band, the entry choice flipping
      ±Ω each lap, period ≈ 6 s); when q comes back
      within ``orbit_distance`` of a sample at least ``window`` calls old and V has not fallen by
      the fraction ``progress`` since that sample, the robot is on a closed orbit (the limit cycle
      of the paper's arm with its printed Ω): switch. V alone cannot tell an orbit from a detour:
      with −Ω the paper's arm raises V from 0.63 to 2.24 for 7 s before it arrives (measured);
    * **stall** — the best V reached must fall by ``progress`` within every ``stall_window`` calls;
    * **standstill** — q moved less than ``still_distance`` over ``still_calls`` calls (a
      spurious equilibrium): switch at once;
    * **switch order** — with a look-ahead, the best candidate by look-ahead from the current
      q among those not yet tried since the entry (all tried: among all others); without,
      first −Ω_cur if not yet tried in this band episode, then the best-agreeing untried
      candidate, then the best-agreeing other one;
    * **hysteresis** — every switch doubles ``window``, ``stall_window`` and ``still_calls`` (up to
      ``max_window``), clears the orbit history and ends the entry choice (later entries keep
      Ω): each new choice is kept longer, so the policy cannot chatter.

    What holds: every call is a CCBF-QP with a valid Ω (each candidate passes
    :func:`~ccbf_manip.omega.check_omega`), and Ω changes only between calls, never inside one;
    so Theorem 1 (feasibility) and the barrier row's forward invariance of D ≥ 0 hold at every
    step — neither involves Ω. The hysteresis bounds the number of switches: the s-th switch
    comes at least w_s = min(2^(s−1)·w₀, max_window) calls after the previous one
    (w₀ = min(window, stall_window, still_calls): the switch clears the orbit samples, the stall
    window and the standstill history), so T calls hold at most
    ⌈log₂(max_window / w₀)⌉ + 1 + T / max_window switches (10 + T/6000 with the defaults). The
    look-ahead runs on a private controller and changes only which valid Ω is chosen. What does not hold: the paper's argument against
    spurious equilibria and for convergence assumes one fixed Ω; across a switch the robot may
    retrace its path, a look-ahead only predicts the first seconds, and no reach guarantee is
    claimed (the escape benchmark measures it, ``ccbf-manip escape``).

    Args:
        n:
            Size of Ω (the robot's nv).
        base:
            The first candidate (used until the first entry); default Ω when ``None``.
        candidates:
            Explicit candidate list (overrides ``base``); default :func:`candidate_omegas`.
        potential:
            V(q) for the stall test; ``None`` with ``goal``: V = ½‖q ⊖ q_g‖² (``model`` gives ⊖,
            else q − q_g). Neither: no stall test (entry choice and standstill switches only).
        goal, model:
            See ``potential``.
        choose_at_entry:
            ``False`` keeps the current Ω at band entries (only orbit/stall/standstill switches).
        nominal:
            u_d(q) for the look-ahead rollouts (with a potential or goal): builds a
            :class:`~ccbf_manip.control.lookahead.Lookahead` with its defaults.
        lookahead:
            A :class:`~ccbf_manip.control.lookahead.Lookahead` (overrides ``nominal``), ``False`` for
            none, ``None`` (default): one if ``nominal`` is given. The controller binds it
            (:meth:`bind`) to its field, gains and box.
        entry_pair:
            ``True``: the entry look-ahead scores only {Ω_cur, −Ω_cur}; ``False`` (default): every
            candidate (measured above: 95–97.5 % vs 100 % on panda ``single``).
        window, orbit_distance, sample_every, progress, stall_window, max_window, reentry, still_calls, still_distance:
            See above. Defaults (calls at dt = 0.01 s): orbit age 200 calls (2 s) within 0.05 rad,
            samples every 10 calls, progress 5 %, stall window 1500 calls (15 s: the arm's
            detour above lasts 11 s), max window 6000, no re-entry choice (``None``; measured on
            panda ``single`` scene 3: re-choosing at every entry flipped ±Ω lap after lap, a
            12.6 s orbit across two entries, timeout at 40 s; choosing once, it arrived at 17.5 s
            after one orbit switch), standstill = less
            than 3e-4 rad in 30 calls (1e-3 rad/s, the simulator's stuck speed, in 0.3 s instead
            of its 1 s).
    """

    def __init__(
        self,
        n: int,
        *,
        base: np.ndarray | None = None,
        candidates: list[np.ndarray] | None = None,
        potential: Any = None,
        goal: np.ndarray | None = None,
        model: Any = None,
        window: int = 200,
        orbit_distance: float = 0.05,
        sample_every: int = 10,
        progress: float = 0.05,
        stall_window: int = 1500,
        max_window: int = 6000,
        reentry: int | None = None,
        still_calls: int = 30,
        still_distance: float = 3e-4,
        choose_at_entry: bool = True,
        nominal: Any = None,
        lookahead: Lookahead | bool | None = None,
        entry_pair: bool = False,
    ) -> None:
        cands = candidates if candidates is not None else candidate_omegas(n, base)
        if len(cands) == 0:
            raise ValueError("candidates must hold at least one Omega")
        self.candidates = [check_omega(W, n) for W in cands]
        for W in self.candidates:
            W.setflags(write=False)
        if not (isinstance(window, int) and window >= 1 and max_window >= max(window, stall_window)):
            raise ValueError(
                f"window must be an int >= 1 and max_window >= window, stall_window; got {window}, {stall_window}, {max_window}"
            )
        if not (orbit_distance > 0 and sample_every >= 1):
            raise ValueError(f"orbit_distance must be > 0 and sample_every >= 1, got {orbit_distance}, {sample_every}")
        if not 0.0 <= progress < 1.0:
            raise ValueError(f"progress must be in [0, 1), got {progress}")
        if still_calls < 2 or not still_distance >= 0:
            raise ValueError(f"still_calls must be >= 2 and still_distance >= 0, got {still_calls}, {still_distance}")
        self.potential = potential if potential is not None else _goal_potential(goal, model)
        self.window0, self.progress, self.max_window = window, float(progress), int(max_window)
        self.stall_window0, self.orbit_distance, self.sample_every = (
            int(stall_window),
            float(orbit_distance),
            int(sample_every),
        )
        self.reentry = math.inf if reentry is None else int(reentry)
        self.still_calls, self.still_distance = int(still_calls), float(still_distance)
        self.choose_at_entry = bool(choose_at_entry)
        self.lookahead = self._as_lookahead(lookahead, nominal)
        self.entry_pair = bool(entry_pair)
        self.reset()

    def _as_lookahead(self, lookahead: Lookahead | bool | None, nominal: Any) -> Lookahead | None:
        if isinstance(lookahead, Lookahead):
            return lookahead
        if lookahead is False or (lookahead is None and nominal is None):
            return None
        if nominal is None or self.potential is None:
            raise ValueError("a look-ahead (nominal or lookahead=True) needs nominal and a potential or goal")
        return Lookahead(nominal, self.potential)

    def bind(self, controller: Any) -> None:
        """Called by :class:`~ccbf_manip.control.filter.CCBFController` once built.

        The look-ahead takes its private controller from it (no-op without a look-ahead).
        """
        if self.lookahead is not None:
            self.lookahead.bind(controller)

    def _ahead(self) -> Lookahead | None:
        return self.lookahead if self.lookahead is not None and self.lookahead.bound else None

    def reset(self) -> None:
        """Forget the run: back to ``candidates[0]``."""
        self._index = 0
        self._switches = self._entries = 0
        self._in_band = False
        self._window = self.window0
        self._stall_window = self.stall_window0
        self._reason = ""
        self._out: float = math.inf  # the first call in the band is an entry
        self._samples: list[tuple[int, np.ndarray, float]] = []
        self._t = self._t_check = 0
        self._V_best = self._V_check = math.inf
        self._tried: set[int] = {0}
        self._still = self.still_calls
        self._recent: deque[np.ndarray] = deque(maxlen=self._still)
        self._state: PolicyState | None = None

    @property
    def state(self) -> Mapping[str, Any]:
        """index, switches, entries, in_band, window, reason (``"entry"``, ``"orbit"``, ``"stall"``, ``"standstill"``)."""
        if self._state is None:
            self._state = PolicyState(index=self._index, switches=self._switches, entries=self._entries,
                                      in_band=self._in_band, window=self._window, reason=self._reason)  # fmt: skip
        return self._state

    def scores(self, N: np.ndarray, u_nominal: np.ndarray) -> np.ndarray:
        """T̂_kᵀ u_d for every candidate (−inf where Ω_k N = 0)."""
        out = np.full(len(self.candidates), -math.inf)
        for k, W in enumerate(self.candidates):
            T = W @ N
            tn = math.sqrt(float(T @ T))
            if tn > 1e-9:
                out[k] = float(T @ u_nominal) / tn
        return out

    def omega(self, q: np.ndarray, evaluation: Evaluation, u_nominal: np.ndarray, *, beta: float) -> np.ndarray:
        """Ω for this step (see the class docstring)."""
        self._t += 1
        g = np.asarray(evaluation.gradient, dtype=float)
        gn = math.sqrt(float(g @ g))
        in_band = math.isfinite(beta) and beta > 0.0 and gn > 0.0 and math.isfinite(gn)
        N = g / gn if gn > 0.0 and math.isfinite(gn) else g
        if self._t % self.sample_every == 0 and self.potential is not None and self._orbit(q, self._V(q)):
            self._switch(q, N, u_nominal, "orbit")
        if not in_band:
            if self._in_band:
                self._in_band, self._state = False, None
            self._out += 1
            return self.candidates[self._index]
        if not self._in_band and self._out >= self.reentry:
            self._enter(q, N, u_nominal)
        self._in_band, self._out, self._state = True, 0, None
        self._watch(q, N, u_nominal)
        return self.candidates[self._index]

    # ------------------------------------------------------------------ internals
    def _V(self, q: np.ndarray) -> float:
        return float(self.potential(q)) if self.potential is not None else math.inf

    def _restart(self, q: np.ndarray) -> None:
        """New observation period (after a switch): forget the orbit samples and the stall window."""
        self._t_check = self._t
        self._V_best = self._V_check = self._V(q)
        self._recent = deque(maxlen=self._still)
        self._samples = []

    def _enter(self, q: np.ndarray, N: np.ndarray, u_nominal: np.ndarray) -> None:
        """Band entry: choose ±Ω_cur by agreement with u_d — until the first switch (then keep Ω)."""
        self._entries += 1
        self._recent = deque(maxlen=self._still)
        if self.choose_at_entry and self._switches == 0:
            ahead = self._ahead()
            if ahead is not None:
                pool = [self._index, self._negation(self._index)] if self.entry_pair else range(len(self.candidates))
                self._index, _ = ahead.choose(q, self.candidates, sorted(set(pool)))
            else:
                sc = self.scores(N, u_nominal)
                pair = [self._index, self._negation(self._index)]
                self._index = max(pair, key=lambda k: sc[k])
            self._tried = {self._index}
            self._reason = "entry"

    def _negation(self, k: int) -> int:
        W = self.candidates[k]
        for j, C in enumerate(self.candidates):
            if j != k and np.allclose(C, -W):
                return j
        return k

    def _watch(self, q: np.ndarray, N: np.ndarray, u_nominal: np.ndarray) -> None:
        """In the band: standstill and stall tests."""
        self._recent.append(np.array(q, dtype=float))
        if (
            len(self._recent) == self._still
            and np.linalg.norm(self._recent[-1] - self._recent[0]) < self.still_distance
        ):
            self._switch(q, N, u_nominal, "standstill")
            return
        if self.potential is None:
            return
        self._V_best = min(self._V_best, self._V(q))
        if self._t - self._t_check >= self._stall_window:
            if self._V_best > (1.0 - self.progress) * self._V_check:
                self._switch(q, N, u_nominal, "stall")
            else:
                self._t_check, self._V_check = self._t, self._V_best

    def _orbit(self, q: np.ndarray, V: float) -> bool:
        """Q is back near a sample ≥ window calls old, with V not lower by ``progress`` (band or not)."""
        q = np.array(q, dtype=float)
        for t, qs, Vs in self._samples:
            if self._t - t < self._window:
                break
            if V > (1.0 - self.progress) * Vs and float(np.linalg.norm(q - qs)) < self.orbit_distance:
                return True
        self._samples.append((self._t, q, V))
        return False

    def _switch(self, q: np.ndarray, N: np.ndarray, u_nominal: np.ndarray, reason: str) -> None:
        if len(self.candidates) < 2:
            return
        neg = self._negation(self._index)
        ahead = self._ahead()
        if ahead is not None:
            others = [k for k in range(len(self.candidates)) if k != self._index]
            fresh = [k for k in others if k not in self._tried]
            new, _ = ahead.choose(q, self.candidates, fresh or others)
        elif neg not in self._tried and neg != self._index:
            new = neg
        else:
            sc = self.scores(N, u_nominal)
            order = [int(k) for k in np.argsort(-sc, kind="stable") if int(k) != self._index]
            fresh = [k for k in order if k not in self._tried]
            new = (fresh or order)[0]
        self._index = new
        self._tried.add(new)
        self._switches += 1
        self._window = min(2 * self._window, self.max_window)
        self._stall_window = min(2 * self._stall_window, self.max_window)
        self._still = min(2 * self._still, self.max_window)
        self._reason = reason
        self._state = None
        self._restart(q)

    def __repr__(self) -> str:
        return f"AutoCirculation(candidates={len(self.candidates)}, index={self._index}, switches={self._switches})"


def _goal_potential(goal: np.ndarray | None, model: Any) -> Any:
    """V(q) = ½‖q ⊖ q_g‖² (``pinocchio.difference`` with a model), or None without a goal."""
    if goal is None:
        return None
    g = np.array(goal, dtype=float)
    if model is None:
        return lambda q: 0.5 * float(np.sum((np.asarray(q, dtype=float) - g) ** 2))
    import pinocchio as pin

    return lambda q: 0.5 * float(np.sum(pin.difference(model, g, np.asarray(q, dtype=float)) ** 2))
