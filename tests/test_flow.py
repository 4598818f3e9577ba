"""Eq. (45) and the throttle coefficient: the properties docs/model.md, Flow claims."""

from __future__ import annotations

import math

import pytest

from emulator.model.flow import g, pipe_flow_coefficient, psi, segment_flow_coefficient

SHAPE = 1.13


@pytest.mark.parametrize(("p", "pj"), [(9e5, 1e5), (3e5, 2.9e5), (1.2e5, 1.0e5), (5e5, 4.999e5)])
def test_antisymmetric_and_positive_downhill(p, pj):
    assert g(p, pj, SHAPE) > 0
    assert g(pj, p, SHAPE) == pytest.approx(-g(p, pj, SHAPE), rel=1e-15)


def test_zero_at_equal_pressure_and_slope_one_over_shape_minus_one():
    p = 4e5
    assert g(p, p, SHAPE) == 0.0
    d = 1e-3
    slope_up = (g(p + d, p, SHAPE) - g(p, p, SHAPE)) / d
    slope_down = (g(p, p, SHAPE) - g(p - d, p, SHAPE)) / d
    expected = 1.0 / (SHAPE - 1.0)
    assert slope_up == pytest.approx(expected, rel=1e-6)
    assert slope_down == pytest.approx(expected, rel=1e-6)


def test_choked_limit_matches_isentropic_choked_flow():
    """psi g(p, 0) / (R T) must be the mass flow of a choked orifice."""
    kappa, r_gas, temp, choke = 1.4, 287.14, 293.0, 0.654
    area, p = 1e-4, 8e5
    assert g(p, 0.0, SHAPE) == pytest.approx(p / SHAPE)
    model = psi(area, kappa, r_gas, temp, choke) * g(p, 0.0, SHAPE) / (r_gas * temp)
    exact = (
        area * p * math.sqrt(kappa / (r_gas * temp)) * (2 / (kappa + 1)) ** ((kappa + 1) / (2 * (kappa - 1)))
    )
    assert model == pytest.approx(exact, rel=2e-3)


def test_pipe_coefficients_of_assumption_a1():
    assert pipe_flow_coefficient(1.0, 0.012, 0.03) == pytest.approx(0.535, abs=5e-4)
    mu5 = pipe_flow_coefficient(5.0, 0.012, 0.03)
    assert segment_flow_coefficient(5.0, 0.012, 0.03) == pytest.approx(2 * mu5)
    assert segment_flow_coefficient(0.01, 0.012, 0.03) == 1.0
