"""The checks of docs/model.md, Checks, each expected number computed here from the parameters."""

from __future__ import annotations

import math

import numpy as np
import pytest
from conftest import pedal_rows, run_pedal

from emulator.model import observables
from emulator.model.states import S
from emulator.runner.offline import simulate

FULL_CYCLE = "0:0,0.1:0,0.15:100,2:100,2.05:0"
FRONT = [S.pk1, S.pk2]
REAR = [S.pk3, S.pk4]
CHAMBERS = FRONT + REAR


def _area(params, key: str) -> float:
    return math.pi * params.si(key) ** 2 / 4.0


def _kpa(trace, s) -> np.ndarray:
    return (trace.y[:, s] - trace.params.si("air.p_a")) / 1e3


def test_rest_holds_the_initial_state_for_60_s(params):
    trace = simulate(params, np.zeros(6001))
    drift = np.abs(trace.y - trace.y[0]).max(axis=0)
    assert drift[:28].max() < 1.0  # Pa
    assert drift[28:].max() < 1e-9


@pytest.mark.parametrize("pedal_pct", [35.0, 50.0, 65.0])
def test_lap_pressures_equal_the_analytic_balance(params, pedal_pct):
    """Held pedal: p12 solves the section-1 balance, p22 the section-2 balance with y2 = a2."""
    trace = run_pedal(f"0:0,0.1:0,0.3:{pedal_pct},4:{pedal_pct}", 4.0)
    y = trace.y[-1]
    pa = params.si("air.p_a")
    yh = pedal_pct / 100.0 * params.si("input.yh_full")
    bv = "brake_valve."
    ch, c1, c2 = params.si(bv + "ch"), params.si(bv + "c1"), params.si(bv + "c2")
    a1, a2 = params.si(bv + "a1"), params.si(bv + "a2")
    a12, a2p = _area(params, bv + "D1"), _area(params, bv + "D2")
    a3p, a4p = _area(params, bv + "D3"), _area(params, bv + "D4")
    f10, f20, f30, f40 = (params.si(bv + k) for k in ("F10", "F20", "F30", "F40"))
    # ch (yh - a1) - c1 a1 - F10 - A12 (p12 - pa) - F30 - A31 p11 + A32 p12 = 0
    p12 = (ch * (yh - a1) - c1 * a1 - f10 - f30 - a3p * y[S.p11] + a12 * pa) / (a12 - a3p)
    # y2 = a2: A2 (p13 - pa) - A2 (p22 - pa) - F20 - F40 - c2 a2 - A4 p21 + A4 p22 = 0
    p22 = (a2p * y[S.p13] - f20 - f40 - c2 * a2 - a4p * y[S.p21]) / (a2p - a4p)
    assert 50e3 < p12 - pa < 700e3  # a partial application, not saturated
    assert y[S.p12] == pytest.approx(p12, abs=1e3)
    assert y[S.p22] == pytest.approx(p22, abs=1e3)
    assert y[S.p2] == pytest.approx(y[S.p4], abs=1e3)  # relay: p2 = p4 at rest
    for k in FRONT:
        assert y[k] == pytest.approx(y[S.p22], abs=1e3)
    for k in REAR:
        assert y[k] == pytest.approx(y[S.p2], abs=1e3)


def test_air_mass_constant_while_exhausts_closed_and_falling_while_open(params):
    trace = run_pedal(FULL_CYCLE, 3.5)
    c, rt = trace.coefficients, params.si("air.R") * params.si("air.T")
    mass = np.array([observables.air_mass_kg(y, c, rt) for y in trace.y])
    exhaust = np.array(
        [
            sum(observables.exhaust_flows_g_s(y, yh, c, rt).values())
            for y, yh in zip(trace.y, trace.yh_m, strict=True)
        ]
    )
    t = trace.t
    # apply and hold (0.15 s .. 2 s): every exhaust closed at every frame boundary
    closed = (t > 0.16) & (t < 2.0)
    assert np.all(exhaust[closed] == 0.0)
    held = mass[closed]
    assert np.max(np.abs(held - held[0])) / held[0] < 1e-6
    assert np.max(np.abs(mass[t <= 0.1] - mass[0])) / mass[0] < 1e-9  # rest before
    # release: exhausts open, mass only decreases, and by a lot
    release = t >= 2.0
    assert exhaust[(t > 2.0) & (t < 2.3)].min() > 0
    assert np.all(np.diff(mass[release]) <= 1e-12 * mass[0])
    assert mass[-1] < held[-1] * 0.98


def test_z1_empty_front_still_brakes_through_push_through(params):
    trace = run_pedal(FULL_CYCLE, 2.0, drained=("Z1",))
    intact = run_pedal(FULL_CYCLE, 2.0)
    end = trace.y[-1]
    pa = params.si("air.p_a")
    assert np.all(end[FRONT] - pa > 100e3)  # front brakes, mechanically piloted
    assert np.all(end[FRONT] < intact.y[-1][FRONT])  # but weaker than with the pilot
    assert np.all(np.abs(end[REAR] - pa) < 1e3)  # no control pressure: rear does not brake


@pytest.mark.parametrize(("drained", "lost", "kept"), [("Z2", FRONT, REAR), ("Z3", REAR, FRONT)])
def test_one_reservoir_empty_the_other_axle_brakes_normally(params, drained, lost, kept):
    trace = run_pedal(FULL_CYCLE, 3.5, drained=(drained,))
    intact = run_pedal(FULL_CYCLE, 3.5)
    pa = params.si("air.p_a")
    assert np.abs(trace.y[:, lost] - pa).max() < 1e3
    diff = np.abs(trace.y[:, kept] - intact.y[:, kept]).max(axis=1)
    peak = (intact.y[:, kept] - pa).max()
    # at full pedal piston 1 pushes piston 2 for a moment (push-through), whose load differs
    # with Z2 empty: a transient difference of under 1 % of the peak; none once the valve laps
    assert diff.max() < 0.01 * peak
    hold = (trace.t > 1.0) & (trace.t < 2.0)
    assert diff[hold].max() < 1.0  # Pa


def _time_to_fraction(trace, states, fraction: float, t0: float) -> float:
    """First time after t0 at which every chamber in ``states`` has passed ``fraction`` of its final value."""
    pa = trace.params.si("air.p_a")
    p = trace.y[:, states] - pa
    final = p[-1]
    ok = np.all(p >= fraction * final, axis=1) & (trace.t >= t0)
    return float(trace.t[np.argmax(ok)])


def test_ten_metre_pipes_are_slower_than_five_metre(params):
    long = {f"pipes.pipe{n}_length": 10.0 for n in (5, 6, 8, 9)}
    slow = run_pedal(FULL_CYCLE.replace("2.05:0", "2.05:100"), 2.0, tuple(long.items()))
    fast = run_pedal(FULL_CYCLE.replace("2.05:0", "2.05:100"), 2.0)
    for states in (FRONT, REAR):
        assert _time_to_fraction(slow, states, 0.75, 0.1) > _time_to_fraction(fast, states, 0.75, 0.1) + 0.02


def test_rear_relay_axle_responds_faster_than_front(params):
    trace = run_pedal(FULL_CYCLE.replace("2.05:0", "2.05:100"), 2.0)
    for fraction in (0.1, 0.5, 0.75, 0.9):
        assert _time_to_fraction(trace, REAR, fraction, 0.1) < _time_to_fraction(trace, FRONT, fraction, 0.1)


def test_relay_exhaust_variants_agree_within_5_kpa_over_a_full_cycle(params):
    prop = run_pedal(FULL_CYCLE, 3.5)
    switching = run_pedal(FULL_CYCLE, 3.5, (("relay_valve.exhaust", "switching"),))
    diff = np.abs(prop.y[:, :28] - switching.y[:, :28]).max() / 1e3
    assert diff < 5.0
    assert np.abs(prop.y[:, REAR] - switching.y[:, REAR]).max() > 0  # the variants do differ


def test_full_pedal_reaches_the_equalised_reservoir_pressure(params):
    trace = run_pedal(FULL_CYCLE.replace("2.05:0", "2.05:100"), 2.0)
    end = trace.y[-1]
    # full travel opens both inlets fully: each circuit equalises with its own reservoir
    assert end[S.pk1] == pytest.approx(end[S.pz2], abs=1e3)
    assert end[S.pk3] == pytest.approx(end[S.pz3], abs=1e3)
    # isothermal: the reservoir pressure follows from the mass balance of its circuit
    assert _kpa(trace, S.pk3)[-1] > 700 and _kpa(trace, S.pk1)[-1] > 700


def test_pedal_and_plunger_inputs_are_the_same_input(params):
    rows = pedal_rows(params, "0:0,0.1:50", 0.3)
    assert rows[-1] == pytest.approx(0.5 * params.si("input.yh_full"))
    assert rows[0] == 0.0
