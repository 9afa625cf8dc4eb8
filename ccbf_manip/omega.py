"""Circulation matrices Ω for the CCBF-QP.

The circulation CBF (CCBF) controller of Goncalves et al., *"Using Circulation
to Mitigate Spurious Equilibria in Control Barrier Function"*, adds to the
usual CBF constraint the circulation inequality Tᵀμ ≥ β(D), where the tangent
vector is ::

    T(q) = Ω N(q),    N(q) = ∇D(q) / ‖∇D(q)‖.

For even n Ω is skew-symmetric (NᵀT = 0) and orthonormal (‖T‖ = ‖N‖); for odd n (§IV-C) it is
skew-symmetric with ΩᵀΩ = I − k kᵀ, Ω k = 0, ‖k‖ = 1, so T vanishes only when N = ±k.

Builders (all return ``float`` arrays of shape ``(n, n)``):

* :func:`omega_from_pairs` -- the index-pairing recipe of §IV-B (and §IV-C for
  odd ``n``);
* :func:`cayley` and :func:`random_omega` -- Q Ω Qᵀ with a Cayley
  orthonormal Q (§IV-B);
* :func:`paper_arm_omega` -- the matrix of the 4-DoF arm example (§V-A);
* :func:`drone_omega` -- the 15-dimensional matrix of the multi-drone example
  (§V-B);
* :func:`default_omega` -- deterministic default for an ``n``-joint robot.

Validation: :func:`check_omega` and :func:`omega_kernel`.

Conventions: 0-based indices (the paper's n = 4 pairs (1,3), (2,4) are ``[(0, 2), (1, 3)]``);
a pair ``(i, j)`` gives ``Omega[i, j] = +1``, ``Omega[j, i] = -1``, i.e. T_i = N_j, T_j = −N_i:
clockwise in the ordered (q_i, q_j) plane; swap the pair, or negate the whole matrix (−Ω, every
plane), to reverse the circulation. Why Ω exists only up to a kernel for odd n, and the
geometric check of the sign convention, are in ``docs/omega.md``.
"""

from __future__ import annotations

import operator
from collections.abc import Sequence

import numpy as np

__all__ = [
    "cayley",
    "check_omega",
    "default_omega",
    "drone_omega",
    "omega_from_pairs",
    "omega_kernel",
    "paper_arm_omega",
    "random_omega",
]


# ----------------------------------------------------------------------------
# helpers
# ----------------------------------------------------------------------------
def _check_n(n: int) -> int:
    """Validate a dimension ``n`` (integer, ``n >= 2``) and return it as ``int``."""
    if isinstance(n, bool):
        raise TypeError(f"n must be an integer, got {n!r}")
    try:
        n = operator.index(n)
    except TypeError:
        raise TypeError(f"n must be an integer, got {n!r}") from None
    if n < 2:
        raise ValueError(
            f"n must be >= 2, got {n} (for n = 1 the tangent T = Omega N is "
            "identically zero, so no circulation is possible)"
        )
    return n


def _default_pairs(n: int) -> list[tuple[int, int]]:
    """Adjacent pairs ``(0, 1), (2, 3), ...``; for odd ``n`` index ``n-1`` is left out."""
    return [(i, i + 1) for i in range(0, n - 1, 2)]


def _validate_pairs(n: int, pairs: Sequence[tuple[int, int]]) -> tuple[list[tuple[int, int]], list[int]]:
    """Check a pairing of ``{0, ..., n-1}``; return ``(pairs, unpaired)``.

    Raises:
        ValueError:
            If a pair is malformed, pairs an index with itself, has an index out
            of range, an index occurs in two pairs, or the pairing does not cover
            all indices (even ``n``) / all but exactly one index (odd ``n``).
    """
    out: list[tuple[int, int]] = []
    owner: dict[int, tuple[int, int]] = {}
    for raw in pairs:
        try:
            pair = tuple(raw)
        except TypeError:
            raise ValueError(f"each pair must be a tuple (i, j) of two indices, got {raw!r}") from None
        if len(pair) != 2:
            raise ValueError(f"each pair must have exactly two indices, got {raw!r}")
        idx: list[int] = []
        for a in pair:
            if isinstance(a, (bool, np.bool_)):
                raise ValueError(f"pair {raw!r} contains a non-integer index {a!r}")
            try:
                idx.append(operator.index(a))
            except TypeError:
                raise ValueError(f"pair {raw!r} contains a non-integer index {a!r}") from None
        i, j = idx
        p = (i, j)
        for a in p:
            if not 0 <= a < n:
                raise ValueError(f"index {a} in pair {p} is out of range for n = {n} (valid: 0..{n - 1})")
        if i == j:
            raise ValueError(f"pair {p} pairs index {i} with itself")
        for a in p:
            if a in owner:
                raise ValueError(f"index {a} appears in two pairs: {owner[a]} and {p}")
            owner[a] = p
        out.append(p)
    unpaired = [a for a in range(n) if a not in owner]
    if n % 2 == 0 and unpaired:
        raise ValueError(f"for even n = {n} every index must be paired, but indices {unpaired} are unpaired")
    if n % 2 == 1 and len(unpaired) != 1:
        raise ValueError(
            f"for odd n = {n} exactly one index must be left unpaired (§IV-C), but indices {unpaired} are unpaired"
        )
    return out, unpaired


def _as_rng(rng: np.random.Generator | int | None) -> np.random.Generator:
    if isinstance(rng, np.random.Generator):
        return rng
    return np.random.default_rng(rng)


# ----------------------------------------------------------------------------
# builders
# ----------------------------------------------------------------------------
def omega_from_pairs(n: int, pairs: Sequence[tuple[int, int]] | None = None) -> np.ndarray:
    """Build Ω by the index-pairing recipe of the paper (§IV-B, §IV-C).

    Split {0, …, n − 1} into pairs (i_k, j_k). Start from the n × n identity,
    multiply row i_k by −1, then swap rows i_k and j_k. For odd n the single
    unpaired index u has its identity row set to zero (§IV-C), so row and
    column u of the result are zero.

    The result has, for every pair, ``Omega[i, j] = 1`` and
    ``Omega[j, i] = -1`` (all other entries zero); it is skew-symmetric and
    orthonormal for even ``n``, and for odd ``n`` satisfies
    ΩᵀΩ = I − e_u e_uᵀ with kernel e_u. See the module docstring for the
    induced rotation direction.

    Args:
        n (int):
            Dimension, ``n >= 2``.
        pairs (sequence of (int, int), optional):
            0-based index pairs. Every index may appear at most once; for even
            ``n`` all indices must be covered, for odd ``n`` exactly one is left
            out. Default: ``(0, 1), (2, 3), ...`` (odd ``n``: last index unpaired).

    Returns:
        numpy.ndarray:
            ``(n, n)`` float matrix.

    Raises:
        ValueError:
            If ``n < 2`` or ``pairs`` is not a valid pairing (the message names the
            offending index or pair).

    Examples:
        The paper's n = 4 example (1-based pairs (1,3), (2,4)):

        >>> omega_from_pairs(4, [(0, 2), (1, 3)]).astype(int)
        array([[ 0,  0,  1,  0],
               [ 0,  0,  0,  1],
               [-1,  0,  0,  0],
               [ 0, -1,  0,  0]])
    """
    n = _check_n(n)
    if pairs is None:
        pairs = _default_pairs(n)
    checked, unpaired = _validate_pairs(n, pairs)
    m = np.eye(n)
    for u in unpaired:  # §IV-C: the unpaired index's identity row is zeroed
        m[u, :] = 0.0
    for i, j in checked:
        m[i, :] *= -1.0
        m[[i, j], :] = m[[j, i], :]
    return m


def cayley(B: np.ndarray) -> np.ndarray:
    """Orthonormal matrix from the Cayley transform (§IV-B).

    ::

        A = B − Bᵀ,    Q = (I − A)⁻¹ (I + A).

    A is skew-symmetric, so I − A is always invertible (its eigenvalues are
    1 − iλ) and QᵀQ = I, det Q = 1.

    Args:
        B (array_like):
            Any real square matrix.

    Returns:
        numpy.ndarray:
            Orthonormal ``(n, n)`` float matrix.

    Raises:
        ValueError:
            If ``B`` is not a finite real square 2-D array.
    """
    b = np.asarray(B)
    if np.iscomplexobj(b):
        raise ValueError("B must be real")
    b = b.astype(float)
    if b.ndim != 2 or b.shape[0] != b.shape[1]:
        raise ValueError(f"B must be a square 2-D array, got shape {b.shape}")
    if not np.all(np.isfinite(b)):
        raise ValueError("B has non-finite entries (NaN or inf)")
    a = b - b.T
    eye = np.eye(b.shape[0])
    return np.linalg.solve(eye - a, eye + a)


def random_omega(
    n: int,
    *,
    rng: np.random.Generator | int | None = None,
    pairs: Sequence[tuple[int, int]] | None = None,
) -> np.ndarray:
    """Random circulation matrix Ω̂ = Q Ω Qᵀ (§IV-B).

    Ω = ``omega_from_pairs(n, pairs)`` and Q = ``cayley(B)`` with
    ``B = rng.standard_normal((n, n))``. Conjugation by an orthonormal Q
    preserves skew-symmetry and orthonormality. For odd ``n`` it also preserves
    the §IV-C structure: if u is the unpaired index,
    Ω̂ᵀΩ̂ = I − (Q e_u)(Q e_u)ᵀ and the kernel is Q e_u. The result is
    re-skew-symmetrised, (Ω̂ − Ω̂ᵀ)/2, to remove rounding asymmetry.

    Args:
        n (int):
            Dimension, ``n >= 2``.
        rng (numpy.random.Generator or int or None, keyword-only):
            Generator or seed for :func:`numpy.random.default_rng`.
        pairs (sequence of (int, int), optional, keyword-only):
            Pairing for the base matrix (see :func:`omega_from_pairs`).

    Returns:
        numpy.ndarray:
            ``(n, n)`` float matrix.
    """
    n = _check_n(n)
    base = omega_from_pairs(n, pairs)
    gen = _as_rng(rng)
    q = cayley(gen.standard_normal((n, n)))
    w = q @ base @ q.T
    return 0.5 * (w - w.T)


def paper_arm_omega() -> np.ndarray:
    """The Ω used for the 4-DoF planar arm of §V-A.

    ::

        Ω = (√3/3) · [ 0   1  −1   1]
                     [−1   0   1   1]
                     [ 1  −1   0   1]
                     [−1  −1  −1   0]

    (signs copied from the paper). It is skew-symmetric and orthonormal but not
    of the pairing form: every off-diagonal entry is non-zero.

    Returns:
        numpy.ndarray:
            ``(4, 4)`` float matrix.
    """
    s = np.sqrt(3.0) / 3.0
    return s * np.array(
        [
            [0.0, 1.0, -1.0, 1.0],
            [-1.0, 0.0, 1.0, 1.0],
            [1.0, -1.0, 0.0, 1.0],
            [-1.0, -1.0, -1.0, 0.0],
        ]
    )


def drone_omega(n: int = 15) -> np.ndarray:
    """The Ω of the multi-drone example (§V-B, n = 15).

    The paper writes Ω = [N₂  −N₁  N₄  −N₃  … N₁₄  −N₁₃  0]ᵀ, where N_k here
    denotes the k-th canonical basis vector e_k (1-based; not the normal vector
    N(q)). So the rows are e₂ᵀ, −e₁ᵀ, e₄ᵀ, −e₃ᵀ, …, e₁₄ᵀ, −e₁₃ᵀ, 0.

    In 0-based terms, row ``2m`` is e_{2m+1}ᵀ and row ``2m+1`` is −e_{2m}ᵀ,
    i.e. ``Omega[2m, 2m+1] = 1``, ``Omega[2m+1, 2m] = -1``. This is **exactly**
    ``omega_from_pairs(n, [(0, 1), (2, 3), ..., (12, 13)])`` =
    ``default_omega(n)`` (no sign flip of any pair is needed): each pair acts
    as the paper's Ω₂ in the (q_{2m}, q_{2m+1}) plane. For odd ``n`` the last
    row (and column) is zero, so the kernel is e_n (0-based index ``n-1``; for
    n = 15 and q = [p₁; …; p₅], p_i ∈ ℝ³, that is the third coordinate of
    robot 5).

    Args:
        n (int, default 15):
            Dimension, ``n >= 2``. For even ``n`` the trailing zero row is absent.

    Returns:
        numpy.ndarray:
            ``(n, n)`` float matrix.
    """
    n = _check_n(n)
    eye = np.eye(n)
    rows = []
    for r in range(n):
        if r % 2 == 0:
            rows.append(eye[r + 1] if r + 1 < n else np.zeros(n))  # N_{2m+2} (1-based)
        else:
            rows.append(-eye[r - 1])  # -N_{2m+1} (1-based)
    return np.array(rows)


def default_omega(n: int) -> np.ndarray:
    """Deterministic default Ω for a joint/configuration space of size ``n``.

    Equal to ``omega_from_pairs(n)``: adjacent pairs ``(0, 1), (2, 3), ...``
    (0-based), each acting as the paper's Ω₂ in its plane (§IV-B). For odd
    ``n`` the **last** index ``n-1`` is unpaired, so (§IV-C) Ω e_{n−1} = 0 and
    ΩᵀΩ = I − e_{n−1} e_{n−1}ᵀ.

    Rationale for the unpaired index: the tangent vanishes only when N = ±k
    (here k = e_{n−1}), which makes the circulation constraint infeasible
    whenever β > 0. For a serial arm with an odd number of joints (e.g. a 7-DoF
    arm), the last joint is usually the wrist/flange roll, whose motion rarely
    changes obstacle distances, so ∂D/∂q_{n−1} is small and N is rarely
    (close to) the kernel direction. It coincides with :func:`drone_omega`.

    Args:
        n (int):
            Dimension, ``n >= 2``.

    Returns:
        numpy.ndarray:
            ``(n, n)`` float matrix.
    """
    return omega_from_pairs(n)


# ----------------------------------------------------------------------------
# validation
# ----------------------------------------------------------------------------
def check_omega(omega: np.ndarray, n: int | None = None, *, atol: float = 1e-9) -> np.ndarray:
    """Validate a circulation matrix and return a float copy.

    Requirements (paper, Assumption 1-3 and §IV-C):

    * real, finite, 2-D, square, of shape ``(n, n)`` if ``n`` is given,
      ``n >= 2``;
    * skew-symmetric: max |Ω + Ωᵀ| ≤ ``atol``;
    * even ``n``: orthonormal, max |ΩᵀΩ − I| ≤ ``atol``;
    * odd ``n``: rank n − 1 and ΩᵀΩ = I − k kᵀ for a unit kernel vector k
      (an orthogonal projector of rank n − 1), i.e.
      max |ΩᵀΩ − (I − k kᵀ)| ≤ ``atol`` with k the eigenvector of the
      smallest eigenvalue of ΩᵀΩ.

    Args:
        omega (array_like):
            Candidate matrix.
        n (int, optional):
            Expected dimension.
        atol (float, keyword-only, default 1e-9):
            Absolute tolerance of the entrywise checks.

    Returns:
        numpy.ndarray:
            ``float`` copy of ``omega`` (values unchanged).

    Raises:
        ValueError:
            Naming the failing property and by how much, e.g.
            ``"omega is not skew-symmetric: max |Ω + Ωᵀ| = 0.3 > 1e-09"``.
    """
    if not (np.isfinite(atol) and atol >= 0):
        raise ValueError(f"atol must be a finite non-negative number, got {atol!r}")
    if n is not None:
        n = _check_n(n)
    raw = np.asarray(omega)
    if np.iscomplexobj(raw):
        raise ValueError("omega must be real, got a complex array")
    try:
        w = np.array(raw, dtype=float, copy=True)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"omega cannot be converted to a float array: {exc}") from None
    if w.ndim != 2:
        raise ValueError(f"omega must be a 2-D array, got {w.ndim}-D array of shape {w.shape}")
    if n is not None and w.shape != (n, n):
        raise ValueError(f"omega has shape {w.shape}, expected ({n}, {n})")
    if w.shape[0] != w.shape[1]:
        raise ValueError(f"omega must be square, got shape {w.shape}")
    m = w.shape[0]
    if m < 2:
        raise ValueError(f"omega must be at least 2 x 2, got shape {w.shape}")
    bad = ~np.isfinite(w)
    if bad.any():
        where = tuple(int(x) for x in np.argwhere(bad)[0])
        raise ValueError(f"omega has {int(bad.sum())} non-finite entries (NaN or inf), first at index {where}")

    skew_dev = float(np.max(np.abs(w + w.T)))
    if skew_dev > atol:
        raise ValueError(f"omega is not skew-symmetric: max |Ω + Ωᵀ| = {skew_dev:.3g} > {atol:g}")

    gram = w.T @ w
    eye = np.eye(m)
    if m % 2 == 0:
        orth_dev = float(np.max(np.abs(gram - eye)))
        if orth_dev > atol:
            raise ValueError(
                f"omega is not orthonormal: max |ΩᵀΩ − I| = {orth_dev:.3g} > {atol:g} "
                f"(n = {m} is even, so ΩᵀΩ = I is required)"
            )
        return w

    k = _smallest_eigvec(gram)
    proj_dev = float(np.max(np.abs(gram - (eye - np.outer(k, k)))))
    if proj_dev > atol:
        sv = np.linalg.svd(w, compute_uv=False)
        rank = int(np.sum(sv > max(atol, sv.max() * m * np.finfo(float).eps)))
        detail = (
            f"max |ΩᵀΩ − (I − k kᵀ)| = {proj_dev:.3g} > {atol:g}, singular values in [{sv.min():.3g}, {sv.max():.3g}]"
        )
        if rank != m - 1:
            raise ValueError(
                f"omega has rank {rank}, expected n − 1 = {m - 1} for odd n = {m} (§IV-C): "
                f"ΩᵀΩ must be an orthogonal projector I − k kᵀ of rank n − 1; {detail}"
            )
        raise ValueError(
            f"omega is not orthonormal on an (n − 1)-dim subspace: for odd n = {m}, ΩᵀΩ must be "
            f"an orthogonal projector I − k kᵀ of rank n − 1 (§IV-C); {detail}"
        )
    return w


def _smallest_eigvec(gram: np.ndarray) -> np.ndarray:
    """Unit eigenvector of the smallest eigenvalue of a symmetric matrix.

    Sign fixed so that the entry of largest magnitude is positive.
    """
    _, vecs = np.linalg.eigh(0.5 * (gram + gram.T))
    k = vecs[:, 0]
    if k[np.argmax(np.abs(k))] < 0:
        k = -k
    return k / np.linalg.norm(k)


def omega_kernel(omega: np.ndarray, *, atol: float = 1e-9) -> np.ndarray | None:
    """Unit kernel vector k of an odd-dimensional Ω (§IV-C).

    ``omega`` is first validated with :func:`check_omega`. For odd n, returns
    the unit k with Ω k = 0 and ΩᵀΩ = I − k kᵀ (the eigenvector of the zero
    eigenvalue of ΩᵀΩ), with the sign chosen so that its largest-magnitude
    entry is positive. The tangent T = Ω N vanishes exactly when N = ±k. For
    even n, Ω is invertible and ``None`` is returned.

    Args:
        omega (array_like):
            Circulation matrix.
        atol (float, keyword-only, default 1e-9):
            Tolerance passed to :func:`check_omega`.

    Returns:
        numpy.ndarray or None:
            Shape ``(n,)`` unit vector for odd ``n``; ``None`` for even ``n``.
    """
    w = check_omega(omega, atol=atol)
    if w.shape[0] % 2 == 0:
        return None
    return _smallest_eigvec(w.T @ w)
