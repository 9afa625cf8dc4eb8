r"""Joint-limit terms F = g·(q_i − q_min,i) and F = g·(q_max,i − q_i) (paper §IV-A).

One pair of rows per 1-DoF joint with finite limits; ∇F is constant (±g on the joint's
velocity column), so every row is always computed.
"""

from __future__ import annotations

import math
from collections.abc import Collection, Sequence

import numpy as np
import pinocchio as pin

from .term import KinematicState, StatefulMethods, TermRows, TermValues

__all__ = ["JointLimits"]


def _limited(model: pin.Model, j: int) -> bool:
    """Whether joint ``j`` is 1-DoF with finite limits (a limit term pair)."""
    if model.nqs[j] != 1 or model.nvs[j] != 1:
        return False
    lo, hi = model.lowerPositionLimit[model.idx_qs[j]], model.upperPositionLimit[model.idx_qs[j]]
    return bool(np.isfinite(lo) and np.isfinite(hi) and hi - lo <= 1e9)


class JointLimits(StatefulMethods):
    """Lower and upper position-limit rows of every 1-DoF joint with finite limits.

    Parameters
    ----------
    model:
        The robot's Pinocchio model.
    gain:
        g in g·(q − q_min); a scalar or one value per limited joint (> 0, finite).
    enabled:
        ``False`` gives an empty term.
    exclude:
        Names of joints whose limits are left out (``DistanceField.release_joint_limits``).
    """

    geometric = False
    sparse = False

    def __init__(
        self,
        model: pin.Model,
        *,
        gain: float | Sequence[float] = 1.0,
        enabled: bool = True,
        exclude: Collection[str] = (),
    ) -> None:
        self.nv = model.nv
        limited = [j for j in range(1, model.njoints) if _limited(model, j)] if enabled else []
        g_all = np.broadcast_to(np.asarray(gain, dtype=float), (len(limited),)) if limited else np.zeros(0)
        if np.any(~np.isfinite(g_all)) or np.any(g_all <= 0):
            raise ValueError(f"joint_limit_gain must be > 0 and finite, got {gain}")
        unknown = sorted(set(exclude) - {model.names[j] for j in limited})
        if unknown:
            raise ValueError(f"exclude: {unknown} are not 1-DoF joints with finite limits of this model")
        #: joints whose limits are left out (bounded elsewhere, e.g. by the controller's limit rows)
        self.excluded = frozenset(exclude)
        rows_q: list[int] = []
        rows_v: list[int] = []
        signs: list[float] = []
        labels: list[str] = []
        joints: list[str] = []
        gains: list[float] = []
        for j, g_j in zip(limited, g_all.tolist(), strict=True):
            if model.names[j] in self.excluded:
                continue
            for sign, which in ((1.0, "lower"), (-1.0, "upper")):
                rows_q.append(model.idx_qs[j])
                rows_v.append(model.idx_vs[j])
                signs.append(sign)
                labels.append(f"{model.names[j]} {which}")
                joints.append(model.names[j])
                gains.append(g_j)
        #: the gain of every limited joint (model order), excluded ones included
        self.gains = {model.names[j]: g_j for j, g_j in zip(limited, g_all.tolist(), strict=True)}
        self.q_index = np.array(rows_q, dtype=int)
        self.v_index = np.array(rows_v, dtype=int)
        sign_arr = np.array(signs)
        lo = np.asarray(model.lowerPositionLimit)[self.q_index]
        hi = np.asarray(model.upperPositionLimit)[self.q_index]
        self.reference = np.where(sign_arr > 0, lo, hi)
        #: dF/dq of each row: +g (lower) or −g (upper)
        self.coefficient = np.array(gains) * sign_arr
        self._rows_cache: tuple[np.ndarray, TermRows] | None = None
        self.labels = labels
        #: the joint of each row
        self.joints = joints

    def values_at(self, q: np.ndarray) -> np.ndarray:
        """g·(q − q_min) and g·(q_max − q) per row at configuration ``q``."""
        return self.coefficient * (q[self.q_index] - self.reference)

    def evaluate(self, state: KinematicState, *, bound: float = math.inf, slack: float = math.inf) -> TermValues:
        """g·(q − q_min) and g·(q_max − q) per row (never culled)."""
        values = self.values_at(state.q)
        # the minimum on Python floats (a few rows: ~1 µs against ~4 µs for NumPy's reduction);
        # a non-finite row (a NaN q) leaves it to the field's NumPy reduction
        vs = values.tolist()
        low = min(vs) if vs and math.isfinite(sum(vs)) else None
        return TermValues(values, minimum=low)

    def gradients(
        self, state: KinematicState, values: TermValues, idx: np.ndarray, *, exact_below: float = math.inf
    ) -> TermRows:
        """Constant rows: ±g on the joint's velocity column; no witnesses, time-invariant.

        The rows of the last ``idx`` object are kept (read-only): the field asks for all rows, with
        the same index array, on every step.
        """
        cached = self._rows_cache
        if cached is not None and cached[0] is idx:
            return cached[1]
        out = np.zeros((idx.size, self.nv))
        out[np.arange(idx.size), self.v_index[idx]] = self.coefficient[idx]
        rows = TermRows(out)
        if not idx.flags.writeable:  # an index array that cannot change: keep its rows
            out.flags.writeable = False
            self._rows_cache = (idx, rows)
        return rows
