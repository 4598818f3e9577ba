"""Live benchmark with the loop closed: the ECU's send period with the reference ABS cycling, against
the same run without it, beside python-can's ``send_periodic``, in one run on udp_multicast.

Legs alternate, ABS and no ABS, each on a udp_multicast port of its own, each with:
  - ``emulator run`` with the unloaded truck on a wet road at 80 km/h, ``--compute-lead-us 3000``,
    ``--allow-control``;
  - a driver that brakes fully, and, once the vehicle has stood for half a second, releases and
    restarts it at 80 km/h (EMULATOR_CONTROL): stop after stop;
  - in the ABS legs, ``emulator abs-reference`` answering every WHEEL_SPEEDS frame;
  - python-can's thread-based ``send_periodic`` of a static 10 ms frame, and a receiver process that
    timestamps CHAMBER_PRESSURES and the static frame.
Prints, per leg and as medians over the pairs: the emulator's own period deviation (its summary),
the receiver's, missed frames and overruns, and the ratio of ABS to no ABS.
Goal: with the ABS the emulator's own p99 within 10 % of the run without (or within the machine's
noise, 0.05 ms), 0 frames missed.

    python benchmarks/bench_live_abs.py [--seconds 30] [--pairs 3]
"""

from __future__ import annotations

import argparse
import json
import random
import re
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
import bench_live

GROUP = bench_live.GROUP
REPO = bench_live.REPO
ECU_OPTIONS = [
    "--vehicle",
    "truck-4x2-unloaded",
    "--road",
    "wet",
    "--v0-kmh",
    "80",
    "--compute-lead-us",
    "3000",
    "--allow-control",
]
RESTART_KMH = 80.0
STAND_S, RELEASE_S = 0.5, 1.0
#: The noise floor of a p99 on this machine [ms]: a difference below it is not a difference.
NOISE_MS = 0.05


def driver(port: int, seconds: float) -> None:
    """Brake fully; when the vehicle has stood STAND_S, release for RELEASE_S and restart it."""
    from emulator.bus import dbc
    from emulator.bus.tester import DemandSender, decode, drive
    from emulator.faults import control

    db = dbc.load()
    bus = bench_live._bus(port)
    state = {"stopped_at": None, "released_at": None, "counter": 0, "stops": 0}
    restarts: list = []

    def pedal(t: float) -> float:
        if state["stopped_at"] is not None and t - state["stopped_at"] > STAND_S:
            state["released_at"], state["stopped_at"] = t, None
        if state["released_at"] is not None:
            if t - state["released_at"] < RELEASE_S:
                return 0.0
            state["released_at"] = None
            state["counter"] += 1
            restarts.append(
                control.encode(db, control.RESTART, counter=state["counter"], restart_kmh=RESTART_KMH)
            )
        return 100.0

    def received(t: float, msg) -> None:
        d = decode(db, msg)
        idle = state["stopped_at"] is None and state["released_at"] is None
        if d is not None and d[0] == "EMULATOR_TRUTH" and d[1]["Stopped"] == 1 and idle:
            state["stopped_at"] = t
            state["stops"] += 1

    drive(
        bus,
        DemandSender(db),
        seconds,
        pedal,
        on_receive=received,
        extra=lambda _t: [restarts.pop()] if restarts else [],
    )
    bus.shutdown()
    print(json.dumps({"stops": state["stops"]}))


def _own(summary: str) -> dict[str, float]:
    """The emulator's own figures from its summary line."""
    out = {}
    for key in ("p50", "p99", "p99.9", "max"):
        m = re.search(rf"{re.escape(key)} ([0-9.]+) ms", summary)
        out[key] = float(m.group(1)) if m else float("nan")
    m = re.search(r"(\d+) overruns", summary)
    out["overruns"] = float(m.group(1)) if m else float("nan")
    return out


def leg(with_abs: bool, seconds: float) -> dict:
    port = random.randint(40000, 59999)
    me = [sys.executable, __file__, "--port", str(port)]
    live = [sys.executable, str(Path(bench_live.__file__)), "--port", str(port)]
    bus = ["--interface", "udp_multicast", "--channel", GROUP, "--bus-kwargs", f"port={port}"]
    emu = subprocess.Popen(
        [sys.executable, "-m", "emulator", "run", *bus, *ECU_OPTIONS],
        stdout=subprocess.PIPE,
        text=True,
        cwd=REPO,
    )
    emu.stdout.readline()  # compiled and on the bus
    helpers = []
    if with_abs:
        helpers.append(
            subprocess.Popen(
                [sys.executable, "-m", "emulator", "abs-reference", *bus],
                cwd=REPO,
                stdout=subprocess.PIPE,
                text=True,
            )
        )
    rx = subprocess.Popen(
        [*live, "--role", "receiver", "--seconds", str(seconds + 1.0)], stdout=subprocess.PIPE, text=True
    )
    time.sleep(0.3)
    drv = subprocess.Popen(
        [*me, "--role", "driver", "--seconds", str(seconds)], stdout=subprocess.PIPE, text=True
    )
    periodic = subprocess.Popen([*live, "--role", "periodic", "--seconds", str(seconds)])
    arrivals = json.loads(rx.communicate()[0])
    stops = json.loads(drv.communicate()[0])["stops"]
    periodic.wait()
    emu.send_signal(2)
    emu_out = emu.communicate(timeout=30)[0]
    abs_line = ""
    for h in helpers:
        h.send_signal(2)
        abs_line = h.communicate(timeout=30)[0].strip().splitlines()[-1]
    summary = next((line for line in emu_out.splitlines() if " ticks; " in line), emu_out)
    counters = np.asarray(arrivals["counter"])
    static = arrivals["static"]
    expected_static = round((static[-1] - static[0]) / 0.01) + 1 if static else 0
    return {
        "abs": with_abs,
        "stops": stops,
        "own": _own(summary),
        "receiver": bench_live._figures(arrivals["chamber"]),
        "periodic": bench_live._figures(static),
        "missed": int(np.sum((np.diff(counters) - 1) % 16)),
        "missed_periodic": max(0, expected_static - len(static)),
        "abs_line": abs_line,
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=30.0, help="each leg's length (default 30)")
    ap.add_argument("--pairs", type=int, default=3, help="ABS / no-ABS pairs (default 3)")
    ap.add_argument("--role", choices=("driver",), help=argparse.SUPPRESS)
    ap.add_argument("--port", type=int, help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.role:
        driver(args.port, args.seconds)
        return
    legs = []
    for _ in range(args.pairs):
        for with_abs in (True, False):
            r = leg(with_abs, args.seconds)
            legs.append(r)
            o, rc, pe = r["own"], r["receiver"], r["periodic"]
            name = "ABS   " if with_abs else "no ABS"
            print(
                f"{name}: {r['stops']} stops; emulator's own period deviation p50 "
                f"{o['p50']:.3f} p99 {o['p99']:.3f} p99.9 {o['p99.9']:.3f} max {o['max']:.3f} ms, "
                f"{o['overruns']:.0f} overruns; at the receiver p99 {rc[1]:.3f} max {rc[3]:.3f} ms, "
                f"missed {r['missed']}; send_periodic p99 {pe[1]:.3f} max {pe[3]:.3f} ms, missed "
                f"{r['missed_periodic']}" + (f"\n        {r['abs_line']}" if r["abs_line"] else ""),
                flush=True,
            )

    def med(with_abs: bool, f) -> float:
        return float(np.median([f(r) for r in legs if r["abs"] == with_abs]))

    own_abs, own_plain = med(True, lambda r: r["own"]["p99"]), med(False, lambda r: r["own"]["p99"])
    rx_abs, rx_plain = med(True, lambda r: r["receiver"][1]), med(False, lambda r: r["receiver"][1])
    per = float(np.median([r["periodic"][1] for r in legs]))
    missed = sum(r["missed"] for r in legs)
    print(
        f"medians over {args.pairs} pairs of {args.seconds:g} s: emulator's own p99 with ABS "
        f"{own_abs:.3f} ms, "
        f"without {own_plain:.3f} ms (ratio {own_abs / own_plain:.2f}); at the receiver {rx_abs:.3f} / "
        f"{rx_plain:.3f} ms; send_periodic {per:.3f} ms; missed {missed} frames in all"
    )
    ok = (own_abs <= 1.1 * own_plain or own_abs - own_plain <= NOISE_MS) and missed == 0
    verdict = "met" if ok else "NOT met"
    print(f"goal (own p99 with ABS within 10 % of without, or {NOISE_MS} ms; 0 missed): {verdict}")


if __name__ == "__main__":
    main()
