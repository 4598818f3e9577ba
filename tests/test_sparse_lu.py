"""The sparse pivot-free LU of the Newton matrix, its cancellation guard and the dense fallback."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import pedal_rows

from emulator.model import parameters
from emulator.model.derivatives import jacobian
from emulator.model.states import N_BRAKE_STATES, N_STATES, S
from emulator.model.wheels import vehicle_idle
from emulator.solver import lu_codegen, lu_unrolled, rodas, sparse_lu
from emulator.solver.integrator import make_integrator
from emulator.solver.jacobian import Structure, pattern


def _li(sym: sparse_lu.Symbolic, unrolled: int = 0) -> np.ndarray:
    return sym.packed(np.array([unrolled], dtype=np.int64))


def _solve(jac: np.ndarray, fac: float, sym: sparse_lu.Symbolic, b: np.ndarray) -> tuple[int, np.ndarray]:
    n = len(b)
    e, piv, diag0, tmp = np.zeros((n, n)), np.zeros(n, dtype=np.int64), np.zeros(n), np.zeros(n)
    li = _li(sym)
    mode = rodas._factor(jac, fac, li, e, piv, diag0)
    x = b.copy()
    rodas._solve(e, piv, li, mode, x, tmp)
    return mode, x


def _random_jacobian(p: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """A Jacobian on pattern ``p``: random entries, a negative diagonal."""
    jac = np.where(p, rng.standard_normal(p.shape) * 1e4, 0.0)
    np.fill_diagonal(jac, -np.abs(np.diag(jac)) - 1e3)
    return jac


def test_model_pattern_has_little_fill():
    sym = sparse_lu.symbolic(pattern())
    # a dense LU: n^2 entries and n^3 / 3 multiply-adds
    assert sym.fill.sum() <= 0.1 * N_STATES**2 and sym.multiply_adds < 0.01 * N_STATES**3 / 3
    assert sorted(sym.perm) == list(range(N_STATES))


def test_solves_newton_matrices_on_the_model_pattern():
    p = pattern()
    sym = sparse_lu.symbolic(p)
    rng = np.random.default_rng(3)
    for fac in (4e2, 4e4, 4e6):
        jac = _random_jacobian(p, rng)
        b = rng.standard_normal(N_STATES)
        mode, x = _solve(jac, fac, sym, b)
        assert mode == 1
        assert x == pytest.approx(np.linalg.solve(fac * np.eye(N_STATES) - jac, b), rel=1e-9, abs=1e-12)


def test_a_cancelled_pivot_falls_back_to_the_dense_pivoted_lu():
    p = np.ones((3, 3), dtype=bool)
    sym = sparse_lu.symbolic(p)
    # E = I - J = [[1, 1, 0], [1, 1.001, 0], [0, 0, 1]] in every order: the second pivot cancels
    e = np.array([[1.0, 1.0, 0.0], [1.0, 1.001, 0.0], [0.0, 0.0, 1.0]])
    jac = np.eye(3) - e
    b = np.array([1.0, 2.0, 3.0])
    mode, x = _solve(jac, 1.0, sym, b)
    assert mode == 2
    assert x == pytest.approx(np.linalg.solve(e, b), rel=1e-9)


def test_the_unrolled_lu_is_generated_for_the_model_pattern():
    st = Structure()
    # if not: python -m emulator.solver.lu_codegen
    assert lu_codegen.fingerprint(st.lu) == lu_unrolled.FINGERPRINT
    assert lu_codegen.fingerprint(st.brake_lu) == lu_unrolled.BRAKE_FINGERPRINT
    assert (lu_unrolled.N, lu_unrolled.N_BRAKE) == (N_STATES, N_BRAKE_STATES)
    assert lu_codegen.TARGET.read_text() == lu_codegen.source(st.lu, st.brake_lu)


@pytest.mark.parametrize("idle", [False, True], ids=["whole", "brake block"])
def test_the_unrolled_lu_equals_its_index_loops_bit_for_bit(idle):
    """The generated code against the generic loops on its own pattern (the brake block's: the first
    states of the whole)."""
    st = Structure()
    sym, n = (st.brake_lu, N_BRAKE_STATES) if idle else (st.lu, N_STATES)
    factor, solve = (
        (lu_unrolled.load_factor_brake, lu_unrolled.solve_brake)
        if idle
        else (lu_unrolled.load_factor, lu_unrolled.solve)
    )
    p = pattern()[:n, :n]
    rng = np.random.default_rng(12)
    for fac in (4e2, 4e4, 4e6):
        jac = _random_jacobian(p, rng)
        b = rng.standard_normal(n)
        mode, x_loops = _solve(jac, fac, sym, b)
        assert mode == rodas.SPARSE
        e, big = np.zeros((N_STATES, N_STATES)), np.zeros((N_STATES, N_STATES))
        big[:n, :n] = jac
        assert factor(big, fac, e)
        x = np.concatenate([b, np.zeros(N_STATES - n)])
        solve(e, x)
        assert np.array_equal(x[:n], x_loops)


def _cancelling(sym: sparse_lu.Symbolic) -> tuple[np.ndarray, int]:
    """A Jacobian (with fac = 0, E = -J) whose pivot ``i`` the elimination by an earlier pivot ``k``
    cancels: E = I but for E[i, k] = E[k, i] = 1 and E[i, i] = 1 + delta, so that pivot becomes
    delta, below PIVOT_CANCELLATION times its first value (E stays regular)."""
    n, perm = len(sym.perm), sym.perm
    for k in range(n):
        below = set(sym.below[sym.below_ptr[k] : sym.below_ptr[k + 1]].tolist())
        right = set(sym.right[sym.right_ptr[k] : sym.right_ptr[k + 1]].tolist())
        if both := sorted(below & right):
            i = both[0]
            jac = -np.eye(N_STATES)
            jac[perm[i], perm[k]] = jac[perm[k], perm[i]] = -1.0
            jac[perm[i], perm[i]] = -(1.0 + sparse_lu.PIVOT_CANCELLATION / 2)
            return jac, i
    raise AssertionError("no symmetric pair below and right of a pivot in the pattern")


@pytest.mark.parametrize("idle", [False, True], ids=["whole", "brake block"])
def test_the_unrolled_lu_refuses_a_cancelled_pivot_and_the_dense_lu_solves(idle):
    st = Structure()
    sym = st.brake_lu if idle else st.lu
    jac, i = _cancelling(sym)
    assert i > 0  # a pivot after the first: the flag has to carry through the elimination
    e = np.zeros((N_STATES, N_STATES))
    factor = lu_unrolled.load_factor_brake if idle else lu_unrolled.load_factor
    assert not factor(jac, 0.0, e)
    li = st.lu.packed(np.array([1], dtype=np.int64))
    piv, diag0, tmp = np.zeros(N_STATES, dtype=np.int64), np.zeros(N_STATES), np.zeros(N_STATES)
    mode = rodas._factor(jac, 0.0, li, e, piv, diag0, idle)
    assert mode == rodas.DENSE
    b = np.arange(1.0, N_STATES + 1.0)
    x = b.copy()
    rodas._solve(e, piv, li, mode, x, tmp)
    assert x == pytest.approx(np.linalg.solve(-jac, b), rel=1e-10)


def _cycle(li: np.ndarray | None) -> np.ndarray:
    """The brake's 10 s cycle (vehicle standing, solenoids off) frame by frame in compiled code, with
    the sparse LU index arrays ``li`` (None: the integrator's own)."""
    params = parameters.load()
    it = make_integrator(params, frame_s=0.01)
    if li is not None:
        it._lu_idx = li
    rows = pedal_rows(params, "0:0,0.5:0,0.6:100,2:100,2.1:0,3:0,3.2:40,4.5:40,4.7:0,6:0", 6.0)
    y, _ = it.advance_many(rows)
    return y


def test_an_idle_vehicle_leaves_the_brake_block_alone_bit_for_bit():
    """While the vehicle stands idle its rows are exact zeros, so each stage's vehicle part is zero and
    the brake's part is the brake block's own system: the brake block's LU gives the same states, bit
    for bit, as the whole system's (the generic loops over all states, which never take the block)."""
    params = parameters.load()
    it = make_integrator(params, frame_s=0.01)
    c = it.coefficients
    assert vehicle_idle(it.y, c) == 1.0
    # The block is what an idle frame's factorization takes:
    jac = np.zeros((N_STATES, N_STATES))
    jacobian(it.y, 0.0, c, it._state[0]["typical"], 1e-7, jac)
    work = np.zeros((N_STATES, N_STATES)), np.zeros(N_STATES, dtype=np.int64), np.zeros(N_STATES)
    assert rodas._factor(jac, 1e4, it._lu_idx, *work, True) == rodas.BRAKE
    assert rodas._factor(jac, 1e4, it._lu_idx, *work, False) == rodas.UNROLLED
    whole = Structure().lu.packed(np.zeros(1, dtype=np.int64))
    block, every = _cycle(None), _cycle(whole)
    assert np.ptp(block[:, S.pk1]) > 1e5  # the chambers did fill and vent
    assert np.array_equal(block, every)


def test_the_unrolled_lu_equals_the_index_loops_bit_for_bit():
    """Same operations in the same order: factors and solutions identical, not just close."""
    sym = Structure().lu
    p = pattern()
    rng = np.random.default_rng(11)
    li_loops = _li(sym)
    li_unrolled = _li(sym, unrolled=1)
    n = N_STATES
    for fac in (4e2, 4e4, 4e6):
        jac = _random_jacobian(p, rng)
        b = rng.standard_normal(n)
        results = []
        for li in (li_loops, li_unrolled):
            e, piv, diag0, tmp = np.zeros((n, n)), np.zeros(n, dtype=np.int64), np.zeros(n), np.zeros(n)
            mode = rodas._factor(jac, fac, li, e, piv, diag0)
            x = b.copy()
            rodas._solve(e, piv, li, mode, x, tmp)
            results.append((mode, e, x))
        (m1, e1, x1), (m2, e2, x2) = results
        assert (m1, m2) == (rodas.SPARSE, rodas.UNROLLED)
        assert np.array_equal(e1[sym.fill], e2[sym.fill]) and np.array_equal(x1, x2)


def test_the_unrolled_lu_refuses_a_cancelled_pivot_too():
    """A 2x2 block [[1, 1], [1, 1.001]] on the pattern: the second pivot cancels to 0.001 of itself,
    the unrolled code refuses, and the dense pivoted LU takes over."""
    sym = Structure().lu
    k, j = next(
        (k, j) for k in range(N_STATES) for j in range(k + 1, N_STATES) if sym.fill[k, j] and sym.fill[j, k]
    )
    a, b = int(sym.perm[k]), int(sym.perm[j])
    jac = np.zeros((N_STATES, N_STATES))
    jac[a, b] = jac[b, a] = -1.0
    jac[b, b] = -0.001
    li = _li(sym, unrolled=1)
    e, piv, diag0, tmp = (
        np.zeros((N_STATES, N_STATES)),
        np.zeros(N_STATES, dtype=np.int64),
        np.zeros(N_STATES),
        np.zeros(N_STATES),
    )
    mode = rodas._factor(jac, 1.0, li, e, piv, diag0)
    assert mode == rodas.DENSE
    rhs = np.arange(float(N_STATES))
    x = rhs.copy()
    rodas._solve(e, piv, li, mode, x, tmp)
    assert x == pytest.approx(np.linalg.solve(np.eye(N_STATES) - jac, rhs), rel=1e-9)
