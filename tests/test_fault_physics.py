"""The model's fault slots: a pneumatic fault changes what it should and nothing else.

Each fault edits a copy of the healthy coefficients (emulator.faults.pneumatic);
the run is compared with the healthy run of the same pedal profile.
"""

from __future__ import annotations

import numpy as np
import pytest
from conftest import pedal_rows, run_pedal

from emulator.faults import pneumatic
from emulator.model import coefficients, observables
from emulator.model.coefficients import LEAK0, VOLUME0, K, leak_psi
from emulator.model.flow import g
from emulator.model.rhs import rhs
from emulator.model.states import N_PRESSURES, S, initial_state
from emulator.runner.offline import simulate
from emulator.vehicle.setup import VehicleSetup

APPLY = "0:0,0.2:0,0.25:60,2:60"
DURATION = 2.0
FRONT = [S.pk1, S.pk2]
REAR = [S.pk3, S.pk4]


def _run(params, fault, profile: str = APPLY):
    c = VehicleSetup().coefficients(params)
    fault.apply(c)
    return simulate(params, pedal_rows(params, profile, DURATION), coeffs=c)


#: "Unchanged": within the solver's accuracy. The fault changes the step sizes of the one coupled
#: system, so an unaffected circuit differs from the healthy run by round-off of the tolerances.
SAME_PA = 20.0


def _same(a: np.ndarray, b: np.ndarray) -> bool:
    return bool(np.abs(a - b).max() <= SAME_PA)


def _kpa(trace, states) -> np.ndarray:
    return (trace.y[:, states] - trace.params.si("air.p_a")) / 1e3


def test_healthy_fault_slots_are_off(params):
    c = VehicleSetup().coefficients(params)
    assert pneumatic.healthy(c)
    assert c[K.Y1_FIXED_ON] == c[K.Y2_FIXED_ON] == 0.0
    # every pressure state but the chambers has its fixed volume for the leak term
    chambers = {int(s) for s in (S.pk1, S.pk2, S.pk3, S.pk4)}
    assert all((c[VOLUME0 + i] > 0) != (i in chambers) for i in range(N_PRESSURES))


def test_leak_term_is_the_flow_law_through_the_orifice(params):
    """d(pz1)/dt drops by psi g(p, pa) / V exactly; no other state changes."""
    c = VehicleSetup().coefficients(params)
    y = initial_state(coefficients.supply_pressure_abs(params), params.si("air.p_a"))
    healthy, leaking = np.zeros_like(y), np.zeros_like(y)
    rhs(y, 0.0, c, healthy)
    d = 2e-3
    pneumatic.Leak("pz1", d * 1e3).apply(c)
    rhs(y, 0.0, c, leaking)
    psi = (
        params.si("flow.choke_coefficient")
        * np.pi
        * d
        * d
        / 4
        * np.sqrt(params.si("air.kappa") * params.si("air.R") * params.si("air.T"))
    )
    assert c[LEAK0 + S.pz1] == pytest.approx(psi, rel=1e-12)
    assert leak_psi(c, d) == pytest.approx(psi, rel=1e-12)
    expect = -psi * g(y[S.pz1], params.si("air.p_a"), params.si("flow.shape")) / params.si("containers.V_z1")
    assert leaking[S.pz1] - healthy[S.pz1] == pytest.approx(expect, rel=1e-12)
    others = np.arange(len(y)) != S.pz1
    assert np.array_equal(leaking[others], healthy[others])


def test_leak_at_rest_loses_air_and_only_there(params):
    c = VehicleSetup().coefficients(params)
    pneumatic.Leak("pz3", 3.0).apply(c)
    trace = simulate(params, np.zeros(201), coeffs=c)
    r_gas_t = params.si("air.R") * params.si("air.T")
    mass = [observables.air_mass_kg(y, c, r_gas_t) for y in trace.y]
    assert np.all(np.diff(mass) < 0)
    assert trace.y[-1, S.pz3] < trace.y[0, S.pz3] - 10e3  # Z3 (the relay's supply) empties
    assert np.array_equal(trace.y[:, S.pz1], trace.y[:, S.pz1][:1].repeat(len(trace.y)))


def test_chamber_leak_lowers_that_chamber_not_the_other_circuit(params):
    healthy = run_pedal(APPLY, DURATION)
    leak = _run(params, pneumatic.Leak("pk1", 3.0))
    assert _kpa(leak, S.pk1)[-1] < _kpa(healthy, S.pk1)[-1] - 20.0
    assert _same(leak.y[:, REAR], healthy.y[:, REAR])  # circuit I does not see circuit II's leak


def test_pipe_blockage_slows_that_chamber(params):
    healthy = run_pedal(APPLY, DURATION)
    blocked = _run(params, pneumatic.PipeBlockage(20, 0.05))
    row = round(0.4 / 0.01)  # 0.15 s into the application
    assert _kpa(blocked, S.pk3)[row] < 0.5 * _kpa(healthy, S.pk3)[row]
    assert _same(blocked.y[:, FRONT], healthy.y[:, FRONT])


def test_circuit_rupture_of_the_rear_control_pipe(params):
    healthy = run_pedal(APPLY, DURATION)
    broken = _run(params, pneumatic.CircuitRupture(8, params.si("pipes.bore") * 1e3))
    assert _kpa(broken, S.pk3).max() < 0.3 * _kpa(healthy, S.pk3).max()
    assert _kpa(broken, S.p4).max() < 0.3 * _kpa(healthy, S.p4).max()


def test_reservoir_drained_empties_it(params):
    trace = _run(params, pneumatic.ReservoirDrained("z2", 25.0), profile="0:0")
    assert _kpa(trace, S.pz2)[-1] < 5.0
    assert np.array_equal(trace.y[:, S.pz1], trace.y[:1, S.pz1].repeat(len(trace.y)))


@pytest.mark.parametrize(("position", "rear_max"), [("closed", 0.5), ("open", None)])
def test_relay_stuck(params, position, rear_max):
    healthy = run_pedal(APPLY, DURATION)
    stuck = _run(params, pneumatic.RelayStuck(position), profile="0:0,1:0,1.05:30,2:30")
    if rear_max is not None:  # closed: the rear chambers never fill
        assert _kpa(stuck, REAR).max() < rear_max
    else:  # open: the rear chambers fill to supply with no pedal at all
        assert _kpa(stuck, S.pk3)[round(1.0 / 0.01)] > 0.9 * _kpa(healthy, S.pz3)[0]
    assert _same(stuck.y[:, FRONT], run_pedal("0:0,1:0,1.05:30,2:30", DURATION).y[:, FRONT])


@pytest.mark.parametrize("position", ["released", "applied"])
def test_brake_valve_section_2_stuck(params, position):
    profile = "0:0,1:0,1.05:60,2:60"
    healthy = run_pedal(profile, DURATION)
    stuck = _run(params, pneumatic.ValveSectionStuck(2, position), profile=profile)
    front, rear = _kpa(stuck, FRONT), _kpa(stuck, REAR)
    a1, a3 = params.si("brake_valve.a1"), params.si("brake_valve.a3")
    if position == "released":  # exhaust open: the front never brakes ...
        assert front.max() < 0.5
        # ... and piston 1 stops against piston 2 at y1 = a3: its inlet opens only if a3 > a1
        if a3 > a1:
            assert rear[-1].min() > 0.9 * _kpa(healthy, REAR)[-1].min()
        else:
            assert rear.max() < 0.5
    else:  # inlet open: the front brakes before the pedal moves ...
        assert front[round(0.9 / 0.01)].min() > 0.9 * _kpa(healthy, S.pz2)[0]
        # ... and section 1 laps as usual (only its transient differs: no push-through any more)
        assert np.abs(rear[-1] - _kpa(healthy, REAR)[-1]).max() < 0.5


def test_broken_spring_changes_that_rod_only(params):
    profile = "0:0,0.2:0,0.25:60,1:60,1.05:0,2:0"
    healthy = run_pedal(profile, DURATION)
    broken = _run(params, pneumatic.BrokenSpring(3), profile=profile)
    x3, x4 = S.x3, S.x4
    assert not np.allclose(broken.y[:, x3], healthy.y[:, x3])
    assert _same(broken.y[:, S.pk1], healthy.y[:, S.pk1])
    # without its return spring the rod strokes further under the same pressure
    row = round(0.9 / 0.01)
    assert broken.y[row, x3] > healthy.y[row, x3]
    assert broken.y[row, x4] == pytest.approx(healthy.y[row, x4], abs=1e-4)
