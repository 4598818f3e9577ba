"""Lock-step speed: the wet ABS stop from 80 km/h with the reference ABS as a process of its own.

Two ways, each ``N`` times, alternated with the same stop offline (``run_offline`` in a process
of its own), on udp_multicast:

- ``scenario``: ``emulator scenario scenarios/stop_wet_unloaded_abs.yaml --live --clock lockstep``,
  the ECU with the scenario's tester in one process (recording every frame), the ABS in another;
- ``run``: ``emulator run --clock lockstep`` (no log), ``emulator abs-reference --lockstep`` and a
  driver (this script, a lock-step client at 0xF9 sending the full pedal): three processes.

It prints, as medians over the runs:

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
    "run_offline(s); t = time.perf_counter(); r = run_offline(s); w = time.perf_counter() - t; "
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


DRIVER = (
    "import sys, threading, can; from emulator.bus import dbc; from emulator.bus.lockstep import Follower; "
    "from emulator.bus.tester import DemandSender; db = dbc.load(); "
    "bus = can.Bus(interface='udp_multicast', channel='239.74.163.2', port=int(sys.argv[1])); "
    "s = DemandSender(db, 0xF9); "
    "Follower(bus, db, 0xF9, lambda k, rx: [s.frame(100.0 if k >= 10 else 0.0)]).run(threading.Event(), 30); "
    "bus.shutdown()"
)
ECU_OPTIONS = ["--vehicle", "truck-4x2-unloaded", "--road", "wet", "--v0-kmh", "80", "--duration", "8"]


def run_once() -> tuple[float, float, float]:
    """The ECU, the ABS and the driver as three processes (the ECU's summary gives the figures)."""
    port = free_port()
    emulator = [sys.executable, "-m", "emulator"]
    cmd = [*emulator, "run", "--clock", "lockstep", "--lockstep-clients", "0x0B,0xF9", *ECU_OPTIONS]
    cmd += udp_bus(port)
    ecu = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=REPO)
    quiet = {"stdout": subprocess.DEVNULL, "stderr": subprocess.DEVNULL, "cwd": REPO}
    abs_ = subprocess.Popen([*emulator, "abs-reference", "--lockstep", *udp_bus(port)], **quiet)
    driver = subprocess.Popen([sys.executable, "-c", DRIVER, str(port)], cwd=REPO)
    out, err = ecu.communicate(timeout=600)
    abs_.wait(timeout=60)
    driver.wait(timeout=60)
    m = SUMMARY.search(out)
    if ecu.returncode != 0 or m is None:
        raise SystemExit(f"lock-step run failed ({ecu.returncode}):\n{out}\n{err}")
    return float(m.group(4)), float(m.group(5)), float(m.group(6))


def offline_once() -> float:
    proc = subprocess.run(
        [sys.executable, "-c", OFFLINE, str(SCENARIO)], capture_output=True, text=True, cwd=REPO, timeout=600
    )
    return float(proc.stdout.split()[-1])


def main(n: int) -> None:
    figures: dict[str, list[tuple[float, float, float]]] = {"scenario": [], "run": []}
    offline = []
    with tempfile.TemporaryDirectory() as tmp:
        lockstep_once(Path(tmp))  # compile (or load) once before timing
        for k in range(n):
            figures["scenario"].append(lockstep_once(Path(tmp) / str(k)))
            figures["run"].append(run_once())
            offline.append(offline_once())
            line = "; ".join(
                f"{way} {f[-1][0]:.1f}x (round trip p50 {f[-1][1]:.3f}, p99 {f[-1][2]:.3f} ms)"
                for way, f in figures.items()
            )
            print(f"run {k + 1}: lock-step {line}; offline {offline[-1]:.1f}x", flush=True)
    med = statistics.median
    for way, f in figures.items():
        speed, p50, p99 = (med(x[i] for x in f) for i in range(3))
        print(
            f"median of {n}, {way}: lock-step {speed:.1f}x real time, round trip p50 {p50:.3f} ms, "
            f"p99 {p99:.3f} ms; lock-step / offline {speed / med(offline):.2f}"
        )
    print(f"offline (the scenario runner, recording): {med(offline):.1f}x; goal: lock-step >= 10x")


if __name__ == "__main__":
    main(int(sys.argv[1]) if len(sys.argv) > 1 else 5)
