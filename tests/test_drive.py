"""The drive (docs/model.md, The drive): engine, clutch, gearbox and open differential, each check
against a number the test computes from the run's own figures and the vehicle set."""

from __future__ import annotations

import math
import subprocess
import sys

import numpy as np
import pytest
from helpers import REPO

from emulator.model import parameters
from emulator.model.coefficients import KV, vehicle_slot
from emulator.model.drive import CLOSED, SLIPPING
from emulator.model.observables import drive_torque, engine_speed
from emulator.model.states import DRIVE, S
from emulator.model.units import RPM_PER_RAD_S
from emulator.model.wheels import TRUTH_FZ, TRUTH_MU, resistance, truth_rows
from emulator.runner.offline import simulate
from emulator.vehicle import parameters as vparams
from emulator.vehicle.parameters import ParameterError
from emulator.vehicle.setup import VehicleSetup

BRAKE = parameters.load()
FRAME_S = 0.01


def _drive(vehicle: str, left: str, right: str, duration_s: float, accel_pct: float):
    """A drive-off from standing with the accelerator held at ``accel_pct`` [%] for ``duration_s``."""
    setup = VehicleSetup(vparams.load_vehicle(vehicle), vparams.road(left, right), v0_kmh=0.0)
    n = round(duration_s / FRAME_S)
    return simulate(
        BRAKE,
        np.zeros(n + 1),
        coeffs=setup.coefficients(BRAKE),
        accel_rows=lambda a, b: np.full(b - a, accel_pct),
    ), setup.vehicle


@pytest.fixture(scope="module")
def full_dry():
    return _drive("truck-4x2-loaded", "dry", "dry", 40.0, 100.0)


def test_with_the_engine_off_the_drive_states_stay_zero_and_no_torque_reaches_a_wheel():
    """Rule 3's premise (its figures: tests/test_planar.py's Rule 2 CSVs, which run engine off):
    a braking run without an accelerator leaves every drive state at 0."""
    setup = VehicleSetup(vparams.load_vehicle("truck-4x2-loaded"), vparams.road("dry"), v0_kmh=40.0)
    yh = np.full(201, BRAKE.si("input.yh_full"))
    trace = simulate(BRAKE, yh, coeffs=setup.coefficients(BRAKE), v0_mps=setup.v0_mps)
    assert np.all(trace.y[:, list(DRIVE)] == 0.0)
    assert np.all(drive_torque(trace.y, trace.coefficients) == 0.0)


def test_it_starts_in_the_first_gear_with_the_clutch_slipping_at_the_launch_speed():
    """(D3): the pedal at 50 % holds the engine at 800 + 4 * 50 = 1000 rpm while the clutch slips."""
    trace, vehicle = _drive("truck-4x2-loaded", "dry", "dry", 1.0, 50.0)
    n0, n_full = vehicle.si("engine.n_launch_0"), vehicle.si("engine.n_launch_full")
    launch = n0 + (n_full - n0) * 0.5
    slipping = trace.y[:, S.clutch] == SLIPPING
    assert slipping[1:10].all()
    assert np.all(trace.y[1:, S.gear] == vehicle.si("driveline.first_gear"))
    ne = engine_speed(trace.y[slipping], trace.coefficients)
    assert ne == pytest.approx(launch, rel=1e-12)
    assert round(launch * RPM_PER_RAD_S) == 1000


def test_full_throttle_accelerates_through_the_gears_as_torque_ratios_and_mass_say(full_dry):
    """DRIVE.md section 7: with the clutch closed and no shift, dv/dt = (eta i T_e / r - F_res) /
    (m + sum J / r^2 + (i)^2 I_e / r^2), i = i_g i_a, within 2 % in every gear that it drives in
    for a whole second; and each shift up comes as the engine passes n_up."""
    trace, vehicle = full_dry
    y, c = trace.y, trace.coefficients
    r = vehicle.si("wheels.r")
    m = vehicle.si("vehicle.m")
    wheels_j = 2 * vehicle.si("wheels.J_front") + 2 * vehicle.si("wheels.J_rear")
    i_axle, eta, i_e = vehicle.si("driveline.i_axle"), vehicle.si("driveline.eta"), vehicle.si("engine.I_e")
    dvdt = np.gradient(y[:, S.vx], FRAME_S)
    engaged = (y[:, S.clutch] == CLOSED) & (y[:, S.shift] == 0.0)
    checked = 0
    for gear in range(3, 13):
        rows = np.flatnonzero(engaged & (y[:, S.gear] == gear))
        rows = rows[(rows > rows.min() + 50) & (rows < rows.max() - 5)] if len(rows) > 100 else []
        if len(rows) == 0:
            continue
        i = vehicle.si(f"driveline.i_{gear}") * i_axle
        for k in rows[:: max(1, len(rows) // 5)]:
            force = eta * i * y[k, S.te] / r - resistance(y[k, S.vx], c)
            expected = force / (m + wheels_j / r**2 + i * i * i_e / r**2)
            assert dvdt[k] == pytest.approx(expected, rel=0.02), (gear, k)
            checked += 1
    assert checked >= 15
    n_up = vehicle.si("driveline.n_up")
    ups = np.flatnonzero(np.diff(y[:, S.gear]) == 1) + 1
    assert len(ups) >= 8
    t_shift = vehicle.si("driveline.t_shift")
    for k in ups:  # shifted at the start of the frame that row k ends
        n_before, n_at = engine_speed(y[k - 2 : k], c)
        assert n_before <= n_up < n_at, (k, n_before * RPM_PER_RAD_S, n_at * RPM_PER_RAD_S)
        assert y[k, S.shift] == pytest.approx(t_shift)
    # the frames of a shift pass no torque: 0.4 s of them
    first = ups[0]
    passes = drive_torque(y[first : first + 60], c) != 0.0
    assert not passes[: round(vehicle.si("driveline.t_shift") / FRAME_S)].any()
    assert passes[round(vehicle.si("driveline.t_shift") / FRAME_S) + 1 :].any()


def test_on_split_mu_the_ice_wheel_spins_and_the_open_differential_gives_twice_its_force():
    """DRIVE.md section 7: the left rear on ice, full accelerator, loaded: it spins (drive slip above
    0.5 within 1 s), no gear change happens, and the acceleration is twice the ice wheel's force less
    the resistances over the mass, within 10 % (about 0.18 m/s^2: under 10 km/h in 10 s)."""
    trace, vehicle = _drive("truck-4x2-loaded", "ice", "dry", 10.0, 100.0)
    y, c = trace.y, trace.coefficients
    r = vehicle.si("wheels.r")
    slip = (y[:, S.w3] * r - y[:, S.vx]) / np.maximum(np.abs(y[:, S.vx]), vehicle.si("wheels.v_eps"))
    assert np.any(slip[: round(1.0 / FRAME_S)] > 0.5)
    assert np.all(y[1:, S.gear] == vehicle.si("driveline.first_gear"))
    truth = truth_rows(np.ascontiguousarray(y), c, trace.steer_rad)
    ice_force = -truth[:, TRUTH_MU + 2] * truth[:, TRUTH_FZ + 2]  # mu's sign is the braking one
    m = vehicle.si("vehicle.m")
    window = slice(round(3.0 / FRAME_S), round(10.0 / FRAME_S))
    res = np.array([resistance(v, c) for v in y[window, S.vx]])
    expected = np.mean((2 * ice_force[window] - res) / m)
    got = (y[window.stop, S.vx] - y[window.start, S.vx]) / ((window.stop - window.start) * FRAME_S)
    assert got == pytest.approx(expected, rel=0.10)
    assert y[-1, S.vx] * 3.6 < 10.0


def test_at_pedal_zero_and_standing_the_clutch_opens_and_the_truck_does_not_creep():
    trace, _ = _drive("truck-4x2-loaded", "dry", "dry", 2.0, 0.0)
    assert np.all(trace.y[1:, S.clutch] == 0.0)
    assert np.all(trace.y[:, S.vx] == 0.0) and np.all(trace.y[:, S.te] == 0.0)


def test_a_driveline_whose_speeds_do_not_rise_is_refused_by_name(tmp_path):
    text = (REPO / "emulator" / "vehicle" / "sets" / "truck-4x2-loaded.toml").read_text()
    bad = tmp_path / "bad.toml"
    bad.write_text(text.replace("n_up = { value = 1500.0", "n_up = { value = 900.0"))
    with pytest.raises(ParameterError, match=r"driveline\.n_down must be less than driveline\.n_up"):
        vparams.load_vehicle(str(bad))


@pytest.mark.parametrize(("accel", "says"), [("0:120", "--accel"), ("0:-5", "--accel")])
def test_an_accelerator_outside_0_to_100_is_refused_by_name(accel, says):
    proc = subprocess.run(
        [sys.executable, "-m", "emulator", "simulate", "--accel", accel, "--duration", "1"],
        capture_output=True,
        text=True,
        cwd=REPO,
    )
    assert proc.returncode != 0 and says in proc.stderr, proc.stderr


def test_simulate_prints_the_gear_changes_and_the_0_to_50_time(tmp_path):
    csv = tmp_path / "drive.csv"
    proc = subprocess.run(
        [sys.executable, "-m", "emulator", "simulate", "--vehicle", "truck-4x2-loaded", "--accel", "0:100",
         "--duration", "20", "--csv", str(csv)],
        capture_output=True,
        text=True,
        cwd=REPO,
    )  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    lines = proc.stdout.splitlines()
    changes = [line for line in lines if line.startswith("gear ")]
    timed = next(line for line in lines if line.startswith("0-50 km/h in "))
    head = csv.read_text().splitlines()[0].split(",")
    rows = np.loadtxt(csv, delimiter=",", skiprows=1)
    gear, v = rows[:, head.index("gear")], rows[:, head.index("v_kmh")]
    assert len(changes) == np.count_nonzero(np.diff(gear[gear > 0]))
    t50 = rows[np.argmax(v >= 50.0), 0]
    assert float(timed.split()[3]) == pytest.approx(t50, abs=0.011)
    for column in ("accel_pct", "te_nm", "ne_rpm", "td_rl_nm", "td_rr_nm"):
        assert column in head
    assert np.all(rows[:, head.index("accel_pct")] == 100.0)
    assert math.isclose(rows[:, head.index("ne_rpm")].max(), 1500.0, rel_tol=0.05)


@pytest.mark.parametrize("braked", [False, True])
def test_the_analytic_jacobian_matches_central_differences_while_the_engine_drives(full_dry, braked):
    """(D4), (D5) differentiated: a state of the full-throttle run in a middle gear, the clutch closed
    (the engine's inertia coupling the rear wheels), with the rear brakes applied or not (each rear
    wheel's row then has the other's brake in it)."""
    from test_derivatives import _compare

    trace, _ = full_dry
    y, c = trace.y, trace.coefficients.copy()
    rows = np.flatnonzero((y[:, S.clutch] == CLOSED) & (y[:, S.shift] == 0.0) & (y[:, S.gear] == 6))
    state = y[rows[len(rows) // 2]].copy()
    c[vehicle_slot(KV.T_CMD)] = 0.9 * state[S.te]  # the torque falling towards its command
    if braked:
        state[[S.pk3, S.pk4]] = BRAKE.si("air.p_a") + np.array([250e3, 180e3])  # [Pa]
    checked, skipped = _compare(state, 0.0, c)
    assert checked > 0 and skipped <= 0.02 * checked
