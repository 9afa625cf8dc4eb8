"""Tests for ccbf_manip.omega (paper §IV-B, §IV-C, §V-A, §V-B)."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from ccbf_manip.omega import (
    cayley,
    check_omega,
    default_omega,
    drone_omega,
    omega_from_pairs,
    omega_kernel,
    paper_arm_omega,
    random_omega,
)

ATOL = 1e-9
FAST = settings(max_examples=50, deadline=None)

dims = st.integers(min_value=2, max_value=16)
seeds = st.integers(min_value=0, max_value=2**32 - 1)


@st.composite
def random_pairs(draw, n: int):
    """A random valid pairing of {0..n-1} (odd n: one random index left out)."""
    perm = draw(st.permutations(list(range(n))))
    m = n // 2
    return [(perm[2 * k], perm[2 * k + 1]) for k in range(m)]


def cross2(r: np.ndarray, v: np.ndarray) -> float:
    """z-component of the 2-D cross product r x v."""
    return float(r[0] * v[1] - r[1] * v[0])


def all_builders(n: int, seed: int):
    return {
        "pairs_default": omega_from_pairs(n),
        "default": default_omega(n),
        "drone": drone_omega(n),
        "random": random_omega(n, rng=seed),
    }


def assert_valid_structure(w: np.ndarray, n: int) -> None:
    assert w.shape == (n, n)
    assert w.dtype == float
    np.testing.assert_allclose(w + w.T, 0.0, atol=ATOL)
    gram = w.T @ w
    if n % 2 == 0:
        np.testing.assert_allclose(gram, np.eye(n), atol=ATOL)
        assert omega_kernel(w) is None
    else:
        # orthogonal projector of rank n-1
        np.testing.assert_allclose(gram @ gram, gram, atol=ATOL)
        np.testing.assert_allclose(gram, gram.T, atol=ATOL)
        assert np.linalg.matrix_rank(w) == n - 1
        assert np.isclose(np.trace(gram), n - 1, atol=ATOL)
        k = omega_kernel(w)
        assert k is not None and k.shape == (n,)
        assert np.isclose(np.linalg.norm(k), 1.0)
        np.testing.assert_allclose(w @ k, 0.0, atol=ATOL)
        np.testing.assert_allclose(gram, np.eye(n) - np.outer(k, k), atol=ATOL)
    check_omega(w, n)


# --------------------------------------------------------------------- paper
def test_paper_n4_example_exact():
    # paper §IV-B: pairs (1,3), (2,4) (1-based)
    expected = np.array([[0, 0, 1, 0], [0, 0, 0, 1], [-1, 0, 0, 0], [0, -1, 0, 0]], dtype=float)
    got = omega_from_pairs(4, [(0, 2), (1, 3)])
    np.testing.assert_array_equal(got, expected)
    # order of pairs does not matter
    np.testing.assert_array_equal(omega_from_pairs(4, [(1, 3), (0, 2)]), expected)


def test_recipe_by_hand_n4():
    """Literal recipe: negate rows i_k, then swap rows i_k and j_k."""
    m = np.eye(4)
    for i, j in [(0, 2), (1, 3)]:
        m[i] *= -1
        m[[i, j]] = m[[j, i]]
    np.testing.assert_array_equal(m, omega_from_pairs(4, [(0, 2), (1, 3)]))


def test_paper_n2_omega1_omega2_and_rotation_sense():
    omega1 = np.array([[0.0, -1.0], [1.0, 0.0]])
    np.testing.assert_array_equal(omega_from_pairs(2, [(1, 0)]), omega1)
    np.testing.assert_array_equal(omega_from_pairs(2, [(0, 1)]), -omega1)
    np.testing.assert_array_equal(default_omega(2), -omega1)
    # Omega_1: moving along T around a disc increases the polar angle (CCW)
    c = np.array([1.0, -2.0])
    for theta in np.linspace(0, 2 * np.pi, 9):
        q = c + 0.7 * np.array([np.cos(theta), np.sin(theta)])
        normal = (q - c) / np.linalg.norm(q - c)  # grad of distance, points away
        t = omega1 @ normal
        assert cross2(q - c, t) > 0  # z-component of r x v > 0 <=> CCW
        # omega_2 (default pair (0,1)) is clockwise
        assert cross2(q - c, default_omega(2) @ normal) < 0


def test_pair_entries_sign_convention():
    w = omega_from_pairs(6, [(4, 1), (0, 3), (2, 5)])
    for i, j in [(4, 1), (0, 3), (2, 5)]:
        assert w[i, j] == 1.0 and w[j, i] == -1.0
    assert np.count_nonzero(w) == 6


def test_paper_arm_omega():
    w = paper_arm_omega()
    s = np.sqrt(3) / 3
    expected = s * np.array([[0, 1, -1, 1], [-1, 0, 1, 1], [1, -1, 0, 1], [-1, -1, -1, 0]], dtype=float)
    np.testing.assert_allclose(w, expected, rtol=0, atol=1e-15)
    out = check_omega(w, 4)
    np.testing.assert_array_equal(out, w)
    assert_valid_structure(w, 4)
    off = w[~np.eye(4, dtype=bool)]
    np.testing.assert_allclose(np.abs(off), s)


def test_drone_omega_paper_15():
    w = drone_omega()
    assert w.shape == (15, 15)
    eye = np.eye(15)
    # rows: e_2, -e_1, e_4, -e_3, ..., e_14, -e_13, 0 (1-based)
    for m in range(7):
        np.testing.assert_array_equal(w[2 * m], eye[2 * m + 1])
        np.testing.assert_array_equal(w[2 * m + 1], -eye[2 * m])
    np.testing.assert_array_equal(w[14], 0.0)
    check_omega(w, 15)
    np.testing.assert_array_equal(omega_kernel(w), eye[14])
    # equals the adjacent pairing exactly (no per-pair sign flip)
    pairs = [(2 * m, 2 * m + 1) for m in range(7)]
    np.testing.assert_array_equal(w, omega_from_pairs(15, pairs))
    np.testing.assert_array_equal(w, default_omega(15))


def test_default_omega_odd_last_index_unpaired():
    for n in (3, 5, 7):
        w = default_omega(n)
        np.testing.assert_array_equal(w[n - 1], 0.0)
        np.testing.assert_array_equal(w[:, n - 1], 0.0)
        np.testing.assert_array_equal(omega_kernel(w), np.eye(n)[n - 1])


# ------------------------------------------------------------ property tests
@FAST
@given(n=dims, seed=seeds)
def test_builders_structure(n, seed):
    for name, w in all_builders(n, seed).items():
        try:
            assert_valid_structure(w, n)
        except AssertionError as exc:  # pragma: no cover - diagnostic
            raise AssertionError(f"builder {name}, n={n}: {exc}") from exc


@FAST
@given(data=st.data(), n=dims, seed=seeds)
def test_random_pairings(data, n, seed):
    pairs = data.draw(random_pairs(n))
    w = omega_from_pairs(n, pairs)
    assert_valid_structure(w, n)
    wr = random_omega(n, rng=seed, pairs=pairs)
    assert_valid_structure(wr, n)
    if n % 2 == 1:
        (u,) = set(range(n)) - {a for p in pairs for a in p}
        np.testing.assert_array_equal(omega_kernel(w), np.eye(n)[u])
        # random_omega kernel is Q e_u (up to sign), Q = cayley(B), B ~ rng
        q = cayley(np.random.default_rng(seed).standard_normal((n, n)))
        k = omega_kernel(wr)
        assert np.isclose(abs(k @ q[:, u]), 1.0, atol=1e-9)


@FAST
@given(n=dims, seed=seeds)
def test_tangent_orthogonal_to_normal(n, seed):
    gen = np.random.default_rng(seed)
    normal = gen.standard_normal(n)
    normal /= np.linalg.norm(normal)
    for w in all_builders(n, seed).values():
        t = w @ normal
        assert abs(normal @ t) < 1e-12
        k = omega_kernel(w)
        expected = 1.0 if k is None else 1.0 - (k @ normal) ** 2
        assert np.isclose(t @ t, expected, atol=1e-9)


@FAST
@given(n=dims, seed=seeds)
def test_cayley_orthonormal(n, seed):
    b = np.random.default_rng(seed).standard_normal((n, n))
    q = cayley(b)
    np.testing.assert_allclose(q.T @ q, np.eye(n), atol=1e-10)
    assert np.isclose(np.linalg.det(q), 1.0)
    # formula check: (I - A) Q = I + A
    a = b - b.T
    np.testing.assert_allclose((np.eye(n) - a) @ q, np.eye(n) + a, atol=1e-10)


def test_random_omega_reproducible_and_rng_types():
    a = random_omega(6, rng=3)
    np.testing.assert_array_equal(a, random_omega(6, rng=3))
    np.testing.assert_array_equal(a, random_omega(6, rng=np.random.default_rng(3)))
    assert not np.allclose(a, random_omega(6, rng=4))
    assert random_omega(5).shape == (5, 5)


def test_check_omega_returns_float_copy():
    src = omega_from_pairs(4).astype(int)
    out = check_omega(src)
    assert out.dtype == float and out is not src
    w = default_omega(4)
    out = check_omega(w)
    out[0, 0] = 5.0
    assert w[0, 0] == 0.0


def test_omega_kernel_none_for_even():
    assert omega_kernel(paper_arm_omega()) is None
    assert omega_kernel(random_omega(8, rng=0)) is None


# --------------------------------------------------------- invalid matrices
def test_reject_non_skew():
    w = default_omega(4)
    w[0, 1] += 0.3
    with pytest.raises(ValueError, match=r"not skew-symmetric: max \|Ω \+ Ωᵀ\| = 0\.3 > 1e-09"):
        check_omega(w)


def test_reject_non_orthonormal_even():
    with pytest.raises(ValueError, match=r"not orthonormal: max \|ΩᵀΩ − I\| = 0\.75"):
        check_omega(0.5 * default_omega(4))
    # an odd-style matrix with a kernel is not acceptable for even n
    w = default_omega(4)
    w[2:, :] = 0
    w[:, 2:] = 0
    with pytest.raises(ValueError, match="not orthonormal"):
        check_omega(w)


def test_reject_shapes():
    with pytest.raises(ValueError, match=r"shape \(3, 4\), expected \(5, 5\)"):
        check_omega(np.zeros((3, 4)), 5)
    with pytest.raises(ValueError, match=r"shape \(4, 4\), expected \(5, 5\)"):
        check_omega(default_omega(4), 5)
    with pytest.raises(ValueError, match="must be square"):
        check_omega(np.zeros((3, 4)))
    with pytest.raises(ValueError, match="2-D"):
        check_omega(np.zeros(4))
    with pytest.raises(ValueError, match="2-D"):
        check_omega(np.zeros((2, 2, 2)))
    with pytest.raises(ValueError, match="at least 2 x 2"):
        check_omega(np.zeros((1, 1)))


@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_reject_non_finite(bad):
    w = default_omega(4)
    w[1, 2] = bad
    with pytest.raises(ValueError, match=r"non-finite.*\(1, 2\)"):
        check_omega(w)


def test_reject_complex():
    with pytest.raises(ValueError, match="real"):
        check_omega(default_omega(4) * (1 + 0j))


@pytest.mark.parametrize("n", [5, 7, 9])
def test_reject_odd_rank_deficient(n):
    w = default_omega(n)
    w[0:2, :] = 0.0  # kill the (0, 1) pair: rank n - 3
    w[:, 0:2] = 0.0
    assert np.linalg.matrix_rank(w) == n - 3
    with pytest.raises(ValueError, match=rf"rank {n - 3}, expected n − 1 = {n - 1}.*projector"):
        check_omega(w)


def test_reject_odd_not_projector():
    with pytest.raises(ValueError, match=r"orthogonal projector.*max \|ΩᵀΩ − \(I − k kᵀ\)\| = 0\.75"):
        check_omega(0.5 * default_omega(5))


def test_atol_controls_acceptance():
    w = default_omega(4)
    w[0, 1] += 1e-6
    w[1, 0] -= 1e-6
    with pytest.raises(ValueError, match="not orthonormal"):
        check_omega(w)
    check_omega(w, atol=1e-5)


# ----------------------------------------------------------- invalid pairs
@pytest.mark.parametrize(
    ("n", "pairs", "match"),
    [
        (4, [(0, 3), (1, 3)], r"index 3 appears in two pairs"),
        (4, [(0, 1), (1, 0)], r"index 1 appears in two pairs"),
        (4, [(0, 4), (1, 2)], r"index 4 in pair \(0, 4\) is out of range for n = 4"),
        (4, [(-1, 0), (1, 2)], r"index -1 .* out of range"),
        (4, [(2, 2), (0, 1)], r"pairs index 2 with itself"),
        (4, [(0, 1)], r"even n = 4 every index must be paired.*\[2, 3\]"),
        (5, [(0, 1)], r"odd n = 5 exactly one index .*\[2, 3, 4\]"),
        (3, [], r"odd n = 3 exactly one index"),
        (4, [(0, 1, 2), (3, 0)], r"exactly two indices"),
        (4, [(0, 1.5), (2, 3)], r"non-integer"),
        (4, [3, (0, 1)], r"tuple \(i, j\)"),
    ],
)
def test_invalid_pairs(n, pairs, match):
    with pytest.raises(ValueError, match=match):
        omega_from_pairs(n, pairs)


def test_invalid_n():
    for builder in (omega_from_pairs, default_omega, drone_omega, random_omega):
        with pytest.raises(ValueError, match="n must be >= 2"):
            builder(1)
    with pytest.raises(TypeError):
        omega_from_pairs(4.0)


def test_cayley_rejects_bad_input():
    with pytest.raises(ValueError, match="square"):
        cayley(np.zeros((2, 3)))
    with pytest.raises(ValueError, match="non-finite"):
        cayley(np.full((2, 2), np.nan))
