"""Soak-scenario benchmark: the peak memory of `emulator scenario` against the simulated duration.

Runs one scenario (a held 40 % application, two verdicts, the CSV and the
candump log written, no figure) for each duration through the CLI, as a user
does, and prints the process's peak resident memory (``wait4``), the disk its
outputs took, and the wall time. Target: the peak does not grow with the
duration (issue 12, "duration_s above 3600 for soak runs").

    python benchmarks/bench_soak_scenario.py [--durations 60 600 3600 7200]
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

SCENARIO = """\
name: soak
description: a held 40 % application, for the memory of long runs
duration_s: {duration}
demand: {{breakpoints: "0:0,1:40"}}
expect:
  - {{id: held, kind: within, signal: pk1_kpa, min: 100, during: [2, {duration}]}}
  - {{id: rate, kind: frame_rate, message: CHAMBER_PRESSURES, min_hz: 99, max_hz: 101}}
"""


def run(duration: float, folder: Path) -> tuple[float, float, float]:
    """(peak RSS [MB], outputs [MB], wall [s]) of one run."""
    path = folder / f"soak_{duration:g}.yaml"
    path.write_text(SCENARIO.format(duration=duration))
    out = folder / f"out_{duration:g}"
    cmd = [sys.executable, "-m", "emulator", "scenario", str(path), "--out", str(out), "--no-plot"]
    t0 = time.perf_counter()
    with open(folder / "stderr.txt", "w+") as err:  # its progress bar, or why it failed
        proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=err)
        _, status, usage = os.wait4(proc.pid, 0)
        wall = time.perf_counter() - t0
        if os.waitstatus_to_exitcode(status) != 0:
            err.seek(0)
            raise SystemExit(f"the {duration:g} s run failed: {err.read()[-2000:]}")
    size = sum(p.stat().st_size for p in out.iterdir()) / 1e6
    return usage.ru_maxrss / 1024, size, wall


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--durations", type=float, nargs="+", default=[60.0, 600.0, 3600.0, 7200.0])
    args = ap.parse_args()
    print(f"{'duration s':>10s} {'peak RSS MB':>11s} {'outputs MB':>10s} {'wall s':>8s}")
    with tempfile.TemporaryDirectory() as tmp:
        for duration in args.durations:
            rss, size, wall = run(duration, Path(tmp))
            print(f"{duration:10g} {rss:11.1f} {size:10.1f} {wall:8.1f}", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
