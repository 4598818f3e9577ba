"""Lock-step speed: the wet ABS stop from 80 km/h with the reference ABS as a process of its own.

Runs ``emulator scenario scenarios/stop_wet_unloaded_abs.yaml --live --clock lockstep`` on
udp_multicast ``N`` times, alternated with the same scenario offline (``run_offline`` in a
process of its own, the same commands' start-up), and prints, as medians over the runs:

- how many times faster than real time the lock-step loop ran (8 s simulated over its wall time,
  from frame 0 to the last, as the ECU's summary line reports it), and the offline run's;
- the per-frame round trip, from SIM_STEP sent to the last SIM_STEP_DONE received, p50 and p99;

Goal (docs/benchmarks.md, Lock-step): >= 10x real time on this 2-core machine.

    python benchmarks/bench_lockstep.py [N]
"""

from __future__ import annotations

import re
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / "tests"))
from helpers import free_port, udp_bus  # noqa: E402

SCENARIO = REPO / "scenarios" / "stop_wet_unloaded_abs.yaml"
SUMMARY = re.compile(
    r"lock-step: (\d+) ticks \(([\d.]+) s simulated in ([\d.]+) s, ([\d.]+)x real time\); "
    r"round trip p50 ([\d.]+) ms, p99 ([\d.]+) ms"
)
OFFLINE = (
    "import time, sys; from emulator.scenario.loader import load_scenario; "
    "from emulator.scenario.runner import run_offline; s = load_scenario(sys.argv[1]); "
    "t = time.perf_counter(); r = run_offline(s); w = time.perf_counter() - t; "
    "print(f'offline {s.duration_s / w:.2f}')"
)


def lockstep_once(out: Path) -> tuple[float, float, float]:
    cmd = [sys.executable, "-m", "emulator", "scenario", str(SCENARIO), "--live", "--clock", "lockstep"]
    cmd += [*udp_bus(free_port()), "--out", str(out), "--no-plot", "--no-csv", "--no-log"]
    proc = subprocess.run(cmd, capture_output=True, text=True, cwd=REPO, timeout=600)
    m = SUMMARY.search(proc.stdout)
    if proc.returncode != 0 or m is None:
        raise SystemExit(f"lock-step run failed ({proc.returncode}):\n{proc.stdout}\n{proc.stderr}")
    return float(m.group(4)), float(m.group(5)), float(m.group(6))


def offline_once() -> float:
    proc = subprocess.run(
        [sys.executable, "-c", OFFLINE, str(SCENARIO)], capture_output=True, text=True, cwd=REPO, timeout=600
    )
    return float(proc.stdout.split()[-1])


def main(n: int) -> None:
    speeds, p50s, p99s, offline = [], [], [], []
    with tempfile.TemporaryDirectory() as tmp:
        lockstep_once(Path(tmp))  # compile (or load) once before timing
        for k in range(n):
            speed, p50, p99 = lockstep_once(Path(tmp) / str(k))
            speeds.append(speed)
            p50s.append(p50)
            p99s.append(p99)
            offline.append(offline_once())
            print(f"run {k + 1}: lock-step {speed:.1f}x real time (round trip p50 {p50:.3f} ms, p99 "
                  f"{p99:.3f} ms); offline {offline[-1]:.1f}x", flush=True)
    med = statistics.median
    print(
        f"median of {n}: lock-step {med(speeds):.1f}x real time, round trip p50 {med(p50s):.3f} ms, "
        f"p99 {med(p99s):.3f} ms; offline {med(offline):.1f}x; lock-step / offline "
        f"{med(speeds) / med(offline):.2f} (goal: lock-step >= 10x)"
    )


if __name__ == "__main__":
    main(int(sys.argv[1]) if len(sys.argv) > 1 else 5)
