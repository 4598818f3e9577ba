"""Physics benchmark: the compiled frame integrator against a naive scipy baseline, in one run.

Prints, for a 10 s cycle of full and partial applications:
  (a) simulated seconds per wall second offline (all frames in one call into compiled code, as
      `emulator simulate` runs them: the median of 9 runs, each Jacobian in turn; and frame by
      frame, as the live tick), start-up excluded;
  (b) per-frame compute time median, p99, max;
  (c) the same for a naive baseline (scipy solve_ivp BDF restarted every
      frame, right-hand side in plain Python: numba disabled), and the ratios;
  and the start-up time with an empty compile cache and with a warm one.
Targets: per-frame p99 <= 0.5 ms, max <= 2 ms; offline >= 1000x real time.

    python benchmarks/bench_physics.py [--baseline-seconds 10]
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time

import numpy as np

CYCLE = "0:0,0.5:0,0.6:100,2:100,2.1:0,3:0,3.2:40,4.5:40,4.7:0,5.5:0,5.6:70,7:70,7.3:20,8:20,8.1:0,10:0"
DURATION_S = 10.0
FRAME_S = 0.01


def _rows(params) -> np.ndarray:
    from emulator.inputs import profile

    prof = profile.parse(CYCLE, option="cycle", low=0, high=100, unit="%")
    return prof.scaled(params.si("input.yh_full") / 100).per_frame(round(DURATION_S / FRAME_S) + 1, FRAME_S)


def _stats(ms: np.ndarray) -> dict[str, float]:
    return {"median": float(np.median(ms)), "p99": float(np.percentile(ms, 99)), "max": float(ms.max())}


#: Offline runs of the whole cycle per Jacobian, alternated; the figure is their median.
OFFLINE_RUNS = 9


def measure_compiled() -> dict:
    from emulator.model import parameters
    from emulator.runner import heap
    from emulator.solver.integrator import SolverSettings, make_integrator

    params = parameters.load()
    rows = _rows(params)
    it = make_integrator(params, frame_s=FRAME_S)
    it.warm_up()
    heap.settle()
    per_frame = np.empty(len(rows) - 1)
    steps = 0
    t_all = time.perf_counter()
    for n in range(len(rows) - 1):
        t0 = time.perf_counter()
        st = it.advance(float(rows[n]))
        per_frame[n] = time.perf_counter() - t0
        steps += st.accepted + st.rejected
    wall_by_frame = time.perf_counter() - t_all
    # Offline as `emulator simulate` runs: all frames in compiled code (advance_many), a fresh
    # integrator each run; the analytic Jacobian (the default) and colored finite differences alternate.
    settings = {name: SolverSettings(jacobian=name) for name in ("analytic", "finite-differences")}
    make_integrator(params, frame_s=FRAME_S, settings=settings["finite-differences"]).warm_up()
    walls: dict[str, list[float]] = {name: [] for name in settings}
    run_steps: dict[str, int] = {}
    for _ in range(OFFLINE_RUNS):
        for name, st_ in settings.items():
            batch = make_integrator(params, frame_s=FRAME_S, settings=st_)
            heap.settle()
            t_all = time.perf_counter()
            _, batch_steps = batch.advance_many(rows[:-1])
            walls[name].append(time.perf_counter() - t_all)
            run_steps[name] = int(batch_steps.sum())
    assert run_steps["analytic"] == steps  # the same steps either way
    return {
        "frames_ms": (per_frame * 1e3).tolist(),
        "walls_s": walls,
        "wall_by_frame_s": wall_by_frame,
        "steps": run_steps,
    }


#: The CSV benchmark: `emulator simulate --duration 61 --csv` of the cycle repeated.
CSV_DURATION_S = 61.0


def measure_csv() -> dict:
    """Integration alone and integration with the CSV written, alternated, as `simulate` streams them."""
    import tempfile

    from emulator.inputs import profile
    from emulator.model import parameters
    from emulator.output.csv_trace import CsvTrace
    from emulator.runner.offline import stream

    params = parameters.load()
    prof = profile.parse(CYCLE, option="bench", low=0.0, high=100.0, unit="%")
    prof = prof.scaled(params.si("input.yh_full") / 100.0)
    n = round(CSV_DURATION_S / FRAME_S)
    rows = prof.rows(0, n + 1, FRAME_S)  # the inputs ahead, in both runs

    def run(path: str | None) -> float:
        t0 = time.perf_counter()
        chunks = stream(params, lambda a, b: rows[a:b], n, frame_s=FRAME_S)
        if path is None:
            for _ in chunks:
                pass
        else:
            with CsvTrace(path) as out:
                for chunk in chunks:
                    out.write(chunk)
        return time.perf_counter() - t0

    folder = tempfile.mkdtemp()
    run(f"{folder}/warm.csv")
    alone, written = [], []
    for k in range(OFFLINE_RUNS):
        alone.append(run(None))
        written.append(run(f"{folder}/run{k}.csv"))
    return {"alone_s": alone, "with_csv_s": written}


def measure_baseline(budget_s: float) -> dict:
    """scipy BDF restarted every frame on the plain-Python right-hand side (run with numba disabled)."""
    from scipy.integrate import solve_ivp

    from emulator.model import coefficients, parameters, states
    from emulator.model.rhs import rhs
    from emulator.vehicle.setup import VehicleSetup

    params = parameters.load()
    rows = _rows(params)
    c = VehicleSetup().coefficients(params)
    y = states.initial_state(coefficients.supply_pressure_abs(params), params.si("air.p_a"))

    def f(_t, yy, u):
        out = np.zeros(states.N_STATES)
        rhs(yy, u, c, out)
        return out

    from emulator.solver.integrator import SolverSettings

    atol = SolverSettings().atol()  # the integrator's: 1 Pa, 1e-8 m, 1e-5 m/s and the vehicle's states
    per_frame = []
    start = time.perf_counter()
    for n in range(len(rows) - 1):
        t0 = time.perf_counter()
        sol = solve_ivp(f, (0.0, FRAME_S), y, method="BDF", args=(float(rows[n]),), rtol=1e-6, atol=atol)
        per_frame.append(time.perf_counter() - t0)
        y = sol.y[:, -1]
        if time.perf_counter() - start > budget_s:
            break
    return {"frames_ms": (np.array(per_frame) * 1e3).tolist(), "covered_s": len(per_frame) * FRAME_S}


def measure_startup(cache_dir: str) -> float:
    code = (
        "import time; t=time.perf_counter();"
        "from emulator.model import parameters; from emulator.solver.integrator import make_integrator;"
        "make_integrator(parameters.load(), frame_s=0.01).warm_up(); print(time.perf_counter()-t)"
    )
    env = dict(os.environ, NUMBA_CACHE_DIR=cache_dir)
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True)
    return float(out.stdout.strip())


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument(
        "--baseline-seconds",
        type=float,
        default=60.0,
        help="wall-time budget of the baseline (it covers the cycle's start; default 60)",
    )
    ap.add_argument("--internal", choices=("compiled", "baseline"), help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.internal == "compiled":
        print(json.dumps(measure_compiled()))
        return
    if args.internal == "baseline":
        print(json.dumps(measure_baseline(args.baseline_seconds)))
        return

    with tempfile.TemporaryDirectory() as cache:
        cold = measure_startup(cache)
        warm = measure_startup(cache)
    me = [sys.executable, __file__]
    compiled = json.loads(
        subprocess.run([*me, "--internal", "compiled"], capture_output=True, text=True, check=True).stdout
    )
    env = dict(os.environ, NUMBA_DISABLE_JIT="1")
    baseline = json.loads(
        subprocess.run(
            [*me, "--internal", "baseline", "--baseline-seconds", str(args.baseline_seconds)],
            env=env,
            capture_output=True,
            text=True,
            check=True,
        ).stdout
    )
    ours = np.array(compiled["frames_ms"])
    base = np.array(baseline["frames_ms"])
    ours_same = ours[: len(base)]  # the same frames as the baseline covered, for the ratios
    s, b, s_same = _stats(ours), _stats(base), _stats(ours_same)
    print(f"cycle: {CYCLE} ({DURATION_S:g} s, {len(ours)} frames of {FRAME_S * 1e3:g} ms)")
    print(f"start-up: {cold:.1f} s with an empty compile cache, {warm:.2f} s with it warm")
    walls = {name: np.array(w) for name, w in compiled["walls_s"].items()}
    wall = float(np.median(walls["analytic"]))
    print(
        f"(a) offline: {DURATION_S / wall:.0f}x real time "
        f"(median {wall * 1e3:.1f} ms wall for {DURATION_S:g} s over {len(walls['analytic'])} runs, "
        f"{1e3 * walls['analytic'].min():.1f}-{1e3 * walls['analytic'].max():.1f} ms; "
        f"{compiled['steps']['analytic']} solver steps)"
    )
    fd = float(np.median(walls["finite-differences"]))
    print(
        f"    with the colored finite-difference Jacobian, alternated with it: {DURATION_S / fd:.0f}x "
        f"(median {fd * 1e3:.1f} ms, {compiled['steps']['finite-differences']} steps): "
        f"the analytic one is {fd / wall:.2f}x faster"
    )
    by_frame = DURATION_S / compiled["wall_by_frame_s"]
    print(f"    frame by frame from Python, as the live tick: {by_frame:.0f}x")
    print(
        f"(b) per frame, compiled RODAS4:  median {s['median']:.3f} ms  p99 {s['p99']:.3f} ms  "
        f"max {s['max']:.3f} ms"
    )
    print(
        f"(c) per frame, naive scipy BDF:  median {b['median']:.3f} ms  p99 {b['p99']:.3f} ms  "
        f"max {b['max']:.3f} ms  (first {baseline['covered_s']:g} s of the cycle)"
    )
    print(
        f"    compiled on those frames:    median {s_same['median']:.3f} ms  p99 {s_same['p99']:.3f} ms  "
        f"max {s_same['max']:.3f} ms"
    )
    print(
        f"    ratio baseline/compiled:     median {b['median'] / s_same['median']:.0f}x  "
        f"p99 {b['p99'] / s_same['p99']:.0f}x  max {b['max'] / s_same['max']:.0f}x"
    )
    print(f"    baseline frames over the 10 ms deadline: {(base > FRAME_S * 1e3).sum()} of {len(base)}")
    csv = measure_csv()
    alone, written = float(np.median(csv["alone_s"])), float(np.median(csv["with_csv_s"]))
    print(
        f"(d) `simulate --duration {CSV_DURATION_S:g} --csv`: integration alone {alone * 1e3:.1f} ms, "
        f"with the CSV written {written * 1e3:.1f} ms (medians of {OFFLINE_RUNS}, alternated): writing costs "
        f"{(written - alone) / alone:.2f}x the integration"
    )
    ok = s["p99"] <= 0.5 and s["max"] <= 2.0 and DURATION_S / wall >= 1000
    print(f"targets (p99 <= 0.5 ms, max <= 2 ms, >= 1000x real time): {'met' if ok else 'NOT met'}")


if __name__ == "__main__":
    main()
