"""Scenario benchmark: the bundled scenarios offline, simulated time against wall time.

Prints, per scenario and in total, the simulated seconds, the wall seconds of
the run (start-up excluded: the model is compiled and loaded first), and the
ratio; then the wall time of the whole command `emulator scenario
scenarios/*.yaml --junit ...` as a user runs it (start-up and plots included),
with and without plots. Target: less wall time than the simulated time covered.

    python benchmarks/bench_scenarios.py
"""

from __future__ import annotations

import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]


def main() -> int:
    from emulator.bus import dbc
    from emulator.model import parameters
    from emulator.scenario.loader import load_scenario
    from emulator.scenario.runner import run_offline
    from emulator.solver.integrator import make_integrator

    make_integrator(parameters.load(), frame_s=0.01).warm_up()
    db = dbc.load()
    paths = sorted((REPO / "scenarios").glob("*.yaml"))
    sim = wall = 0.0
    print(f"{'scenario':34s} {'simulated s':>11s} {'wall s':>8s} {'x real time':>11s}  verdicts")
    for path in paths:
        scn = load_scenario(path)
        t0 = time.perf_counter()
        result = run_offline(scn, db)
        dt = time.perf_counter() - t0
        sim += scn.duration_s
        wall += dt
        verdicts = f"{sum(v.passed for v in result.verdicts)}/{len(result.verdicts)}"
        print(f"{scn.name:34s} {scn.duration_s:11.1f} {dt:8.3f} {scn.duration_s / dt:11.0f}  {verdicts}")
    print(f"{'total':34s} {sim:11.1f} {wall:8.3f} {sim / wall:11.0f}")
    for extra in ((), ("--no-plot",)):
        with tempfile.TemporaryDirectory() as out:
            cmd = [
                sys.executable,
                "-m",
                "emulator",
                "scenario",
                *map(str, paths),
                "--out",
                out,
                "--junit",
                f"{out}/s.xml",
                *extra,
            ]
            t0 = time.perf_counter()
            proc = subprocess.run(cmd, capture_output=True, text=True, cwd=REPO)
            dt = time.perf_counter() - t0
        label = "whole command" + (" --no-plot" if extra else " (16 PNGs)")
        print(f"{label:34s} {sim:11.1f} {dt:8.3f} {sim / dt:11.0f}  exit {proc.returncode}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
