"""Contract test: every QP backend in ccbf_manip.control.backends.BACKENDS solves the filter's QP.

Random QPs of the filter's form (min ½‖μ − u_d‖², barrier row Nᵀμ ≥ α, circulation row
T̂ᵀμ ≥ β with T̂ ⟂ N, user rows Aμ ≥ b with b ≤ 0, box |μ| ≤ r, β < min r so that it is
feasible, Theorem 1), some with the circulation row dropped and some without box. Each
solution must satisfy the KKT conditions (paper eq. 10): stationarity
u = u_d + N λ_N + T̂ λ_T + Aᵀλ_A − z_box, primal and dual feasibility, complementarity.
"""

from __future__ import annotations

import zlib

import numpy as np
import pytest

from ccbf_manip.control.backends import BACKENDS, DEFAULT_BACKEND, make_solver
from ccbf_manip.control.qp import INF, QPRows, QPSolver, kkt_residuals
from ccbf_manip.exceptions import ConfigurationError

TOL = 1e-6


def _random_qp(rng, n, n_user, box):
    """Rows and g of one random QP of the filter's form, feasible within ``box`` (or no box)."""
    rows = QPRows(n, n_user)
    N = rng.normal(size=n)
    N /= np.linalg.norm(N)
    t = rng.normal(size=n)
    t -= (t @ N) * N
    t /= np.linalg.norm(t)
    rmin = 0.5 if box is None else float(box.min())
    rows.set_barrier(N, float(rng.uniform(-0.5, 0.4)))
    rows.set_circulation(t if rng.random() < 0.8 else None, float(rng.uniform(-0.5, 0.9) * rmin))
    if n_user:
        A = rng.normal(size=(n_user, n))
        rows.set_user(A, -rng.uniform(0.0, 0.3, n_user) * np.linalg.norm(A, axis=1))
    ud = rng.normal(size=n) * rng.choice([0.1, 1.0, 5.0])
    return rows, -ud


@pytest.mark.parametrize("backend", sorted(BACKENDS))
@pytest.mark.parametrize("n,n_user,with_box", [(2, 0, True), (4, 0, False), (7, 0, True), (6, 2, True), (15, 0, False)])
def test_kkt_contract(backend, n, n_user, with_box):
    rng = np.random.default_rng([zlib.crc32(backend.encode()), n, n_user, with_box])
    solver = make_solver(backend)
    assert isinstance(solver, QPSolver) and solver.name == backend
    rows = QPRows(n, n_user)
    box = rng.uniform(0.5, 2.0, n) if with_box else None
    solver.setup(n, rows.n_in, box)
    solved = 0
    for k in range(150):
        qp_rows, g = _random_qp(rng, n, n_user, box)
        rows.C[:] = qp_rows.C
        rows.lower[:] = qp_rows.lower
        if k % 50 == 0:
            solver.reset()
        x, z, iterations, ok = solver.solve(g, rows.C, rows.lower)
        if not ok:  # user rows may make a draw infeasible; the barrier + circulation + box never do
            assert n_user, (backend, k)
            continue
        solved += 1
        assert x.shape == (n,) and z.shape == (rows.n_in + (n if with_box else 0),) and iterations >= 0
        res = kkt_residuals(x, z, g, rows.C, rows.lower, box)
        assert res.max() < TOL, (backend, k, res)
        # λ = −z_C: the multipliers of the rows in u = u_d + N λ_N + T̂ λ_T + Aᵀλ_A − z_box
        lam = -z[: rows.n_in]
        recon = -g + rows.C.T @ lam - (z[rows.n_in :] if with_box else 0.0)
        np.testing.assert_allclose(x, recon, atol=TOL)
        assert np.all(lam[rows.lower <= -INF / 2] == pytest.approx(0.0, abs=TOL))
    assert solved >= 100


@pytest.mark.parametrize("backend", sorted(BACKENDS))
def test_reset_gives_the_cold_result(backend):
    """After reset the same QP gives the same numbers as a fresh backend."""
    rng = np.random.default_rng(1)
    n = 4
    box = rng.uniform(0.5, 2.0, n)
    qps = [_random_qp(rng, n, 0, box) for _ in range(20)]

    def run(solver, items):
        return [solver.solve(g, rows.C, rows.lower)[0] for rows, g in items]

    fresh = make_solver(backend)
    fresh.setup(n, 2, box)
    expected = run(fresh, qps[:1])
    used = make_solver(backend)
    used.setup(n, 2, box)
    run(used, qps[5:])
    used.reset()
    np.testing.assert_array_equal(run(used, qps[:1])[0], expected[0])


def test_make_solver():
    assert make_solver(None).name == DEFAULT_BACKEND == "daqp"
    s = make_solver("proxsuite")
    assert make_solver(s) is s
    with pytest.raises(ConfigurationError, match=r"solver must be one of \[.*'proxsuite'.*gurobi"):
        make_solver("gurobi")
    with pytest.raises(ConfigurationError, match="got int"):
        make_solver(3)  # type: ignore[arg-type]


# warm start (the backend's reuse of its previous solve) vs a cold start of the same QP. proxsuite
# keeps the first QP's preconditioner, which moves x within its eps_abs = 1e-9 tolerance (measured:
# up to 1.5e-8 here, 2.8e-9 on the panda bench QPs); daqp ends on the same working set (exact).
WARM_TOL = {"proxsuite": 5e-8, "daqp": 1e-10}


@pytest.mark.parametrize("backend", sorted(BACKENDS))
@pytest.mark.parametrize("with_box", [True, False])
def test_warm_start_equals_cold_start(backend, with_box):
    """Thousands of updates (g, C, l together; only l; only g): the warm answer is the cold one.

    The first release saw proxsuite's WARM_START_WITH_PREVIOUS_RESULT return the previous
    solution after only l changed with a row active; the l-only updates cover that.
    """
    rng = np.random.default_rng([zlib.crc32(backend.encode()), with_box])
    n = 7
    box = rng.uniform(0.5, 2.0, n) if with_box else None
    warm = make_solver(backend)
    warm.setup(n, 2, box)
    cold = make_solver(backend)
    cold.setup(n, 2, box)
    worst = 0.0
    for _ in range(700):
        rows, g = _random_qp(rng, n, 0, box)
        variants = [(g, rows.lower.copy())]
        l2 = rows.lower.copy()
        l2[0] = rng.uniform(-0.5, 0.4)  # only l changes (the barrier row moves)
        variants.append((g, l2))
        variants.append((g + rng.normal(0.0, 0.3, n), l2))  # only g changes
        for gv, lv in variants:
            xw, _, _, ok_w = warm.solve(gv, rows.C, lv)
            cold.reset()
            xc, _, _, ok_c = cold.solve(gv, rows.C, lv)
            assert ok_w and ok_c
            worst = max(worst, float(np.abs(xw - xc).max()))
    assert worst < WARM_TOL[backend], worst
