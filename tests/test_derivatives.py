"""The analytic Jacobian against central differences of the right-hand side, and its pattern."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import run_pedal

from emulator.faults import pneumatic
from emulator.model import brake_valve, coefficients
from emulator.model.derivatives import jacobian
from emulator.model.rhs import rhs
from emulator.model.states import N_PRESSURES, N_STATES, S
from emulator.solver.integrator import SolverSettings
from emulator.solver.jacobian import pattern
from emulator.vehicle.setup import VehicleSetup

CYCLE = "0:0,0.1:0,0.15:100,0.8:100,0.9:35,1.5:35,1.6:0,2:0,2.05:60,2.6:60,2.7:0"
DURATION = 3.0
#: Central-difference step relative to max(|y|, typical): pressures in Pa, strokes in m, speeds in m/s.
REL_STEP = 1e-6
#: The solver's finite-difference steps (typical magnitudes, relative step), for the relay's secants.
STEPS = (SolverSettings().atol() * SolverSettings().typical_over_atol, SolverSettings().fd_rel_step)
#: The valves' step is wide: the flows are linear in the openings, so a wide step is exact.
TYPICAL = np.r_[
    np.full(N_PRESSURES, 1e5),
    np.full(4, 1e-2),
    np.full(4, 1e-1),  # the seed's states
    np.full(4, 1.0),
    1.0,
    10.0,
    1.0,  # wheels [rad/s], v, x, a_f
    np.full(12, 1e3),  # valves
    1.0,
    0.1,
    1.0,
    10.0,
    10.0,
    1.0,  # the plane: v_y [m/s], r [rad/s], psi [rad], X, Y [m], a_yf [m/s^2]
    100.0,  # the engine's torque [N m]
    np.ones(4),  # held over a frame: the gear, the clutch, the shift's time, the engine's speed
    10.0,  # the signed travel [m]
    1e5,  # the supply line's pressure [Pa] (held over a frame)
    np.ones(4),  # held: the governor, the circuits
]

FAULTS = {
    "healthy": None,
    "leak_pk1": pneumatic.Leak("pk1", 1.0),
    "leak_p12": pneumatic.Leak("p12", 1.0),
    "relay_closed": pneumatic.RelayStuck("closed"),
    "relay_open": pneumatic.RelayStuck("open"),
    "section1_applied": pneumatic.ValveSectionStuck(1, "applied"),
    "section2_lap": pneumatic.ValveSectionStuck(2, "lap"),
    "section2_released": pneumatic.ValveSectionStuck(2, "released"),
    "broken_spring_3": pneumatic.BrokenSpring(3),
}


def _f(y, yh, c):
    out = np.zeros(N_STATES)
    rhs(y, yh, c, out)
    return out


def _samples(params, drained: tuple[str, ...] = ()):
    """States along a cycle of full and partial applications, every 3rd frame, with their yh."""
    trace = run_pedal(CYCLE, DURATION, drained=drained)
    return [(trace.y[k], float(trace.yh_m[k])) for k in range(0, len(trace.y), 3)]


def _compare(y, yh, c, columns=range(N_STATES)) -> tuple[int, int]:
    """(entries checked, entries skipped on a kink); asserts each checked entry of ``columns``."""
    ja = np.zeros((N_STATES, N_STATES))
    jacobian(y, yh, c, *STEPS, ja)
    checked = skipped = 0
    for j in columns:
        h = REL_STEP * max(abs(y[j]), TYPICAL[j])
        yp, ym = y.copy(), y.copy()
        yp[j] += h
        ym[j] -= h
        f0, fp, fm = _f(y, yh, c), _f(yp, yh, c), _f(ym, yh, c)
        forward, backward = (fp - f0) / h, (f0 - fm) / h
        central = (fp - fm) / (2 * h)
        scale = np.abs(forward) + np.abs(backward) + 1e-9 * np.abs(ja[:, j]).max() + 1e-30
        smooth = np.abs(forward - backward) <= 1e-3 * scale  # the stencil crosses no kink
        skipped += int((~smooth).sum())
        rows = np.flatnonzero(smooth)
        checked += len(rows)
        bound = 1e-4 * np.abs(central[rows]) + 1e-6 * np.abs(central).max() + 1e-12
        bad = rows[np.abs(ja[rows, j] - central[rows]) > bound]
        assert not len(bad), [(S(i).name, S(j).name, ja[i, j], central[i]) for i in bad]
    return checked, skipped


def test_it_writes_every_pattern_entry_and_nothing_else(params):
    c = VehicleSetup().coefficients(params)
    p = pattern()
    for y, yh in _samples(params)[::10]:
        jac = np.full((N_STATES, N_STATES), np.nan)
        jacobian(y, yh, c, *STEPS, jac)
        assert np.isfinite(jac[p]).all()
        assert np.isnan(jac[~p]).all()


@pytest.mark.parametrize(
    ("relay_exhaust", "drained"),
    # with Z1 or Z2 empty, section 1 pushes section 2 through (37), (38)
    [("proportional", ()), ("switching", ()), ("proportional", ("Z1",)), ("proportional", ("Z2",))],
)
def test_it_matches_central_differences_along_a_cycle(params, relay_exhaust, drained):
    p = params.with_overrides({"relay_valve.exhaust": relay_exhaust})
    c = VehicleSetup().coefficients(p)
    checked = skipped = 0
    for y, yh in _samples(p, drained):
        n, s = _compare(y, yh, c)
        checked, skipped = checked + n, skipped + s
    assert skipped <= 0.01 * checked  # kinks are rare; most entries are compared


@pytest.mark.parametrize("fault", list(FAULTS))
def test_it_matches_central_differences_with_each_fault_slot(params, fault):
    c = VehicleSetup().coefficients(params)
    if FAULTS[fault] is not None:
        FAULTS[fault].apply(c)
    rng = np.random.default_rng(7)
    checked = skipped = 0
    for y, yh in _samples(params)[::4]:
        y = y.copy()
        y[:N_PRESSURES] *= 1 + 0.02 * rng.standard_normal(N_PRESSURES)  # off the lap and equal pressures
        n, s = _compare(y, yh, c)
        checked, skipped = checked + n, skipped + s
    assert checked > 0 and skipped <= 0.02 * checked


def test_rods_on_their_covers_have_the_covers_stiffness_and_damping(params):
    c = VehicleSetup().coefficients(params)
    y, yh = _samples(params)[20]
    y = y.copy()
    y[S.x1] = -1e-4  # below 0: on the back cover
    y[S.x3] = params.si("brake_chambers.s") + 1e-4  # beyond the stroke: on the front cover
    y[S.x2] = params.si("brake_chambers.s") / 2  # free
    n, _ = _compare(y, yh, c)
    assert n > 0
    ja = np.zeros((N_STATES, N_STATES))
    jacobian(y, yh, c, *STEPS, ja)
    m, stiff, damp, spring = (params.si(f"brake_chambers.{k}") for k in ("m", "c_p", "b_p", "c"))
    assert ja[S.v1, S.v1] == pytest.approx(-damp / m)
    assert ja[S.v3, S.x3] == pytest.approx(-(spring + stiff) / m)
    assert ja[S.v2, S.v2] == 0.0 and ja[S.v2, S.x2] == pytest.approx(-spring / m)


def test_valve_gradients_match_central_differences_on_every_branch(params):
    """Random plunger travels and valve pressures: each section free, engaged and lapped, and
    push-through with one inlet or both, (35)-(40); on each, the gradients equal the slopes."""
    c = VehicleSetup().coefficients(params)
    pa, ps = params.si("air.p_a"), coefficients.supply_pressure_abs(params)
    rng = np.random.default_rng(5)
    both_inlets = 0  # (38): only there does y1 depend on p21
    for _ in range(3000):
        yh = rng.uniform(0.0, params.si("input.yh_full"))
        p11, p21 = rng.uniform(pa, ps, 2)
        p12, p13 = rng.uniform(pa, p11, 2)
        p22 = rng.uniform(pa, p21)
        p = np.array([p11, p12, p13, p21, p22])
        y1, y2, g1, g2 = brake_valve.displacement_gradients(yh, *p, c)
        assert (y1, y2) == brake_valve.displacements(yh, *p, c)
        for k in range(5):
            h = 1e-3 * p[k]
            up, dn = p.copy(), p.copy()
            up[k] += h
            dn[k] -= h
            f0, fp, fm = (np.array(brake_valve.displacements(yh, *q, c)) for q in (p, up, dn))
            forward, backward = (fp - f0) / h, (f0 - fm) / h
            for which, grad in ((0, g1), (1, g2)):
                if abs(forward[which] - backward[which]) <= 1e-9 * (abs(forward[which]) + 1e-12):
                    assert grad[k] == pytest.approx((fp[which] - fm[which]) / (2 * h), rel=1e-6, abs=1e-18)
        both_inlets += g1[3] != 0.0
    assert both_inlets > 0
