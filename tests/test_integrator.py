"""The frame integrator: determinism, zero-order hold, and agreement with an independent solver."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import pedal_rows
from scipy.integrate import solve_ivp

from emulator.model import coefficients, states
from emulator.model.rhs import rhs
from emulator.model.states import N_STATES, S
from emulator.runner.offline import default_frame_s, simulate
from emulator.solver.integrator import SolverSettings, make_integrator
from emulator.solver.jacobian import Structure, fd_jacobian
from emulator.vehicle.setup import VehicleSetup

FRAME_S = default_frame_s()
PROFILE = "0:0,0.1:0,0.15:100,0.6:100,0.65:30"


def test_same_input_gives_bit_identical_output(params):
    rows = pedal_rows(params, PROFILE, 1.0)
    a = simulate(params, rows)
    b = simulate(params, rows)
    assert np.array_equal(a.y, b.y)
    assert a.y.tobytes() == b.y.tobytes()


def test_state_and_step_size_carry_across_frames(params):
    it = make_integrator(params, frame_s=FRAME_S)
    first = it.advance(0.0)
    later = [it.advance(0.0) for _ in range(20)]
    assert first.accepted >= 1 and later[-1].accepted == 1  # no cold restart: one step per quiet frame
    assert it.frame_index == 21 and it.t == pytest.approx(0.21)


def test_input_is_held_over_each_frame(params):
    """Two frames with input u then 0 equal one frame of u then one of 0, not a ramp."""
    rows = np.array([0.02, 0.0, 0.0])
    trace = simulate(params, rows)
    it = make_integrator(params, frame_s=FRAME_S)
    it.advance(0.02)
    assert np.array_equal(it.y, trace.y[1])
    it.advance(0.0)
    assert np.array_equal(it.y, trace.y[2])


def test_chamber_pressures_agree_with_scipy_radau(params):
    """The same model through scipy's Radau IIA at tighter tolerances, restarted each frame."""
    rows = pedal_rows(params, PROFILE, 0.8)
    ours = simulate(params, rows)
    c = VehicleSetup().coefficients(params)
    y = states.initial_state(coefficients.supply_pressure_abs(params), params.si("air.p_a"))
    structure, settings = Structure(), SolverSettings()
    typical = settings.atol() * settings.typical_over_atol
    work = np.zeros((4, states.N_STATES))

    def f(_t, yy, u):
        out = np.zeros(states.N_STATES)
        rhs(yy, u, c, out)
        return out

    def jac(_t, yy, u):
        j = np.zeros((states.N_STATES, states.N_STATES))
        rhs(yy, u, c, work[3])
        fd_jacobian(
            yy,
            u,
            c,
            work[3],
            structure.group_ptr,
            structure.group_cols,
            structure.col_ptr,
            structure.row_idx,
            typical,
            settings.fd_rel_step,
            j,
            work[0],
            work[1],
            work[2],
        )
        return j

    atol = np.r_[np.full(28, 1e-2), np.full(4, 1e-10), np.full(4, 1e-7), np.full(N_STATES - 36, 1e-6)]
    chambers = [S.pk1, S.pk2, S.pk3, S.pk4]
    worst = 0.0
    for n in range(len(rows) - 1):
        sol = solve_ivp(
            f, (0.0, 0.01), y, method="Radau", jac=jac, args=(float(rows[n]),), rtol=1e-8, atol=atol
        )
        assert sol.success, sol.message
        y = sol.y[:, -1]
        worst = max(worst, float(np.abs(y[chambers] - ours.y[n + 1][chambers]).max()))
    assert worst < 50.0  # Pa; an independent implementation is held to 2 kPa


def test_default_tolerances_track_a_tight_run_through_rod_lift_off(params):
    """Full apply and release: the rods hit and leave their covers, the discontinuities of eq. (30).

    Without resolving those crossings with short steps, an L-stable step over
    the stiff cover once shifted a lift-off by 5 ms: 3.3 kPa at one frame.
    """
    rows = pedal_rows(params, "0:0,0.1:0,0.15:100,1:100,1.1:0,2:0,2.1:60,3:60,3.2:0", 4.0)
    tight = SolverSettings(
        rtol=1e-9,
        atol_pressure_pa=1e-3,
        atol_stroke_m=1e-11,
        atol_velocity_m_s=1e-8,
        h_floor_s=1e-13,
        event_step_s=1e-6,
    )
    ours = simulate(params, rows)
    reference = simulate(params, rows, settings=tight)
    chambers = [S.pk1, S.pk2, S.pk3, S.pk4]
    strokes = [S.x1, S.x2, S.x3, S.x4]
    assert reference.y[:, strokes].max() > 0.02 and reference.y[-1, strokes].max() < 1e-3  # on and off
    assert np.abs(ours.y[:, chambers] - reference.y[:, chambers]).max() < 50.0  # Pa, every frame


def test_many_frames_in_one_call_take_the_same_steps(params):
    """advance_many (offline runs) and frame-by-frame advance (the live tick) are bit-identical."""
    rows = pedal_rows(params, "0:0,0.1:0,0.15:100,1:100,1.05:0", 2.0)
    a, b = make_integrator(params, frame_s=FRAME_S), make_integrator(params, frame_s=FRAME_S)
    states = []
    for yh in rows[:-1]:
        a.advance(float(yh))
        states.append(a.y.copy())
    y_many, _steps = b.advance_many(rows[:-1])
    assert np.array_equal(np.array(states), y_many)
    assert a.controller == b.controller and a.frame_index == b.frame_index == len(rows) - 1


def test_analytic_and_finite_difference_jacobians_give_the_same_pressures(params):
    """The Jacobian only steers the Newton matrices: both give the solution to tolerance."""
    rows = pedal_rows(params, "0:0,0.1:0,0.15:100,1:100,1.1:0,1.5:0,1.6:45,2.5:45,2.6:0", 3.0)
    analytic = simulate(params, rows)
    fd = simulate(params, rows, settings=SolverSettings(jacobian="finite-differences"))
    pressures = slice(0, states.N_PRESSURES)
    assert not np.array_equal(analytic.y, fd.y)  # two different runs ...
    assert np.abs(analytic.y[:, pressures] - fd.y[:, pressures]).max() < 50.0  # ... the same pressures [Pa]


def test_an_unknown_jacobian_is_refused(params):
    with pytest.raises(ValueError, match="jacobian must be one of analytic, finite-differences, got 'exact'"):
        make_integrator(params, frame_s=FRAME_S, settings=SolverSettings(jacobian="exact"))


def test_a_held_application_rests_on_the_relay_lap_without_bleeding_its_supply(params):
    """Held at 45 %, the relay sits on its lap (p4 = p2) with inlet and exhaust shut, so its
    supply chamber p1 and reservoir Z3 keep their air. A Jacobian that saw one side of the lap
    only made the steps chatter across it: p1 lost 28 Pa in the first second of the hold."""
    rows = pedal_rows(params, "0:0,0.1:0,0.2:45,4:45", 4.0)
    trace = simulate(params, rows)
    hold = trace.y[round(1.0 / 0.01) :]  # from 0.8 s after the pedal stopped
    relay_gap = np.abs(hold[:, S.p4] - hold[:, S.p2])
    assert relay_gap.max() < 1.0  # on the lap [Pa]
    for state in (S.p1, S.pz3):
        assert np.ptp(hold[:, state]) < 1.0, state.name  # [Pa], atol is 1 Pa
