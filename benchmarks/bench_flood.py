"""Flood benchmark: the emulator's send-period figures under a 5 kframe/s flood of random identifiers,
beside the same run without it, in alternating pairs on one machine.

Each run: ``emulator run`` on udp_multicast for --seconds, with a demand driver sending BRAKE_DEMAND
every 10 ms; in the flood runs a further process sends random 11- and 29-bit identifiers with random
payloads at --rate frames/s. The emulator's own account gives the period deviation |period - 10 ms|
p50/p99/max, the overruns and the frames received; its candump log gives the CHAMBER_PRESSURES
frames, whose alive counters show any frame missed.

    python benchmarks/bench_flood.py [--pairs 3] [--seconds 30] [--rate 5000]
"""

from __future__ import annotations

import argparse
import random
import re
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

GROUP = "239.74.163.2"
REPO = Path(__file__).resolve().parents[1]
SUMMARY = re.compile(
    r"(\d+) ticks; period deviation p50 ([\d.]+) ms, p99 ([\d.]+) ms, "
    r"p99.9 [\d.]+ ms, max ([\d.]+) ms; "
    r"(\d+) overruns; (\d+) frames sent, (\d+) received"
)
FLOOD = """
import can, random, sys, time
port, seconds, rate = int(sys.argv[1]), float(sys.argv[2]), int(sys.argv[3])
bus = can.Bus(interface="udp_multicast", channel="{group}", port=port)
rng = random.Random(5)
t0 = time.monotonic(); k = 0
while time.monotonic() - t0 < seconds:
    for _ in range(rate // 100):
        ext = rng.random() < 0.8
        bus.send(can.Message(arbitration_id=rng.randrange(1 << (29 if ext else 11)), is_extended_id=ext,
                             data=bytes(rng.randrange(256) for _ in range(rng.randrange(9)))))
        k += 1
    time.sleep(max(0.0, t0 + k / rate - time.monotonic()))
print(k)
bus.shutdown()
"""
DRIVER = """
import sys, can
from emulator.bus import dbc
from emulator.bus.tester import DemandSender, drive
bus = can.Bus(interface="udp_multicast", channel="{group}", port=int(sys.argv[1]))
drive(bus, DemandSender(dbc.load()), float(sys.argv[2]), lambda t: 60.0 if int(t) % 4 < 2 else 0.0)
bus.shutdown()
"""


def one_run(seconds: float, rate: int | None) -> dict:
    import can

    from emulator.bus import dbc, j1939

    port = random.randint(40000, 59999)
    log = Path(tempfile.mkdtemp()) / "run.log"
    emu = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "emulator",
            "run",
            "--interface",
            "udp_multicast",
            "--channel",
            GROUP,
            "--bus-kwargs",
            f"port={port}",
            "--duration",
            str(seconds),
            "--log",
            str(log),
        ],
        stdout=subprocess.PIPE,
        text=True,
        cwd=REPO,
    )
    emu.stdout.readline()
    time.sleep(0.5)  # the address claim
    helpers = [subprocess.Popen([sys.executable, "-c", DRIVER.format(group=GROUP), str(port), str(seconds)])]
    flood = None
    if rate:
        flood = subprocess.Popen(
            [sys.executable, "-c", FLOOD.format(group=GROUP), str(port), str(seconds), str(rate)],
            stdout=subprocess.PIPE,
            text=True,
        )
    out = emu.communicate(timeout=seconds + 120)[0]
    flooded = int(flood.communicate()[0]) if flood else 0
    for h in helpers:
        h.wait()
    m = SUMMARY.search(out)
    if m is None:
        raise SystemExit(f"no summary from the emulator:\n{out}")
    key = j1939.pgn_key(dbc.load().get_message_by_name("CHAMBER_PRESSURES").frame_id)
    counters = np.array(
        [
            msg.data[6] & 0xF
            for msg in can.CanutilsLogReader(log)
            if msg.is_extended_id and j1939.pgn_key(msg.arbitration_id) == key
        ]
    )
    return {
        "ticks": int(m[1]),
        "p50": float(m[2]),
        "p99": float(m[3]),
        "max": float(m[4]),
        "overruns": int(m[5]),
        "received": int(m[7]),
        "flooded": flooded,
        "missed": int(np.sum((np.diff(counters) - 1) % 16)),
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--pairs", type=int, default=3)
    ap.add_argument("--seconds", type=float, default=30.0)
    ap.add_argument("--rate", type=int, default=5000)
    args = ap.parse_args()
    rows: dict[str, list[dict]] = {"quiet": [], "flood": []}
    for k in range(args.pairs):
        for label in ("quiet", "flood") if k % 2 == 0 else ("flood", "quiet"):  # alternate the order
            r = one_run(args.seconds, args.rate if label == "flood" else None)
            rows[label].append(r)
            print(
                f"pair {k + 1} {label:5}: period deviation p50 {r['p50']:.3f} ms, p99 {r['p99']:.3f} ms, "
                f"max {r['max']:.3f} ms; {r['overruns']} overruns; {r['missed']} missed; "
                f"{r['received']} frames received ({r['flooded']} flooded)",
                flush=True,
            )
    print(f"\n{args.pairs} alternating pairs of {args.seconds:g} s runs, flood {args.rate} frames/s")
    for label, runs in rows.items():
        p99 = [r["p99"] for r in runs]
        listed = ", ".join(f"{x:.3f}" for x in p99)
        print(
            f"{label:5}: p99 median {np.median(p99):.3f} ms (runs {listed}); "
            f"max {max(r['max'] for r in runs):.3f} ms; "
            f"missed {sum(r['missed'] for r in runs)}"
        )
    ratio = np.median([f["p99"] / q["p99"] for f, q in zip(rows["flood"], rows["quiet"], strict=True)])
    print(f"flood / quiet p99, median of the pairs: {ratio:.2f}")


if __name__ == "__main__":
    main()
