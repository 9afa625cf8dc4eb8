"""Circulation policies: who picks Ω (paper eq. 2, T = ΩN) at each filter step.

The paper fixes Ω once ("a different choice of Ω implies a different way to circulate the
obstacle"); :class:`FixedOmega` is that. A policy may instead pick Ω per step from the state
(e.g. switch to −Ω on a stall, issue 12). Every step is still a CCBF-QP with a valid Ω, so
the paper's safety and feasibility results (Theorem 1) hold call by call, provided the
policy only returns matrices that pass :func:`~ccbf_manip.omega.check_omega` (the
controller does not re-check them on the hot path).
"""

from __future__ import annotations

from collections.abc import Iterator, Mapping
from typing import Any, Protocol, runtime_checkable

import numpy as np

from ..field import Evaluation
from ..omega import check_omega

__all__ = ["CirculationPolicy", "FixedOmega", "PolicyState"]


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

    Parameters
    ----------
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
