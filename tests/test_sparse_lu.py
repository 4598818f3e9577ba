"""The sparse pivot-free LU of the Newton matrix, its cancellation guard and the dense fallback."""

from __future__ import annotations

import numpy as np
import pytest

from emulator.solver import rodas, sparse_lu
from emulator.solver.jacobian import pattern


def _li(sym: sparse_lu.Symbolic) -> tuple:
    return (sym.perm, sym.entries_ptr, sym.entries, sym.below_ptr, sym.below, sym.right_ptr, sym.right,
            sym.lower_ptr, sym.lower, sym.upper_ptr, sym.upper, sym.dense_ptr, sym.dense)  # fmt: skip


def _solve(jac: np.ndarray, fac: float, sym: sparse_lu.Symbolic, b: np.ndarray) -> tuple[int, np.ndarray]:
    n = len(b)
    e, piv, diag0, tmp = np.zeros((n, n)), np.zeros(n, dtype=np.int64), np.zeros(n), np.zeros(n)
    li = _li(sym)
    mode = rodas._factor(jac, fac, li, e, piv, diag0)
    x = b.copy()
    rodas._solve(e, piv, li, mode, x, tmp)
    return mode, x


def test_model_pattern_has_little_fill():
    sym = sparse_lu.symbolic(pattern())
    assert sym.fill.sum() <= 140 and sym.multiply_adds < 200
    assert sorted(sym.perm) == list(range(36))


def test_solves_newton_matrices_on_the_model_pattern():
    p = pattern()
    sym = sparse_lu.symbolic(p)
    rng = np.random.default_rng(3)
    for fac in (4e2, 4e4, 4e6):
        jac = np.where(p, rng.standard_normal(p.shape) * 1e4, 0.0)
        np.fill_diagonal(jac, -np.abs(np.diag(jac)) - 1e3)
        b = rng.standard_normal(36)
        mode, x = _solve(jac, fac, sym, b)
        assert mode == 1
        assert x == pytest.approx(np.linalg.solve(fac * np.eye(36) - jac, b), rel=1e-9, abs=1e-12)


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
