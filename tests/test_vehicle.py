"""The vehicle around the brake (docs/model.md, Modulator and Vehicle): its checks, with the
expected numbers computed here from their formulas and sources.

Regulatory limits: ECE R13 Annex 4 (type-0, N3: s <= 0.15 v + v^2/130, MFDD >= 5.0 m/s^2),
FMVSS 121 S5.3.1 (a loaded single-unit truck stops from 60 mph within 310 ft).
"""

from __future__ import annotations

import numpy as np
import pytest
from conftest import pedal_rows, run_pedal
from test_derivatives import STEPS, _compare

from emulator.faults import pneumatic
from emulator.model import coefficients, parameters
from emulator.model.coefficients import KV, K, vehicle_slot
from emulator.model.derivatives import jacobian
from emulator.model.states import BACKUP, CHAMBERS, EXHAUST, INLET, WHEELS, S
from emulator.model.wheels import held_at_rest
from emulator.pipeline.integrate import set_valve_inputs
from emulator.runner.offline import AT_REST, CHUNK_FRAMES, simulate
from emulator.solver.integrator import SolverSettings, valve_input_row
from emulator.testers.abs import DUMP, HOLD, ReferenceAbs, controller
from emulator.testers.driver import driver_for
from emulator.vehicle import parameters as vp
from emulator.vehicle import stops
from emulator.vehicle.setup import VehicleSetup

KMH = 1 / 3.6
MPH = 0.44704  # m/s, exact
FOOT = 0.3048  # m, exact
BIT_B, BIT_I, BIT_E = 1, 2, 4  # the command bits of docs/model.md, Modulator
PA = 101325.0
BRAKE = parameters.load()
FULL = BRAKE.si("input.yh_full")


def _run(
    setup: VehicleSetup,
    pedal: str,
    duration: float,
    *,
    abs_: bool = False,
    valves=None,
    until_stop=True,
    driver: str | None = None,
):
    """A run of ``duration`` s with a pedal profile; valves: a function (frame) -> (bits, setpoints);
    driver: a path the driver of the testers steers along (with abs_, the ABS closed in compiled code)."""
    yh = pedal_rows(BRAKE, pedal, duration)
    kw: dict = {"coeffs": setup.coefficients(BRAKE), "v0_mps": setup.v0_mps}
    if driver is not None:
        kw["driver"] = driver_for(driver, setup.vehicle, 1000.0)
        if abs_:
            kw["reference_abs"] = ReferenceAbs(0.01)
    elif abs_:
        kw["controller"] = controller(ReferenceAbs(0.01))
    if valves is not None:
        kw["valve_rows"] = lambda a, b: np.array([valve_input_row(*valves(n)) for n in range(a, b)])
    if until_stop and setup.v0_kmh > 0:
        kw["until"] = AT_REST
    return simulate(BRAKE, yh, **kw)


def _stop(trace) -> stops.Stop:
    return stops.measure(trace.t, trace.y, trace.yh_m, trace.valve_inputs)


def _gauge_kpa(trace, state) -> np.ndarray:
    return (trace.y[:, state] - PA) / 1e3


APPLY = "0:0,0.1:0,0.1:100"  # full pedal from 0.1 s, held


# -- Rule 1 ---------------------------------------------------------------------------------------


def test_rule_1_standing_and_de_energised_is_the_seed_model_bit_for_bit():
    """The seed's 36 states and the step counts equal those of the model before the vehicle was
    added (tests/data/seed_model_runs.npz, written by the commit before it), bit for bit: the new
    states add exact zeros to the error norm."""
    runs = np.load("tests/data/seed_model_runs.npz")
    for name in ("full", "hold45", "ramps"):
        trace = run_pedal(str(runs[f"{name}_pedal"]), float(runs[f"{name}_duration"]))
        assert np.array_equal(trace.y[:, :36], runs[f"{name}_y"]), name
        assert np.array_equal(trace.accepted, runs[f"{name}_accepted"]), name
        assert np.all(trace.y[:, S.vx] == 0.0) and np.all(trace.y[:, list(WHEELS)] == 0.0)


# -- the plant's checks ---------------------------------------------------------------------------


def test_coasting_decelerates_by_the_rolling_and_aerodynamic_resistance():
    setup = VehicleSetup(v0_kmh=80.0)
    trace = _run(setup, "0:0", 2.0, until_stop=False)
    v = trace.y[:, S.vx]
    veh = setup.vehicle.si
    m, g, r = veh("vehicle.m"), veh("vehicle.g"), veh("wheels.r")
    inertia = 2 * veh("wheels.J_front") + 2 * veh("wheels.J_rear")
    v_mid = 0.5 * (v[0] + v[-1])
    # the wheels slow with the vehicle: their inertia adds J / r^2 to the mass
    expected = (veh("vehicle.f_r") * m * g + 0.5 * veh("vehicle.rho") * veh("vehicle.c_dA") * v_mid**2) / (
        m + inertia / r**2
    )
    measured = (v[0] - v[-1]) / (trace.t[-1] - trace.t[0])
    assert measured == pytest.approx(expected, rel=0.01)


def test_ece_r13_type_0_n3_loaded_dry_from_80_kmh():
    trace = _run(VehicleSetup(v0_kmh=80.0), APPLY, 15.0)
    stop = _stop(trace)
    v = 80.0
    assert stop.distance_m <= 0.15 * v + v**2 / 130  # 61.2 m
    assert stop.mfdd_mps2 >= 5.0
    moving = trace.y[:, S.vx] > 1.0 * KMH
    assert stops.slips(trace.y, trace.coefficients)[moving].max() < stops.LOCK_SLIP


def test_fmvss_121_loaded_single_unit_truck_from_60_mph():
    trace = _run(VehicleSetup(v0_kmh=60 * MPH / KMH), APPLY, 20.0)
    assert _stop(trace).distance_m <= 310 * FOOT  # 94.5 m


@pytest.fixture(scope="module")
def wet_unloaded():
    setup = VehicleSetup(vp.load_vehicle("truck-4x2-unloaded"), vp.road("wet"), v0_kmh=80.0)
    return _run(setup, APPLY, 20.0), _run(setup, APPLY, 20.0, abs_=True)


def test_wet_unloaded_without_abs_the_rear_wheels_lock_within_a_second(wet_unloaded):
    locked, _ = wet_unloaded
    lam = stops.slips(locked.y, locked.coefficients)
    start = _stop(locked).braking_from_s
    for j in (2, 3):  # rl, rr
        first = locked.t[np.flatnonzero(lam[:, j] > stops.LOCK_SLIP)[0]]
        assert first - start <= 1.0


def test_wet_unloaded_with_the_reference_abs_no_wheel_locks_and_it_stops_no_longer(wet_unloaded):
    locked, with_abs = wet_unloaded
    assert max(stops.locked_spans(with_abs.t, with_abs.y, with_abs.coefficients, 15.0)) <= 0.1
    assert (with_abs.valve_inputs[:, :4] == DUMP).any(), "the ABS cycled"
    assert _stop(with_abs).distance_m <= _stop(locked).distance_m


@pytest.mark.parametrize(("surface", "v0_kmh"), [("wet", 80.0), ("split", 60.0)])
def test_the_abs_closed_in_compiled_code_runs_the_same_stop_bit_for_bit(surface, v0_kmh):
    """`simulate --abs reference` closes the loop in compiled code (emulator.runner.abs_loop): every
    state, every frame's inputs and step counts equal the Python loop's, with the same controller as an
    in-process client; split-mu runs the wheels' commands apart, and across the runner's chunks."""
    road = vp.road("dry", "ice") if surface == "split" else vp.road(surface)
    setup = VehicleSetup(vp.load_vehicle("truck-4x2-unloaded"), road, v0_kmh=v0_kmh)
    python = _run(setup, APPLY, 20.0, abs_=True)
    yh = pedal_rows(BRAKE, APPLY, 20.0)
    compiled = simulate(
        BRAKE,
        yh,
        coeffs=setup.coefficients(BRAKE),
        v0_mps=setup.v0_mps,
        reference_abs=ReferenceAbs(0.01),
        until=AT_REST,
    )
    assert len(python.t) > 2 * CHUNK_FRAMES and (python.valve_inputs[:, :4] == DUMP).any()
    assert len({tuple(row[:4]) for row in python.valve_inputs}) > 4  # wheels commanded apart
    np.testing.assert_array_equal(compiled.y, python.y)
    np.testing.assert_array_equal(compiled.valve_inputs, python.valve_inputs)
    np.testing.assert_array_equal(compiled.accepted, python.accepted)
    np.testing.assert_array_equal(compiled.rejected, python.rejected)


@pytest.mark.parametrize("path", ["plain", "controller", "reference_abs"])
def test_a_run_until_at_rest_computes_no_frame_past_the_stop(path):
    """With until=AT_REST every path (the model alone, an in-process controller, the ABS in compiled
    code) ends at the frame where the vehicle stops, not at the end of the runner's chunk of
    CHUNK_FRAMES: the model is advanced, and the controller asked, for no frame after it."""
    from emulator.runner import offline
    from emulator.runner.abs_loop import ClosedLoop
    from emulator.solver.integrator import Integrator

    setup = VehicleSetup(vp.load_vehicle("truck-4x2-unloaded"), vp.road("dry"), v0_kmh=30.0)
    yh = pedal_rows(BRAKE, APPLY, 20.0)
    run_frames: list[int] = []  # frames each call into compiled code ran
    asked = [0]  # the controller's calls
    base = controller(ReferenceAbs(0.01))

    def counted(y, c):
        asked[0] += 1
        return base(y, c)

    def counting(method):
        def wrapper(*args, **kwargs):
            out = method(*args, **kwargs)
            run_frames.append(len(out[0]))
            return out

        return wrapper

    kw: dict = {"reference_abs": ReferenceAbs(0.01)} if path == "reference_abs" else {}
    if path == "controller":
        kw["controller"] = counted
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(Integrator, "advance_many", counting(Integrator.advance_many))
        mp.setattr(ClosedLoop, "run", counting(ClosedLoop.run))
        coeffs = setup.coefficients(BRAKE)
        chunks = list(
            offline.stream(
                BRAKE,
                lambda a, b: yh[a:b],
                len(yh) - 1,
                until=AT_REST,
                coeffs=coeffs,
                v0_mps=setup.v0_mps,
                **kw,
            )
        )
    rows = sum(len(k.y) for k in chunks[:-1])  # a row per frame run; the last chunk is the end state
    assert chunks[-1].y[0, S.vx] <= 0.0 < chunks[-2].y[-1, S.vx]
    assert chunks[-1].first_row == rows and rows % CHUNK_FRAMES != 0  # the stop falls inside a chunk
    if path == "controller":
        assert not run_frames and asked[0] == rows + 1  # its answer to the first state, then to each frame
    else:
        assert sum(run_frames) == rows


def test_the_compiled_abs_takes_no_other_valve_source():
    with pytest.raises(ValueError, match="reference_abs commands the valves itself"):
        ctl = controller(ReferenceAbs(0.01))
        simulate(BRAKE, np.zeros(3), reference_abs=ReferenceAbs(0.01), controller=ctl)


@pytest.mark.parametrize("v0_kmh", [77.5, 78.25, 79.0])
def test_the_abs_stop_scales_with_the_speed_squared_from_any_start(v0_kmh):
    """Wet, unloaded, with the ABS, from speeds a little apart: each stop is about (v0/80)^2 of the one
    from 80 km/h, and shorter than the locked one. From 78.25 km/h the ABS's speed estimate once ran away
    above the vehicle (a slope learned from a recovery that fell short of the vehicle's speed), held
    every brake for the rest of the stop and took 60.3 m, longer than locked."""
    wet = vp.road("wet")
    unloaded = vp.load_vehicle("truck-4x2-unloaded")
    ref = _stop(_run(VehicleSetup(unloaded, wet, v0_kmh=80.0), APPLY, 20.0, abs_=True)).distance_m
    setup = VehicleSetup(unloaded, wet, v0_kmh=v0_kmh)
    stop = _stop(_run(setup, APPLY, 20.0, abs_=True)).distance_m
    locked = _stop(_run(setup, APPLY, 20.0)).distance_m
    assert stop < locked
    assert stop == pytest.approx(ref * (v0_kmh / 80.0) ** 2, rel=0.05)


def test_on_ice_with_abs_the_stop_takes_v0_over_the_peak_friction():
    setup = VehicleSetup(road=vp.road("ice"), v0_kmh=40.0)
    trace = _run(setup, APPLY, 60.0, abs_=True)
    stop = _stop(trace)
    ice, veh = setup.road.left, setup.vehicle.si
    lam = np.linspace(0.0, 1.0, 100001)
    mu_peak = (ice.c1 * (1 - np.exp(-ice.c2 * lam)) - ice.c3 * lam).max() * veh("tyre.k_mu")
    expected = setup.v0_mps / (mu_peak * veh("vehicle.g"))
    assert stop.stopped_at_s - stop.braking_from_s == pytest.approx(expected, rel=0.2)
    assert max(stops.locked_spans(trace.t, trace.y, trace.coefficients, 15.0)) <= 0.1


def _standing(pedal: str, duration: float, valves) -> object:
    return _run(VehicleSetup(), pedal, duration, valves=valves, until_stop=False)


def test_hold_keeps_the_chamber_pressure_while_the_pedal_rises():
    hold_from = 100  # frame

    def valves(n):
        return (HOLD if n >= hold_from else 0, 0, 0, 0), (None,) * 4

    trace = _standing("0:50,1:50,1.5:100", 2.5, valves)
    fl, fr = _gauge_kpa(trace, S.pk1), _gauge_kpa(trace, S.pk2)
    settle = 5  # frames: B closes with its lag (8 ms), the chamber takes what passed meanwhile
    assert fl[hold_from] > 200.0
    assert np.ptp(fl[hold_from + settle :]) < 1.0  # kPa
    assert fr[-1] - fr[hold_from] > 100.0  # the pedal did rise: the other front chamber followed


def test_dump_empties_a_600_kpa_chamber_below_50_kpa_within_a_quarter_second():
    dump_from = 100
    trace = _standing(
        "0:0",
        1.5,
        lambda n: (
            ((DUMP, 0, 0, 0), (None,) * 4) if n >= dump_from else ((0, 0, 0, 0), (600.0, None, None, None))
        ),
    )
    p = _gauge_kpa(trace, S.pk1)
    assert p[dump_from] == pytest.approx(600.0, abs=15.0)
    below = np.flatnonzero(p[dump_from:] < 50.0)[0]
    assert below * 0.01 <= 0.25


def test_electronic_apply_without_pedal_reaches_80_percent_of_the_reservoir_in_0_4_s():
    trace = _standing("0:0", 1.0, lambda n: ((BIT_B | BIT_I,) * 4, (None,) * 4))
    at = 40  # frames: 0.4 s
    for j, k in enumerate(CHAMBERS):
        reservoir = S.pz2 if j < 2 else S.pz3
        assert _gauge_kpa(trace, k)[at] >= 0.8 * _gauge_kpa(trace, reservoir)[at], k.name


def test_a_pressure_demand_step_of_300_kpa_settles_within_15_kpa_in_0_3_s():
    step = 10
    trace = _standing("0:0", 1.5, lambda n: ((0,) * 4, (300.0 if n >= step else None,) * 4))
    for k in CHAMBERS:
        p = _gauge_kpa(trace, k)[step + 30 :]
        assert np.abs(p - 300.0).max() <= 15.0, k.name


def test_the_inlet_takes_from_its_reservoir_what_the_chambers_gain():
    """Air mass is conserved (isothermal: m = p V / R T): during an electronic apply the front
    circuit (Z2, pipe 6, p21, S1, S2; B closed, E closed) holds its mass. With the solenoids'
    lag, air would also leave through B while it closes, back to the brake valve's open exhaust:
    the check runs with tau_v = 0."""
    coeffs = VehicleSetup().coefficients(BRAKE)
    coeffs[vehicle_slot(KV.TAU_V)] = 0.0
    yh = pedal_rows(BRAKE, "0:0", 0.6)

    def rows(a, b):
        return np.array([valve_input_row((BIT_B | BIT_I, BIT_B | BIT_I, 0, 0), (None,) * 4)] * (b - a))

    trace = simulate(BRAKE, yh, coeffs=coeffs, valve_rows=rows)
    c = trace.coefficients
    fixed = {S.pz2: c[K.VZ2], S.pl21: c[K.VL6], S.pl22: c[K.VL6], S.pl23: c[K.VL6], S.p21: c[K.V21]}
    y = trace.y

    def mass_times_rt(row):
        total = sum(y[row, s] * v for s, v in fixed.items())
        for j, k in enumerate(CHAMBERS[:2]):
            fe = c[coefficients.chamber_slot(j, coefficients.KC.FE)]
            total += y[row, k] * (c[coefficients.chamber_slot(j, coefficients.KC.V0)] + fe * y[row, S.x1 + j])
        return total

    moved = (y[0, S.pz2] - y[-1, S.pz2]) * c[K.VZ2]
    assert moved > 0
    assert abs(mass_times_rt(-1) - mass_times_rt(0)) <= 1e-3 * moved


def test_the_work_of_the_brakes_balances_the_kinetic_energy():
    """Kinetic energy lost (vehicle and wheels) = brake work + the resistances' work + the tyres'
    slip work, within 1 % (computed here from the trace, by the trapezoid rule)."""
    setup = VehicleSetup(v0_kmh=80.0)
    trace = _run(setup, APPLY, 15.0)
    y, t = trace.y, trace.t
    veh = setup.vehicle.si
    m, g, r = veh("vehicle.m"), veh("vehicle.g"), veh("wheels.r")
    j_w = np.array([veh("wheels.J_front")] * 2 + [veh("wheels.J_rear")] * 2)
    k_t = np.array([veh("brakes.k_T_front")] * 2 + [veh("brakes.k_T_rear")] * 2)
    v, w, a_f = y[:, S.vx], y[:, list(WHEELS)], y[:, S.af]
    p = y[:, list(CHAMBERS)] - PA
    tb = k_t * np.maximum(0.0, p - veh("brakes.p_thr"))
    eps = veh("wheels.eps_omega")
    brake_power = (tb * w / np.sqrt(w**2 + eps**2) * w).sum(axis=1)
    lam = (v[:, None] - w * r) / np.maximum(v, veh("wheels.v_eps"))[:, None]
    dry = setup.road.left
    mu = (
        veh("tyre.k_mu")
        * (dry.c1 * (1 - np.exp(-dry.c2 * np.abs(lam))) - dry.c3 * np.abs(lam))
        * np.sign(lam)
    )
    length, lf, h = veh("vehicle.L"), veh("vehicle.l_f"), veh("vehicle.h")
    fz_front = 0.5 * (m * g * (length - lf) / length + m * a_f * h / length)
    fz_rear = 0.5 * (m * g * lf / length - m * a_f * h / length)
    fx = mu * np.column_stack([fz_front, fz_front, fz_rear, fz_rear])
    slip_power = (fx * (v[:, None] - w * r)).sum(axis=1)
    resist_power = (veh("vehicle.f_r") * m * g + 0.5 * veh("vehicle.rho") * veh("vehicle.c_dA") * v**2) * v
    kinetic = 0.5 * m * v**2 + 0.5 * (j_w * w**2).sum(axis=1)
    lost = kinetic[0] - kinetic[-1]
    work = np.trapezoid(brake_power + slip_power + resist_power, t)
    assert work == pytest.approx(lost, rel=0.01)
    assert np.trapezoid(brake_power, t) > 0.9 * lost


def test_wheels_never_turn_backwards_and_a_locked_wheel_stays_locked(wet_unloaded):
    locked, with_abs = wet_unloaded
    for trace in (locked, with_abs):
        assert trace.y[:, list(WHEELS)].min() >= -SolverSettings().atol_wheel_rad_s  # within the tolerance
    lam = stops.slips(locked.y, locked.coefficients)
    c = locked.coefficients
    r = c[vehicle_slot(KV.R)]
    fast = locked.y[:, S.vx] > 5.0 * KMH
    j = 2  # rl: once locked, while the brake's torque exceeds the tyre's, it stays locked
    first = np.flatnonzero(lam[:, j] > stops.LOCK_SLIP)[0]
    tb = c[vehicle_slot(KV.KT0, j)] * np.maximum(0.0, locked.y[:, S.pk3] - PA - c[vehicle_slot(KV.P_THR)])
    # the most the tyre can pull: the peak of the wet Burckhardt curve, on the rear wheel's static
    # load (braking moves load off it)
    wet = vp.surface("wet")
    grid = np.linspace(0.0, 1.0, 10001)
    mu_max = c[vehicle_slot(KV.KMU)] * (wet.c1 * (1 - np.exp(-wet.c2 * grid)) - wet.c3 * grid).max()
    static = (
        c[vehicle_slot(KV.M)] * c[vehicle_slot(KV.G)] * c[vehicle_slot(KV.LF)] / c[vehicle_slot(KV.L)] / 2
    )
    held = (tb > mu_max * static * r) & fast
    assert held[first:].sum() > 100
    assert (lam[first:][held[first:], j] > stops.LOCK_SLIP).all()


def test_solenoid_openings_follow_their_commands_with_the_lag():
    trace = _standing("0:0", 0.2, lambda n: ((BIT_B | BIT_I | BIT_E,) * 4, (None,) * 4))
    tau = trace.coefficients[vehicle_slot(KV.TAU_V)]
    t = trace.t
    for states, target in ((BACKUP, 0.0), (INLET, 1.0), (EXHAUST, 1.0)):
        start = 1.0 if target == 0.0 else 0.0
        expected = target + (start - target) * np.exp(-t / tau)
        assert np.abs(trace.y[:, list(states)] - expected[:, None]).max() < 1e-3


# -- at rest on a grade ([V-10]) -------------------------------------------------------------------

DOWNHILL_PCT = -10.0


def _grade_pull(setup: VehicleSetup) -> float:
    """What the grade pulls the truck forward beyond its rolling resistance [N] (V6 at v = 0)."""
    veh = setup.vehicle.si
    m, g = veh("vehicle.m"), veh("vehicle.g")
    return m * g * (-np.sin(np.arctan(setup.grade_pct / 100.0)) - veh("vehicle.f_r"))


def test_braked_on_a_downhill_the_truck_comes_to_rest_and_stays_there():
    """Before [V-10] it crept down at the speed where the regularised sign (V3) and slip (V4) balance
    the grade: 6.5 mm/s on 10 %, stopped never."""
    setup = VehicleSetup(v0_kmh=30.0, grade_pct=DOWNHILL_PCT)
    trace = _run(setup, APPLY, 6.0, until_stop=False)
    v, x = trace.y[:, S.vx], trace.y[:, S.dist]
    rest = np.flatnonzero(v == 0.0)
    assert len(rest) and rest[0] < len(v) - 100  # at rest a second before the end at the latest
    still = slice(rest[0], None)
    assert (v[still] == 0.0).all() and (trace.y[still][:, list(WHEELS)] == 0.0).all()
    assert (x[still] == x[rest[0]]).all()
    # the grade takes g sin(theta) off the level stop's deceleration, with the same brake pressures
    level = _stop(_run(VehicleSetup(v0_kmh=30.0), APPLY, 6.0))
    down = _stop(trace)
    g = setup.vehicle.si("vehicle.g")
    assert level.mfdd_mps2 - down.mfdd_mps2 == pytest.approx(g * np.sin(np.arctan(0.1)), rel=0.03)
    assert down.stopped_at_s is not None and down.distance_m > level.distance_m


@pytest.mark.parametrize(("v0_kmh", "grade_pct"), [(80.0, 0.0), (30.0, 5.0)], ids=["level", "uphill"])
def test_a_truck_stopped_and_held_on_a_level_road_or_uphill_stands_still(v0_kmh, grade_pct):
    """Before: the step that stopped the truck overshot to a speed just below 0, which the no-reverse
    rule (V6) then held, so over 120 s held on a level road the distance fell by 8.6 mm and every
    wheel read -0.0002 km/h. Stopped, it stands: v and every w exactly 0, the distance never falling."""
    trace = _run(
        VehicleSetup(v0_kmh=v0_kmh, grade_pct=grade_pct), "0:0,0.1:0,0.1:100", 30.0, until_stop=False
    )
    v, x, w = trace.y[:, S.vx], trace.y[:, S.dist], trace.y[:, list(WHEELS)]
    assert (np.diff(x) >= 0.0).all()
    rest = np.flatnonzero(v == 0.0)
    assert len(rest) and rest[0] * trace.frame_s < 10.0  # stopped within 10 s
    still = slice(rest[0], None)
    assert (v[still] == 0.0).all() and (w[still] == 0.0).all() and (x[still] == x[rest[0]]).all()
    assert (v >= 0.0).all() and (w >= 0.0).all()


def test_released_on_the_downhill_it_rolls_away_with_the_grades_pull():
    setup = VehicleSetup(v0_kmh=30.0, grade_pct=DOWNHILL_PCT)
    trace = _run(setup, "0:100,3:100,3.1:0", 6.0, until_stop=False)
    v, t = trace.y[:, S.vx], trace.t
    assert (v[(t > 2.5) & (t < 3.0)] == 0.0).all()  # held while braked
    veh = setup.vehicle.si
    inertia = 2 * veh("wheels.J_front") + 2 * veh("wheels.J_rear")
    free = (t >= 4.5) & (t <= 5.5)  # the brakes released, the speed low: the drag is below 0.1 %
    measured = np.polyfit(t[free], v[free], 1)[0]
    expected = _grade_pull(setup) / (veh("vehicle.m") + inertia / veh("wheels.r") ** 2)
    assert measured == pytest.approx(expected, rel=0.01)


def test_on_ice_the_brakes_cannot_hold_the_truck_on_the_downhill():
    """The tyres at rest pull at most the peak of their Burckhardt curve: on ice 0.04 of the load,
    less than a 10 % grade pulls. Standing there, the truck rolls off before the brakes apply, and
    slides on once they have locked the wheels."""
    setup = VehicleSetup(grade_pct=DOWNHILL_PCT, road=vp.road("ice"))
    ice = vp.surface("ice")
    veh = setup.vehicle.si
    grid = np.linspace(1e-4, 1.0, 10001)
    mu_peak = veh("tyre.k_mu") * (ice.c1 * (1 - np.exp(-ice.c2 * grid)) - ice.c3 * grid).max()
    assert mu_peak * veh("vehicle.m") * veh("vehicle.g") < _grade_pull(setup)
    trace = _run(setup, APPLY, 6.0, until_stop=False)
    v = trace.y[:, S.vx]
    assert (v[1:] > 0.0).all() and v[-1] > v[-100]  # speeding up, never at rest
    assert (stops.slips(trace.y, trace.coefficients)[-100:] > stops.LOCK_SLIP).all()


def test_the_analytic_jacobian_matches_central_differences_held_at_rest_on_a_grade():
    """Held, the rates of v and w are 0 and stay 0 for any change of the other states (the pressures,
    the pitch lag): those columns are checked. The speeds' own columns are not derivatives on the
    branch: held means v, v_y, r and every w exactly 0, and any step off 0 leaves it."""
    c = VehicleSetup(grade_pct=DOWNHILL_PCT).coefficients(BRAKE)
    y = _branch_state(vx=0.0, w1=0.0, w2=0.0, w3=0.0, w4=0.0, af=0.5)
    assert held_at_rest(y, c)
    speeds = [int(S.vx), *WHEELS, int(S.vy), int(S.r)]
    for i in speeds:
        off = y.copy()
        off[i] = 1e-9
        assert not held_at_rest(off, c)
    others = [j for j in range(len(y)) if j not in speeds]
    checked, skipped = _compare(y, FULL, c, others)
    assert checked > 0 and skipped <= 0.02 * checked
    ja = np.zeros((len(y), len(y)))
    jacobian(y, FULL, c, *STEPS, ja)
    assert (ja[speeds][:, speeds] == 0.0).all()  # as the held rates' own: zeros


# -- the analytic Jacobian on the vehicle's branches ----------------------------------------------


def _branch_state(**values):
    y = run_pedal("0:0,0.1:0,0.2:100", 0.6).y[-1].copy()
    for name, value in values.items():
        y[S[name]] = value
    return y


@pytest.mark.parametrize(
    ("branch", "state", "bits", "setpoints"),
    [
        ("rolling", dict(vx=20.0, w1=39.0, w2=39.0, w3=38.0, w4=38.5, af=3.0), (0,) * 4, (None,) * 4),
        ("locked", dict(vx=20.0, w1=0.01, w2=0.02, w3=0.0, w4=0.05, af=5.0), (0,) * 4, (None,) * 4),
        (
            "stick-slip below v_eps",
            dict(vx=0.3, w1=0.5, w2=0.55, w3=0.4, w4=0.6, af=1.0),
            (0,) * 4,
            (None,) * 4,
        ),
        ("standstill", dict(vx=0.0, w1=0.0, w2=0.0, w3=0.0, w4=0.0, af=0.0), (0,) * 4, (None,) * 4),
        (
            "valve lag",
            dict(vx=15.0, w1=29.0, w2=28.0, w3=29.0, w4=25.0, sb1=0.4, si1=0.3, se2=0.7, sb3=0.2),
            (BIT_B | BIT_I, BIT_B | BIT_E, HOLD, DUMP),
            (None,) * 4,
        ),
        (
            "pressure demand",
            dict(vx=10.0, w1=19.0, w2=19.0, w3=19.0, w4=19.0, sb1=0.1, si1=0.5, se1=0.2),
            (0,) * 4,
            (640.0, 660.0, None, 100.0),
        ),
    ],
)
def test_the_analytic_jacobian_matches_central_differences_on_each_branch(branch, state, bits, setpoints):
    c = VehicleSetup().coefficients(BRAKE)
    set_valve_inputs(c, bits, setpoints)
    y = _branch_state(**state)
    checked, skipped = _compare(y, FULL, c)
    assert checked > 0 and skipped <= 0.02 * checked


# -- the vehicle's fault kinds --------------------------------------------------------------------


def _with_fault(setup: VehicleSetup, fault, pedal: str, duration: float, valves=None):
    c = setup.coefficients(BRAKE)
    fault.apply(c)
    kw: dict = {"coeffs": c, "v0_mps": setup.v0_mps}
    if valves is not None:
        kw["valve_rows"] = lambda a, b: np.array([valve_input_row(*valves) for _ in range(a, b)])
    if setup.v0_kmh > 0:
        kw["until"] = AT_REST
    return simulate(BRAKE, pedal_rows(BRAKE, pedal, duration), **kw)


def test_an_exhaust_solenoid_stuck_open_vents_its_chamber_under_the_pedal():
    trace = _with_fault(VehicleSetup(), pneumatic.SolenoidStuck("fl-exhaust", 1.0), "0:100", 1.0)
    fl, fr, rl = _gauge_kpa(trace, S.pk1), _gauge_kpa(trace, S.pk2), _gauge_kpa(trace, S.pk3)
    # fl's backup valve is open: the front circuit bleeds through it, fr (on the same tee) less so
    assert fl[-1] < fr[-1] - 50.0 and fr[-1] < 0.5 * rl[-1]
    assert rl[-1] > 700.0  # the rear circuit is another


def test_an_inlet_solenoid_stuck_closed_refuses_the_electronic_apply():
    apply_all = ((BIT_B | BIT_I,) * 4, (None,) * 4)
    trace = _with_fault(VehicleSetup(), pneumatic.SolenoidStuck("rr-inlet", 0.0), "0:0", 0.5, apply_all)
    assert _gauge_kpa(trace, S.pk4)[-1] < 1.0 and _gauge_kpa(trace, S.pk3)[-1] > 600.0


def test_a_road_change_to_ice_lengthens_the_stop():
    setup = VehicleSetup(v0_kmh=80.0)
    dry = _stop(_run(setup, APPLY, 15.0)).distance_m
    icy = _stop(_with_fault(setup, pneumatic.RoadChange("ice"), APPLY, 60.0)).distance_m
    half = _stop(_with_fault(setup, pneumatic.RoadChange("ice@right"), APPLY, 60.0)).distance_m
    assert dry < half < icy


def test_the_vehicles_fault_kinds_go_through_emulator_control():
    """EMULATOR_CONTROL carries a kind's target and value: a solenoid (wheel-solenoid) and its
    opening, a road (surface@side); the ECU decodes what was encoded."""
    from emulator.bus import dbc
    from emulator.faults import control
    from emulator.faults.catalogue import CATALOGUE

    db = dbc.load()
    cases = (
        ("solenoid_stuck", {"solenoid": "rl-inlet", "opening": 0.5}),
        ("road_change", {"road": "snow@left"}),
        ("wheel_sensor_dropout", {"sensor": "wfr"}),
    )
    for kind, params in cases:
        frame = control.encode(db, control.INJECT, 0, CATALOGUE[kind], params)
        decoded = db.decode_message(frame.arbitration_id, frame.data, decode_choices=False)
        got_kind, given, _ = control.injected_fault(
            db, int(decoded["Kind"]), int(decoded["Target"]), int(decoded["Value"])
        )
        assert got_kind.name == kind and given == params


def test_the_vehicle_rows_are_skipped_only_while_it_stands_idle():
    """The integrator marks a frame idle (and the right-hand side skips the vehicle's rows, exact
    zeros then) only when the vehicle stands with every valve de-energised and at rest."""
    from emulator.solver.integrator import make_integrator

    idle = vehicle_slot(KV.IDLE)
    standing = make_integrator(BRAKE, frame_s=0.01)
    standing.advance(FULL)
    assert standing.coefficients[idle] == 1.0
    moving = make_integrator(BRAKE, frame_s=0.01, v0_mps=1.0)
    moving.advance(0.0)
    assert moving.coefficients[idle] == 0.0
    commanded = make_integrator(BRAKE, frame_s=0.01)
    set_valve_inputs(commanded.coefficients, (HOLD, 0, 0, 0), (None,) * 4)
    commanded.advance(0.0)
    assert commanded.coefficients[idle] == 0.0
    commanded.advance(0.0)  # B is closing: not at rest, whatever the command
    set_valve_inputs(commanded.coefficients, (0, 0, 0, 0), (None,) * 4)
    commanded.advance(0.0)
    assert commanded.coefficients[idle] == 0.0 and commanded.y[S.sb1] != 1.0


def _longest_runs_by_loop(held: np.ndarray) -> int:
    longest = run = 0
    for h in held:
        run = run + 1 if h else 0
        longest = max(longest, run)
    return longest


@pytest.mark.parametrize("block_rows", [1, 7, 100])
def test_the_stop_and_lock_figures_folded_block_by_block_equal_the_whole_traces(wet_unloaded, block_rows):
    """A long run's verdicts fold its rows a block at a time (fixed memory): the same figures, bit for bit,
    as from the whole trace; the locks' spans equal a row-by-row count."""
    for trace in wet_unloaded:
        c = trace.coefficients
        meter, locks = stops.StopMeter(), stops.LockMeter(c, trace.frame_s, 15.0)
        for a in range(0, len(trace.y), block_rows):
            rows = slice(a, a + block_rows)
            t, y = trace.t[rows], trace.y[rows]
            inputs = None if trace.valve_inputs is None else trace.valve_inputs[rows]
            meter.add(t, y[:, S.vx], y[:, S.dist], trace.yh_m[rows], inputs)
            locks.add(t, y)
        whole = _stop(trace)
        assert meter.result() == whole and whole.mfdd_mps2 is not None
        lam = stops.slips(trace.y, c)
        fast = trace.y[:, S.vx] * 3.6 > 15.0
        locked = lam > stops.LOCK_SLIP
        counted = [_longest_runs_by_loop(locked[:, j] & fast) * trace.frame_s for j in range(4)]
        assert locks.spans_s() == counted == stops.locked_spans(trace.t, trace.y, c, 15.0)
        firsts = [np.flatnonzero(locked[:, j]) for j in range(4)]
        assert locks.first_locked_s == [float(trace.t[f[0]]) if len(f) else None for f in firsts]
    locked, _ = wet_unloaded
    assert max(stops.locked_spans(locked.t, locked.y, locked.coefficients, 15.0)) > 1.0  # a lock to count


def test_mfdd_comes_from_the_rows_where_the_speed_falls_through_0_8_and_0_1_of_v0():
    """ECE R13's MFDD on a made-up trace: a constant deceleration, so every figure is known exactly."""
    decel, v0 = 5.0, 20.0
    t = np.arange(451) * 0.01
    v = np.maximum(v0 - decel * t, 0.0)
    x = np.where(v > 0.0, v0 * t - 0.5 * decel * t**2, v0**2 / (2 * decel))
    assert stops.mfdd(v, x, v0) == pytest.approx(decel, rel=1e-6)
    meter = stops.StopMeter()
    for a in range(0, len(t), 13):
        meter.add(t[a : a + 13], v[a : a + 13], x[a : a + 13], np.ones(len(t[a : a + 13])), None)
    stop = meter.result()
    assert stop.mfdd_mps2 == pytest.approx(decel, rel=1e-6) and stop.braking_from_s == 0.0
    assert stop.stopped_at_s == pytest.approx(v0 / decel, abs=0.011)
    assert stop.distance_m == pytest.approx(v0**2 / (2 * decel), rel=1e-6)


def test_on_split_mu_the_ice_sides_refills_draw_the_dry_side_down_through_the_shared_line():
    """Defect 4: with the reference ABS on split-mu the dry-side chamber swung 440-740 kPa while its
    valves passed, and the stop was longer than without ABS. The cause is the brake's: each axle's two
    chambers hang on one line, and the ice-side chamber refilling after a dump draws it down. The dry
    side's pressure falls in the frames the ice side's modulator passes (refills), rises in those it
    holds or dumps, and its torque, so the stop, is less than without the ABS. (From 50 km/h, the
    driver holding the lane: the truck yaws toward the dry side, and from 80 km/h it spins.)"""
    setup = VehicleSetup(v0_kmh=50.0, road=vp.road("dry", "ice"))
    with_abs = _run(setup, APPLY, 15.0, abs_=True, driver="straight")
    without = _run(setup, APPLY, 15.0, driver="straight")
    fl, fr, tee = _gauge_kpa(with_abs, S.pk1), with_abs.valve_inputs[:, 1], _gauge_kpa(with_abs, S.pw)
    v = with_abs.y[:, S.vx] / KMH
    braking = (with_abs.t > 1.0) & (v > 15.0)
    rows = np.flatnonzero(braking[:-1])
    refills = rows[fr[rows] == 0]  # the ice side's modulator passes: its chamber fills from the line
    others = rows[fr[rows] != 0]  # it holds or dumps: the line fills the dry side back up
    assert len(refills) > 15 and len(others) > 50
    assert np.diff(fl)[refills].mean() < -10.0 < 1.0 < np.diff(fl)[others].mean()
    assert (with_abs.valve_inputs[rows, 0] == 0).mean() > 0.95  # the dry side's own valves pass
    assert np.corrcoef(fl[rows], tee[rows])[0, 1] > 0.98  # the chamber follows the shared line
    no_abs_fl = _gauge_kpa(without, S.pk1)[(without.t > 1.0) & (without.y[:, S.vx] / KMH > 15.0)]
    assert fl[braking].mean() < no_abs_fl.mean() - 50.0
    assert _stop(with_abs).distance_m > _stop(without).distance_m
