"""The RODAS4 coefficients satisfy the Rosenbrock order conditions (Hairer & Wanner IV.7)."""

from __future__ import annotations

import numpy as np
import pytest

from emulator.solver import rodas as r


def _standard_form(embedded: bool):
    """alpha, Gamma, b of the standard form, from the implementation form (a, C, m)."""
    g = r.GAMMA
    s = 6
    a = np.zeros((s, s))
    a[1, :1] = [r.A21]
    a[2, :2] = [r.A31, r.A32]
    a[3, :3] = [r.A41, r.A42, r.A43]
    a[4, :4] = [r.A51, r.A52, r.A53, r.A54]
    a[5, :5] = [r.A51, r.A52, r.A53, r.A54, 1.0]  # stage 6 at the embedded solution
    cm = np.zeros((s, s))
    cm[1, :1] = [r.C21]
    cm[2, :2] = [r.C31, r.C32]
    cm[3, :3] = [r.C41, r.C42, r.C43]
    cm[4, :4] = [r.C51, r.C52, r.C53, r.C54]
    cm[5, :5] = [r.C61, r.C62, r.C63, r.C64, r.C65]
    m = np.array([r.A51, r.A52, r.A53, r.A54, 1.0, 0.0 if embedded else 1.0])
    gamma_inv = np.diag(np.full(s, 1.0 / g)) - cm  # C = diag(1/gamma) - Gamma^-1
    gam = np.linalg.inv(gamma_inv)
    return a @ gam, gam, m @ gam, g


def _conditions(alpha, gam, b, g):
    beta = alpha + gam - np.diag(np.diag(gam))  # beta_ij = alpha_ij + gamma_ij, j < i
    bp = beta.sum(axis=1)
    ai = alpha.sum(axis=1)
    return [
        (b.sum(), 1.0),
        (b @ bp, 0.5 - g),
        (b @ ai**2, 1 / 3),
        (b @ beta @ bp, 1 / 6 - g + g * g),
        (b @ ai**3, 1 / 4),
        (b @ (ai * (alpha @ bp)), 1 / 8 - g / 3),
        (b @ beta @ ai**2, 1 / 12 - g / 3),
        (b @ beta @ beta @ bp, 1 / 24 - g / 2 + 1.5 * g * g - g**3),
    ]


def test_order_4_conditions_hold():
    for k, (value, expected) in enumerate(_conditions(*_standard_form(embedded=False)), start=1):
        assert value == pytest.approx(expected, abs=1e-12), f"condition {k}"


def test_embedded_solution_has_order_3_not_4():
    conds = _conditions(*_standard_form(embedded=True))
    for k, (value, expected) in enumerate(conds[:4], start=1):
        assert value == pytest.approx(expected, abs=1e-12), f"condition {k}"
    assert any(abs(v - e) > 1e-6 for v, e in conds[4:])


def test_l_stable_at_infinity():
    alpha, gam, b, _ = _standard_form(embedded=False)
    full = alpha + gam
    r_inf = 1.0 - b @ np.linalg.solve(full, np.ones(6))
    assert abs(r_inf) < 1e-12
