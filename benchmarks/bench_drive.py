"""The drive: speed of the runs that drive off, beside a straight R13 stop (engine off), in one run.

Prints simulated seconds per wall second (median of RUNS, alternated) of
  - a full-throttle drive-off, loaded, dry, 40 s through the gears (``simulate --accel 0:100``);
  - a split-mu drive-off (left on ice), full throttle, loaded, 10 s, the ice wheel spinning
    (issue 29's case, here without the reference ASR, which is not built yet);
  - the R13 stop (loaded, dry, 80 km/h, straight, engine off): the drive's states cost it an LU of
    376 multiply-adds against 367;
  - the bundled split-mu drive-off with the reference ASR (a scenario: the ASR and the ABS answer
    over the bus's frames, in Python, and every frame is encoded and checked).
Target (issue 29): the split-mu drive-off with the reference ASR >= 500x real time.

    python benchmarks/bench_drive.py
"""

from __future__ import annotations

import statistics
import time

import numpy as np
from bench_planar import _r13  # the same R13 stop, timed the same way

FRAME_S = 0.01
RUNS = 5


def _drive(params, left: str, seconds: float) -> float:
    from emulator.runner.offline import simulate
    from emulator.vehicle import parameters as vp
    from emulator.vehicle.setup import VehicleSetup

    setup = VehicleSetup(vp.load_vehicle("truck-4x2-loaded"), vp.road(left, "dry"), v0_kmh=0.0)
    n = round(seconds / FRAME_S)
    t0 = time.perf_counter()
    simulate(
        params,
        np.zeros(n + 1),
        coeffs=setup.coefficients(params),
        accel_rows=lambda a, b: np.full(b - a, 100.0),
    )
    return seconds / (time.perf_counter() - t0)


def _asr_scenario() -> float:
    from pathlib import Path

    from emulator.scenario.loader import load_scenario
    from emulator.scenario.runner import run_offline

    scn = load_scenario(Path(__file__).parent.parent / "scenarios" / "drive_off_split_mu_loaded_asr.yaml")
    t0 = time.perf_counter()
    run_offline(scn)
    return scn.duration_s / (time.perf_counter() - t0)


def main() -> None:
    from emulator.model import parameters

    params = parameters.load()
    cases = {
        "full-throttle drive-off, loaded, dry, 40 s": lambda: _drive(params, "dry", 40.0),
        "split-mu drive-off (left on ice), loaded, 10 s, no ASR": lambda: _drive(params, "ice", 10.0),
        "R13 stop, loaded, dry, 80 km/h (engine off)": lambda: _r13(params),
        "split-mu drive-off with the reference ASR (scenario, over the bus's frames)": _asr_scenario,
    }
    for run in cases.values():  # compile (or load the cache) before timing
        run()
    figures: dict[str, list[float]] = {name: [] for name in cases}
    for _ in range(RUNS):
        for name, run in cases.items():
            figures[name].append(run())
    for name, values in figures.items():
        print(f"{name}: {statistics.median(values):.0f}x real time (median of {RUNS})")


if __name__ == "__main__":
    main()
