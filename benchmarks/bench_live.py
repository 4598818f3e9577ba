"""Live benchmark: CHAMBER_PRESSURES arrival timing at a separate receiving process, on udp_multicast.

In one run, on one udp_multicast group and port of its own:
  - ``emulator run`` (default options) for the duration,
  - a demand driver sending BRAKE_DEMAND every 10 ms (full and partial applications, so the
    integrator meets its transients),
  - python-can's thread-based ``send_periodic`` of a static 10 ms frame, for comparison,
  - a receiver that only receives and timestamps.
Prints period deviation |period - 10 ms| p50/p99/p99.9/max and missed frames for both senders, at
the receiver (when recv() returned each frame) and at its socket (the kernel's stamps, as candump's);
then each frame's lag from the one to the other, split by the CPU the receiver took it on (the
emulator's own or another: a receiver queued behind the emulator waits for it to sleep).
Goals for the emulator: p99 <= 1 ms, max <= 2 ms, 0 missed (over 10 minutes: --seconds 600).

    python benchmarks/bench_live.py [--seconds 60]
"""

from __future__ import annotations

import argparse
import ctypes
import json
import os
import random
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np

GROUP = "239.74.163.2"
STATIC_ID = 0x18FF9980  # not in the DBC: python-can's cyclic task's frame
REPO = Path(__file__).resolve().parents[1]
EMU = ["-m", "emulator"]  # how to start the emulator
PEDAL = "0:0,0.5:0,0.7:100,2.5:100,2.7:0,4:0,4.3:45,6:45,6.2:0,8:0"  # repeated every 8 s


def _bus(port: int):
    import can

    return can.Bus(interface="udp_multicast", channel=GROUP, port=port)


def receiver(port: int, seconds: float, cpu: int | None = None) -> None:
    from emulator.bus import dbc

    if cpu is not None:
        os.sched_setaffinity(0, {cpu})

    db = dbc.load()
    chamber_id = db.get_message_by_name("CHAMBER_PRESSURES").frame_id
    bus = _bus(port)
    # Two stamps of each frame: when recv() returned it to this process (its wake-up, what an EBS's
    # loop sees) and when the kernel queued it on the socket (SO_TIMESTAMPNS, as candump stamps).
    on_cpu = ctypes.CDLL(None).sched_getcpu  # the CPU this receiver took each frame on (glibc)
    names = ("chamber", "counter", "static", "chamber_k", "static_k", "chamber_lag", "static_lag",
             "chamber_cpu", "static_cpu")  # fmt: skip
    arrivals: dict[str, list] = {name: [] for name in names}
    end = time.perf_counter() + seconds
    while (left := end - time.perf_counter()) > 0:
        msg = bus.recv(timeout=min(left, 0.5))
        if msg is None:
            continue
        now, wall = time.perf_counter(), time.time()
        if msg.arbitration_id == chamber_id:
            arrivals["chamber"].append(now)
            arrivals["chamber_k"].append(msg.timestamp)
            arrivals["chamber_lag"].append(wall - msg.timestamp)
            arrivals["chamber_cpu"].append(on_cpu())
            arrivals["counter"].append(msg.data[6] & 0x0F)
        elif msg.arbitration_id == STATIC_ID:
            arrivals["static"].append(now)
            arrivals["static_k"].append(msg.timestamp)
            arrivals["static_lag"].append(wall - msg.timestamp)
            arrivals["static_cpu"].append(on_cpu())
    bus.shutdown()
    print(json.dumps(arrivals))


def driver(port: int, seconds: float) -> None:
    from emulator.bus import dbc
    from emulator.bus.tester import DemandSender, drive
    from emulator.inputs import profile

    prof = profile.parse(PEDAL, option="bench", low=0, high=100, unit="%")
    bus = _bus(port)
    drive(bus, DemandSender(dbc.load()), seconds, lambda t: prof.at(t % prof.times[-1]))
    bus.shutdown()


def periodic(port: int, seconds: float) -> None:
    import can

    bus = _bus(port)
    task = bus.send_periodic(can.Message(arbitration_id=STATIC_ID, is_extended_id=True, data=bytes(8)), 0.01)
    time.sleep(seconds)
    task.stop()
    bus.shutdown()


def _figures(t: list[float]) -> tuple[float, float, float, float]:
    """Period deviation |period - 10 ms| [ms]: p50, p99, p99.9 and max."""
    dev = np.abs(np.diff(np.asarray(t)) - 0.01) * 1e3
    return (float(np.median(dev)), float(np.percentile(dev, 99)), float(np.percentile(dev, 99.9)),
            float(dev.max()))  # fmt: skip


#: Seconds between two samples of the emulator's resident memory.
RSS_EVERY_S = 10.0


def _sample_rss(proc: subprocess.Popen, out: list[tuple[float, float]]) -> None:
    """(seconds since the start, VmRSS [MB]) of ``proc`` every RSS_EVERY_S until it ends."""
    t0 = time.monotonic()
    status = Path(f"/proc/{proc.pid}/status")
    while proc.poll() is None:
        time.sleep(RSS_EVERY_S)
        try:
            line = next(x for x in status.read_text().splitlines() if x.startswith("VmRSS:"))
        except (OSError, StopIteration):
            return
        out.append((time.monotonic() - t0, int(line.split()[1]) / 1024))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=60.0)
    ap.add_argument("--yield-us", type=int, metavar="US",
                    help="the emulator's --yield-us (default: its own default)")  # fmt: skip
    ap.add_argument("--lead-us", type=int, metavar="US",
                    help="the emulator's --compute-lead-us (default: none)")  # fmt: skip
    ap.add_argument("--spin-us", type=int, metavar="US",
                    help="the emulator's --spin-us (default: its own default)")  # fmt: skip
    ap.add_argument(
        "--emu",
        action="append",
        default=[],
        metavar="ARG",
        help="one more argument of `emulator run` (repeat: --emu=--rt-priority --emu=none)",
    )
    ap.add_argument("--soak", type=float, metavar="S",
                    help="a soak run of S seconds: also samples the emulator's RSS every 10 s")  # fmt: skip
    ap.add_argument("--receiver-cpu", type=int, metavar="N",
                    help="pin the receiver to CPU N (the emulator pins itself to the highest)")  # fmt: skip
    ap.add_argument("--role", choices=("receiver", "driver", "periodic"), help=argparse.SUPPRESS)
    ap.add_argument("--port", type=int, help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.role:
        if args.role == "receiver":
            receiver(args.port, args.seconds, args.receiver_cpu)
        else:
            {"driver": driver, "periodic": periodic}[args.role](args.port, args.seconds)
        return
    if args.soak:
        args.seconds = args.soak
    port = random.randint(40000, 59999)
    me = [sys.executable, __file__, "--port", str(port)]
    extra = [] if args.yield_us is None else ["--yield-us", str(args.yield_us)]
    extra += [] if args.lead_us is None else ["--compute-lead-us", str(args.lead_us)]
    extra += [] if args.spin_us is None else ["--spin-us", str(args.spin_us)]
    extra += args.emu
    emu = subprocess.Popen([sys.executable, *EMU, "run", "--interface", "udp_multicast",
                            "--channel", GROUP, "--bus-kwargs", f"port={port}", *extra],
                           stdout=subprocess.PIPE, text=True, cwd=REPO)  # fmt: skip
    print(emu.stdout.readline().strip())  # compiled and on the bus
    rss: list[tuple[float, float]] = []
    sampler = threading.Thread(target=_sample_rss, args=(emu, rss), daemon=True)
    sampler.start()
    margin = 1.0
    pin = [] if args.receiver_cpu is None else ["--receiver-cpu", str(args.receiver_cpu)]
    rx = subprocess.Popen([*me, "--role", "receiver", "--seconds", str(args.seconds + margin), *pin],
                          stdout=subprocess.PIPE, text=True)  # fmt: skip
    time.sleep(0.3)
    helpers = [subprocess.Popen([*me, "--role", role, "--seconds", str(args.seconds)]) for role in
               ("driver", "periodic")]  # fmt: skip
    arrivals = json.loads(rx.communicate()[0])
    for h in helpers:
        h.wait()
    emu.send_signal(2)
    emu_out = emu.communicate(timeout=30)[0].strip().splitlines()
    chamber, static = arrivals["chamber"], arrivals["static"]
    counters = np.asarray(arrivals["counter"])
    missed_chamber = int(np.sum((np.diff(counters) - 1) % 16))
    expected_static = round((static[-1] - static[0]) / 0.01) + 1 if static else 0
    e, s = _figures(chamber), _figures(static)
    print(f"live run of {args.seconds:g} s on udp_multicast, receiver in its own process")
    print(
        f"emulator CHAMBER_PRESSURES:   {len(chamber)} frames, period deviation p50 {e[0]:.3f} ms, "
        f"p99 {e[1]:.3f} ms, p99.9 {e[2]:.3f} ms, max {e[3]:.3f} ms; missed {missed_chamber}"
    )
    print(
        f"python-can send_periodic:     {len(static)} frames, period deviation p50 {s[0]:.3f} ms, "
        f"p99 {s[1]:.3f} ms, p99.9 {s[2]:.3f} ms, max {s[3]:.3f} ms; "
        f"missed {max(0, expected_static - len(static))}"
    )
    account = next((line for line in emu_out if " ticks; " in line), " ".join(emu_out))
    print("emulator's own account: " + account)
    if len(rss) >= 2:
        (t0, r0), (t1, r1) = rss[0], rss[-1]
        slope = (r1 - r0) / max(t1 - t0, 1e-9) * 3600
        print(f"emulator RSS: {r0:.1f} MB after {t0:.0f} s, {r1:.1f} MB after {t1:.0f} s "
              f"({slope:+.2f} MB/hour, {len(rss)} samples)")  # fmt: skip
    ok = e[1] <= 1.0 and e[3] <= 2.0 and missed_chamber == 0
    print(f"emulator p99 / send_periodic p99 at the receiver: {e[1] / s[1]:.2f}")
    ek, sk = _figures(arrivals["chamber_k"]), _figures(arrivals["static_k"])
    print(
        f"at the receiver's socket (kernel stamps, as candump's): emulator p50 {ek[0]:.3f} ms, p99 "
        f"{ek[1]:.3f} ms, max {ek[3]:.3f} ms; send_periodic p50 {sk[0]:.3f} ms, p99 {sk[1]:.3f} ms, "
        f"max {sk[3]:.3f} ms; ratio of the p99s {ek[1] / sk[1]:.2f}"
    )
    lag = {k: np.asarray(arrivals[f"{k}_lag"]) * 1e3 for k in ("chamber", "static")}
    print(
        "from the socket to the receiver (its wake-up and recv): emulator "
        + ", ".join(f"p{q:g} {np.percentile(lag['chamber'], q):.3f}" for q in (50, 99, 99.9))
        + " ms; send_periodic "
        + ", ".join(f"p{q:g} {np.percentile(lag['static'], q):.3f}" for q in (50, 99, 99.9))
        + " ms"
    )
    emu_cpu = max(os.sched_getaffinity(0))  # where `emulator run` pins itself by default (--cpu auto)
    for k, who in (("chamber", "emulator"), ("static", "send_periodic")):
        on = np.asarray(arrivals[f"{k}_cpu"]) == emu_cpu
        for label, sel in (("on the emulator's CPU", on), ("on another CPU", ~on)):
            late = lag[k][sel]
            if len(late):
                p99 = np.percentile(late, 99)
                print(f"  {who}'s frames taken {label}: {len(late)}, lag p99 {p99:.3f} ms, "
                      f"{int(np.sum(late > 0.5))} later than 0.5 ms")  # fmt: skip
    print(f"goals (p99 <= 1 ms, max <= 2 ms, 0 missed): {'met' if ok else 'NOT met'}")


if __name__ == "__main__":
    main()
