"""Vehicle benchmark: stops with the wheels and the vehicle on, against a naive scipy baseline, in one run.

Prints, for the ECE R13 stop (loaded, dry, 80 km/h, full pedal) and the wet stop of the unloaded
truck with the reference ABS cycling (and, for the step counts, the ice stop with ABS):
  - simulated seconds per wall second (median of 7 runs, as `emulator simulate` runs them: the R13
    stop in one call into compiled code, the ABS stops with the controller closed in compiled code
    too; beside them, alternated, the ABS stops with the controller called through Python);
  - solver steps of each stop (accepted + rejected);
  - per-frame compute time of the ABS stop (model and controller) p50, p99, max;
  - a naive baseline on the R13 stop: scipy's solve_ivp (Radau, the compiled right-hand side and
    Jacobian) restarted every frame, and the ratio;
  - the start-up with a warm compile cache (a fresh process, to the first frame);
  - where the wet ABS stop's steps go: the frames whose valve commands changed against the others,
    and what one step costs, part by part (right-hand side, Jacobian, LU, solve), at a state of the
    stop: the figures that say why that stop is short of its target.
Targets (issue 13): >= 1000x real time on the R13 stop, >= 500x on the wet ABS stop; per frame
with ABS cycling p99 <= 0.5 ms, max <= 2 ms; warm start-up < 1 s.

    python benchmarks/bench_vehicle.py [--baseline-seconds 20]
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import time

import numpy as np

FRAME_S = 0.01
RUNS = 7
#: The step [s] whose LU part_costs times (a typical step of the ABS stop's transients).
STEP_S = 1e-3


def _setups():
    from emulator.vehicle import parameters as vp
    from emulator.vehicle.setup import VehicleSetup

    return {
        "r13": VehicleSetup(v0_kmh=80.0),
        "wet_abs": VehicleSetup(vp.load_vehicle("truck-4x2-unloaded"), vp.road("wet"), v0_kmh=80.0),
        "ice_abs": VehicleSetup(road=vp.road("ice"), v0_kmh=40.0),
    }


def _stop(params, setup, abs_: bool, frame_times: list[float] | None = None, through_python: bool = False):
    """One stop; with ``abs_`` the reference ABS closes the loop in compiled code, as `simulate --abs
    reference` runs it, or ``through_python`` (and always with ``frame_times``) as an in-process client
    called between frames, as the scenario runner does."""
    from emulator.runner.offline import AT_REST, simulate
    from emulator.testers.abs import ReferenceAbs, controller

    n = 6000
    yh = np.full(n + 1, params.si("input.yh_full"))
    yh[:10] = 0.0
    kw: dict = {
        "coeffs": setup.coefficients(params),
        "v0_mps": setup.v0_mps,
        "until": AT_REST,
    }
    if abs_ and not through_python and frame_times is None:
        kw["reference_abs"] = ReferenceAbs(FRAME_S)
    elif abs_:
        ctl = controller(ReferenceAbs(FRAME_S))
        if frame_times is not None:
            last = [time.perf_counter()]

            def timed(y, c):
                out = ctl(y, c)
                now = time.perf_counter()
                frame_times.append(now - last[0])
                last[0] = now
                return out

            kw["controller"] = timed
        else:
            kw["controller"] = ctl
    start = time.perf_counter()
    trace = simulate(params, yh, **kw)
    wall = time.perf_counter() - start
    return trace, wall


def baseline(params, setup, budget_s: float) -> tuple[float, int]:
    """Simulated seconds per wall second of solve_ivp Radau restarted each frame (and frames done)."""
    from scipy.integrate import solve_ivp

    from emulator.model.derivatives import jacobian
    from emulator.model.rhs import rhs
    from emulator.model.states import N_STATES
    from emulator.solver.integrator import SolverSettings, make_integrator

    s = SolverSettings()
    c = setup.coefficients(params)
    y = make_integrator(params, frame_s=FRAME_S, coeffs=c, v0_mps=setup.v0_mps).y.copy()
    typical = s.atol() * s.typical_over_atol
    yh_full = params.si("input.yh_full")

    def f(_t, yy, u):
        out = np.zeros(N_STATES)
        rhs(yy, u, c, out)
        return out

    def jac(_t, yy, u):
        out = np.zeros((N_STATES, N_STATES))
        jacobian(yy, u, c, typical, s.fd_rel_step, out)
        return out

    solve_ivp(f, (0.0, FRAME_S), y, method="Radau", jac=jac, args=(0.0,), rtol=s.rtol, atol=s.atol())  # warm
    start = time.perf_counter()
    frames = 0
    while time.perf_counter() - start < budget_s and frames < 500:
        u = 0.0 if frames < 10 else yh_full
        sol = solve_ivp(f, (0.0, FRAME_S), y, method="Radau", jac=jac, args=(u,), rtol=s.rtol, atol=s.atol())
        y = sol.y[:, -1]
        frames += 1
    return frames * FRAME_S / (time.perf_counter() - start), frames


def step_sites(trace) -> tuple[int, int, int, int, int, int]:
    """(frames, steps, rejected) of the frames whose valve commands changed from the frame before
    (the first frame counts as changed), then the same of the other frames."""
    inputs = np.asarray(trace.valve_inputs)
    changed = np.r_[True, np.any(inputs[1:] != inputs[:-1], axis=1)]
    steps = np.asarray(trace.accepted) + np.asarray(trace.rejected)
    rejected = np.asarray(trace.rejected)
    return (
        int(changed.sum()),
        int(steps[changed].sum()),
        int(rejected[changed].sum()),
        int((~changed).sum()),
        int(steps[~changed].sum()),
        int(rejected[~changed].sum()),
    )


def part_costs(params, setup, trace, calls: int = 20000) -> dict[str, float]:
    """Seconds per call of what a RODAS4 step is made of, at the state of the stop's middle frame
    with that frame's inputs: the right-hand side, the analytic Jacobian, the LU of E = I/(h gamma) - J
    (the generated straight-line code) for a STEP_S step and one solve with it (its right-hand side copied
    in first, as a stage writes it: solving in place again and again would shrink it to denormals).
    Timed in compiled loops (best of 5)."""
    from numba import njit

    from emulator.model.derivatives import jacobian
    from emulator.model.rhs import rhs
    from emulator.solver import lu_unrolled, rodas
    from emulator.solver.integrator import INPUTS_AT, SolverSettings

    k = len(trace.t) // 2
    y = np.ascontiguousarray(trace.y[k])
    c = setup.coefficients(params).copy()
    c[INPUTS_AT : INPUTS_AT + trace.valve_inputs.shape[1]] = trace.valve_inputs[k]
    yh = float(trace.yh_m[k])
    s = SolverSettings()
    typical = s.atol() * s.typical_over_atol
    n = len(y)
    out, b, jac, e_lu = np.zeros(n), np.zeros(n), np.zeros((n, n)), np.zeros((n, n))
    fac = 1.0 / (STEP_S * rodas.GAMMA)

    @njit
    def repeat(part, m, y, yh, c, typical, step, fac, out, b, jac, e_lu):
        for _ in range(m):
            if part == 0:
                rhs(y, yh, c, out)
            elif part == 1:
                jacobian(y, yh, c, typical, step, jac)
            elif part == 2:
                lu_unrolled.load_factor(jac, fac, e_lu)
            else:
                b[:] = out
                lu_unrolled.solve(e_lu, b)

    args = (y, yh, c, typical, s.fd_rel_step, fac, out, b, jac, e_lu)
    costs = {}
    for part, name in enumerate(("rhs", "jacobian", "lu", "solve")):  # in this order: each uses the last
        repeat(part, 1, *args)
        best = np.inf
        for _ in range(5):
            start = time.perf_counter()
            repeat(part, calls, *args)
            best = min(best, time.perf_counter() - start)
        costs[name] = best / calls
    return costs


def startup_s() -> float:
    code = "; ".join(
        [
            "import time",
            "t = time.perf_counter()",
            "from emulator.model import parameters",
            "from emulator.solver.integrator import make_integrator",
            f"make_integrator(parameters.load(), frame_s={FRAME_S}).advance(0.0)",
            "print(time.perf_counter() - t)",
        ]
    )
    subprocess.run([sys.executable, "-c", code], check=True, capture_output=True)  # the cache warm
    done = subprocess.run([sys.executable, "-c", code], check=True, capture_output=True, text=True)
    return float(done.stdout)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--baseline-seconds", type=float, default=20.0, help="wall-time budget of the baseline")
    args = ap.parse_args()
    from emulator.model import parameters

    params = parameters.load()
    setups = _setups()
    for name in setups:  # compile / load everything first
        _stop(params, setups[name], name != "r13")
        _stop(params, setups[name], name != "r13", through_python=True)
    figures, python_walls, traces = {}, {}, {}
    for name, setup in setups.items():
        walls, trace = [], None
        for _ in range(RUNS if name != "ice_abs" else 1):
            trace, wall = _stop(params, setup, name != "r13")
            walls.append(wall)
            if name != "r13":  # alternated: the same stop with the controller called through Python
                python_walls.setdefault(name, []).append(_stop(params, setup, True, through_python=True)[1])
        sim = trace.t[-1]
        traces[name] = trace
        figures[name] = (
            sim,
            float(np.median(walls)),
            int(trace.accepted.sum() + trace.rejected.sum()),
            len(trace.t),
        )
    times: list[float] = []
    _stop(params, setups["wet_abs"], True, times)
    per_frame_ms = np.array(times[1:]) * 1e3
    base_rate, base_frames = baseline(params, setups["r13"], args.baseline_seconds)
    print("vehicle benchmark (median of 7 runs each, this machine, side by side in one run)")
    for name, label in (
        ("r13", "ECE R13 stop, loaded, dry, 80 km/h, no ABS"),
        ("wet_abs", "wet stop, unloaded, 80 km/h, reference ABS cycling"),
        ("ice_abs", "ice stop, loaded, 40 km/h, reference ABS (one run)"),
    ):
        sim, wall, steps, rows = figures[name]
        print(
            f"  {label}: {sim:.2f} s simulated in {wall * 1e3:.1f} ms = {sim / wall:.0f}x real time; "
            f"{steps} solver steps over {rows - 1} frames ({steps / (rows - 1):.1f} a frame)"
        )
        if name in python_walls:
            py = float(np.median(python_walls[name]))
            print(
                f"    (the ABS closed in compiled code; called through Python between frames, as the "
                f"scenario runner does: {py * 1e3:.1f} ms = {sim / py:.0f}x)"
            )
    print(
        f"  per frame with ABS cycling (model + controller): p50 {np.median(per_frame_ms):.3f} ms, "
        f"p99 {np.percentile(per_frame_ms, 99):.3f} ms, max {per_frame_ms.max():.3f} ms"
    )
    r13_rate = figures["r13"][0] / figures["r13"][1]
    print(
        f"  naive baseline (solve_ivp Radau per frame, compiled rhs and Jacobian), R13 stop, "
        f"{base_frames} frames: {base_rate:.1f}x real time; the integrator is "
        f"{r13_rate / base_rate:.0f}x faster"
    )
    print(f"  start-up with a warm cache (fresh process, to the first frame): {startup_s():.2f} s")
    trace = traces["wet_abs"]  # its last timed run: the stops are deterministic
    fc, sc, rc, fo, so, ro = step_sites(trace)
    print(
        f"  wet ABS stop, where the steps go: {fc} frames whose valve commands changed took {sc} steps "
        f"({sc / fc:.1f} a frame, {rc} rejected); the other {fo} frames {so} ({so / fo:.1f} a frame, "
        f"{ro} rejected)"
    )
    cost = part_costs(params, setups["wet_abs"], trace)
    acc, att = int(trace.accepted.sum()), int(trace.accepted.sum() + trace.rejected.sum())
    # RODAS4 (emulator.solver.rodas): per attempt 5 right-hand sides, an LU and 6 solves; per accepted
    # step the right-hand side at its start and the Jacobian.
    per_attempt = 5 * cost["rhs"] + cost["lu"] + 6 * cost["solve"]
    model_s = att * per_attempt + acc * (cost["rhs"] + cost["jacobian"])
    sim, wall = figures["wet_abs"][0], figures["wet_abs"][1]
    print(
        f"  one step's parts, compiled, at the stop's middle frame: right-hand side "
        f"{cost['rhs'] * 1e6:.2f} us (6 a step), Jacobian {cost['jacobian'] * 1e6:.2f} us, "
        f"LU {cost['lu'] * 1e6:.2f} us, solve "
        f"{cost['solve'] * 1e6:.2f} us (6 a step); for this stop's {att} attempts ({acc} accepted) they "
        f"add up to {model_s * 1e3:.1f} ms of its {wall * 1e3:.1f} ms; 500x would need "
        f"{sim / 500 / att * 1e6:.2f} us a step at these steps, against "
        f"{wall / att * 1e6:.2f} us"
    )


if __name__ == "__main__":
    main()
