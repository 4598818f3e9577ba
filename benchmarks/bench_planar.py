"""The vehicle in the plane: speed of the turning runs, per-frame cost with ESC and ABS regulating,
against a naive scipy baseline, in one run.

Prints:
  - simulated seconds per wall second (median of RUNS) of ISO 3888-2's lane change at 80 km/h on
    wet, unloaded, the driver of the testers steering and the reference ABS and ESC closing the loop
    in compiled code (``simulate --driver lane-change --abs reference --esc reference``), and of the
    R13 stop (loaded, dry, 80 km/h, straight);
  - per-frame compute time of the sine-with-dwell with the ESC and the ABS both regulating (frames
    with a setpoint and command bits at once), p50, p99, max, one frame per call;
  - a naive baseline on the same frames: scipy's solve_ivp (Radau, the compiled right-hand side and
    Jacobian) restarted every frame with the inputs those frames ran with, and the ratio.
Targets (issue 28): the lane change >= 500x real time; per frame with ESC and ABS regulating
p99 <= 0.5 ms, max <= 2 ms. The R13 stop against the longitudinal model: run this file's
``--r13-only`` in a checkout of the commit before the plane, alternated with this one.

    python benchmarks/bench_planar.py [--r13-only]
"""

from __future__ import annotations

import argparse
import sys
import time

import numpy as np

FRAME_S = 0.01
RUNS = 5


def _r13(params) -> float:
    """One R13 stop in one call into compiled code; simulated seconds per wall second."""
    from emulator.runner.offline import AT_REST, simulate
    from emulator.vehicle.setup import VehicleSetup

    setup = VehicleSetup(v0_kmh=80.0)
    yh = np.full(801, params.si("input.yh_full"))
    yh[:1] = 0.0
    t0 = time.perf_counter()
    trace = simulate(params, yh, coeffs=setup.coefficients(params), v0_mps=setup.v0_mps, until=AT_REST)
    return (len(trace.y) - 1) * FRAME_S / (time.perf_counter() - t0)


def _lane_change(params) -> float:
    from emulator.runner.offline import simulate
    from emulator.testers.abs import ReferenceAbs
    from emulator.testers.driver import driver_for
    from emulator.testers.esc import EscSettings, ReferenceEsc
    from emulator.vehicle import parameters as vp
    from emulator.vehicle.setup import VehicleSetup

    setup = VehicleSetup(vp.load_vehicle("truck-4x2-unloaded"), vp.road("wet"), v0_kmh=80.0)
    yh = np.zeros(801)
    t0 = time.perf_counter()
    simulate(
        params,
        yh,
        coeffs=setup.coefficients(params),
        v0_mps=setup.v0_mps,
        reference_abs=ReferenceAbs(FRAME_S),
        reference_esc=ReferenceEsc(FRAME_S, EscSettings.of(setup.vehicle)),
        driver=driver_for("lane-change", setup.vehicle, 300.0),
    )
    return (len(yh) - 1) * FRAME_S / (time.perf_counter() - t0)


def _sine_with_dwell_frames(params):
    """The sine-with-dwell scenario's steering, one frame per call with the ESC and ABS: per-frame
    times [s], the inputs each frame ran with, the states, and which frames had both regulating."""
    from emulator.inputs import steering
    from emulator.runner.abs_loop import ClosedLoop
    from emulator.scenario.loader import load_scenario
    from emulator.solver.integrator import make_integrator
    from emulator.testers.abs import ReferenceAbs
    from emulator.testers.esc import EscSettings, ReferenceEsc

    scn = load_scenario("scenarios/sine_with_dwell_wet_unloaded_esc.yaml")
    setup = scn.vehicle
    it = make_integrator(params, frame_s=FRAME_S, coeffs=setup.coefficients(params), v0_mps=setup.v0_mps)
    loop = ClosedLoop(it, ReferenceAbs(FRAME_S), esc=ReferenceEsc(FRAME_S, EscSettings.of(setup.vehicle)))
    n = round(scn.duration_s / FRAME_S)
    steer = steering.road_wheel_rows(scn.steering.profile, setup.vehicle.si("steering.ratio"), FRAME_S)(0, n)
    times, rows, states = [], [], [it.y.copy()]
    for k in range(n):
        t0 = time.perf_counter()
        y_end, _, row = loop.run(np.zeros(1), None, steer[k : k + 1])
        times.append(time.perf_counter() - t0)
        rows.append(row[0])
        states.append(y_end[0].copy())
    rows = np.array(rows)
    both = (rows[:, :4] != 0).any(axis=1) & (rows[:, 4:8] != 0).any(axis=1)
    return np.array(times), rows, np.array(states), both, it.coefficients.copy()


def _baseline(params, rows: np.ndarray, states: np.ndarray, c: np.ndarray, frames: np.ndarray) -> np.ndarray:
    """solve_ivp Radau over ``frames`` (indices), each from the stored state with that frame's inputs."""
    from scipy.integrate import solve_ivp

    from emulator.model.derivatives import jacobian
    from emulator.model.rhs import rhs
    from emulator.model.states import N_STATES
    from emulator.solver.integrator import INPUTS_AT, N_INPUTS, SolverSettings

    s = SolverSettings()
    typical = s.atol() * s.typical_over_atol
    cc = c.copy()

    def f(_t, yy):
        out = np.zeros(N_STATES)
        rhs(yy, 0.0, cc, out)
        return out

    def jac(_t, yy):
        out = np.zeros((N_STATES, N_STATES))
        jacobian(yy, 0.0, cc, typical, s.fd_rel_step, out)
        return out

    out = []
    for k in frames:
        cc[INPUTS_AT : INPUTS_AT + N_INPUTS] = rows[k]
        t0 = time.perf_counter()
        solve_ivp(f, (0.0, FRAME_S), states[k], method="Radau", jac=jac, rtol=s.rtol, atol=s.atol())
        out.append(time.perf_counter() - t0)
    return np.array(out)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--r13-only", action="store_true", help="only the R13 stop's speed (for a side-by-side)")
    args = ap.parse_args()
    from emulator.model import parameters

    params = parameters.load()
    _r13(params)  # compile or load, before timing
    if args.r13_only:
        r13 = sorted(_r13(params) for _ in range(RUNS))
        spread = f"{r13[0]:.0f}-{r13[-1]:.0f}"
        print(f"R13 stop, straight: {np.median(r13):.0f}x real time (median of {RUNS}; {spread})")
        return
    _lane_change(params)
    lane, r13 = [], []
    for _ in range(RUNS):  # alternated
        lane.append(_lane_change(params))
        r13.append(_r13(params))
    what = "ISO 3888-2 lane change, 80 km/h, wet, unloaded, driver + ABS + ESC"
    print(f"{what}: {np.median(lane):.0f}x real time")
    print(f"  (median of {RUNS}; {min(lane):.0f}-{max(lane):.0f}); target >= 500x")
    spread = f"{min(r13):.0f}-{max(r13):.0f}"
    print(f"R13 stop, loaded, dry, 80 km/h, straight: {np.median(r13):.0f}x real time ({spread})")
    times, rows, states, both, c = _sine_with_dwell_frames(params)
    sel = np.flatnonzero(both)
    ms = times[sel] * 1e3
    print(f"sine-with-dwell, frames with the ESC's setpoints and the ABS's bits: {len(sel)} of {len(times)}")
    p50, p99 = np.percentile(ms, 50), np.percentile(ms, 99)
    print(f"  per frame (one frame a call): p50 {p50:.3f} ms, p99 {p99:.3f} ms, max {ms.max():.3f} ms")
    print("  targets p99 <= 0.5 ms, max <= 2 ms")
    base = _baseline(params, rows, states, c, sel[: min(len(sel), 60)]) * 1e3
    b50 = np.percentile(base, 50)
    print(
        f"  naive baseline (solve_ivp Radau, compiled rhs and Jacobian) on {len(base)} of those frames: "
        f"p50 {b50:.2f} ms; ratio {b50 / p50:.0f}x"
    )
    sys.stdout.flush()


if __name__ == "__main__":
    main()
