"""Live benchmark: CHAMBER_PRESSURES arrival timing at a separate receiving process, on udp_multicast.

In one run, on one udp_multicast group and port of its own:
  - ``emulator run`` (default options) for the duration,
  - a demand driver sending BRAKE_DEMAND every 10 ms (full and partial applications, so the
    integrator meets its transients),
  - python-can's thread-based ``send_periodic`` of a static 10 ms frame, for comparison,
  - a receiver that only receives and timestamps.
Prints period deviation |period - 10 ms| p50/p99/p99.9/max and missed frames for both senders, at
the receiver (when recv() returned each frame) and at its socket (the kernel's stamps, as candump's);
then the phase of send_periodic's and the driver's frames after the emulator's in each period, and
each frame's lag from the socket to the receiver, split by the CPU the receiver took it on (the
emulator's own or another: a receiver queued behind the emulator waits for it to sleep).
Goals for the emulator: p99 <= 1 ms, max <= 2 ms, 0 missed (over 10 minutes: --seconds 600).

All senders keep absolute deadlines of one clock, so their phases stay as they started for the whole
run, and the comparison with send_periodic depends on them: its frames fare well in a quiet part of
the period and badly just after the emulator's. ``--periodic-phase-ms`` starts send_periodic at a
chosen phase after the emulator's frames, to compare them on the same footing, and
``--driver-phase-ms`` puts the demand driver's work (~0.3 ms a period) where it falls on neither.

Both senders are counted over the same window: from the moment both helpers run (each sends a
marker frame). Until session 13 the emulator's frames were counted from the receiver's start, so
that the helpers' own start-up (two Python processes importing numpy and cantools) fell on them
alone; the run prints that figure too.

    python benchmarks/bench_live.py [--seconds 60] [--periodic-phase-ms 5 --driver-phase-ms 2.5]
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
MARKER_ID = STATIC_ID + 1  # sent once send_periodic's task runs (on its phase, if phased)
DRIVER_MARKER_ID = STATIC_ID + 2  # sent by the demand driver as it starts driving (on its phase, if phased)
PHASE_TRIES = 20
PHASE_TOLERANCE_MS = 0.2
PERIOD_S = 0.01
REPO = Path(__file__).resolve().parents[1]
EMU = ["-m", "emulator"]  # how to start the emulator
PEDAL = "0:0,0.5:0,0.7:100,2.5:100,2.7:0,4:0,4.3:45,6:45,6.2:0,8:0"  # repeated every 8 s


def _bus(port: int):
    import can

    return can.Bus(interface="udp_multicast", channel=GROUP, port=port)


def receiver(port: int, seconds: float, cpu: int | None = None) -> None:
    """Stamp every frame of both senders; the figures count from the moment both helpers run (their
    markers), so that both senders are measured over the same window. Frames before it are kept apart:
    the helpers' start-up (two Python processes importing numpy) falls on the emulator's frames only."""
    from emulator.bus import dbc

    if cpu is not None:
        os.sched_setaffinity(0, {cpu})

    db = dbc.load()
    chamber_id = db.get_message_by_name("CHAMBER_PRESSURES").frame_id
    demand_id = db.get_message_by_name("BRAKE_DEMAND").frame_id
    bus = _bus(port)
    # Two stamps of each frame: when recv() returned it to this process (its wake-up, what an EBS's
    # loop sees) and when the kernel queued it on the socket (SO_TIMESTAMPNS, as candump stamps).
    on_cpu = ctypes.CDLL(None).sched_getcpu  # the CPU this receiver took each frame on (glibc)
    names = (
        "chamber",
        "counter",
        "static",
        "chamber_k",
        "static_k",
        "chamber_lag",
        "static_lag",
        "chamber_cpu",
        "static_cpu",
        "demand_k",
        "chamber_before",
    )
    arrivals: dict[str, list] = {name: [] for name in names}
    waiting = {MARKER_ID, DRIVER_MARKER_ID}
    print("ready", flush=True)  # the helpers start now, and their markers find this bus listening
    end = time.perf_counter() + seconds
    while (left := end - time.perf_counter()) > 0:
        msg = bus.recv(timeout=min(left, 0.5))
        if msg is None:
            continue
        now, wall = time.perf_counter(), time.time()
        if waiting:
            waiting.discard(msg.arbitration_id)
            if msg.arbitration_id == chamber_id:
                arrivals["chamber_before"].append(now)
            continue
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
        elif msg.arbitration_id == demand_id:
            arrivals["demand_k"].append(msg.timestamp)
    if waiting:
        missing = ", ".join(f"{i:08X}" for i in sorted(waiting))
        raise SystemExit(f"receiver: no marker {missing} within the run")
    bus.shutdown()
    print(json.dumps(arrivals))


def driver(port: int, seconds: float, phase_ms: float | None = None) -> None:
    """The demand driver; with ``phase_ms``, its period starts that long after the emulator's frames
    (it computes each demand first, about 0.3 ms here, then sends it)."""
    import can

    from emulator.bus import dbc
    from emulator.bus.tester import DemandSender, drive
    from emulator.inputs import profile

    prof = profile.parse(PEDAL, option="bench", low=0, high=100, unit="%")
    bus = _bus(port)
    db = dbc.load()
    sender = DemandSender(db)
    if phase_ms is not None:
        _at_phase(bus, db.get_message_by_name("CHAMBER_PRESSURES").frame_id, phase_ms, "driver")
    bus.send(can.Message(arbitration_id=DRIVER_MARKER_ID, is_extended_id=True, data=bytes(8)))
    drive(bus, sender, seconds, lambda t: prof.at(t % prof.times[-1]))
    bus.shutdown()


#: A wait for a phase that ends later than this after its moment is tried again a period on.
PHASE_WAKE_S = 50e-6


def _at_phase(bus, chamber_id: int, phase_ms: float, who: str) -> None:
    """Return ``phase_ms`` after one of the CHAMBER_PRESSURES frames this bus receives (on the grid of
    their kernel stamps), within PHASE_WAKE_S: a process woken later tries again at a later period."""
    end = time.monotonic() + 5.0
    while (msg := bus.recv(timeout=max(0.0, end - time.monotonic()))) is not None:
        if msg.arbitration_id == chamber_id:
            break
    if msg is None:
        raise SystemExit(f"{who}: no CHAMBER_PRESSURES frame to take the phase from within 5 s")
    for _ in range(PHASE_TRIES):
        # whole periods after that frame (at least 20 ms ahead), then the phase
        periods = np.ceil((time.time() + 0.02 - msg.timestamp) / PERIOD_S)
        start = msg.timestamp + periods * PERIOD_S + phase_ms / 1e3
        time.sleep(max(0.0, start - time.time() - 0.002))
        while time.time() < start:
            pass
        if time.time() - start <= PHASE_WAKE_S:
            return
    raise SystemExit(f"{who}: woken too late for the phase {phase_ms} ms in {PHASE_TRIES} tries")


def _start_at(bus, frame, chamber_id: int, phase_ms: float):
    """send_periodic of ``frame``, started so that its first frame goes out ``phase_ms`` after one of the
    CHAMBER_PRESSURES frames this bus receives (by their kernel stamps)."""
    _at_phase(bus, chamber_id, phase_ms, "periodic")
    return bus.send_periodic(frame, PERIOD_S)


def _own_phase(bus, chamber_id: int, frame_id: int, seconds: float) -> float:
    """The phase [ms] of this bus's own frames ``frame_id`` (their echoes) after CHAMBER_PRESSURES."""
    stamps: dict[int, list[float]] = {chamber_id: [], frame_id: []}
    end = time.monotonic() + seconds
    while (left := end - time.monotonic()) > 0:
        msg = bus.recv(timeout=left)
        if msg is not None and msg.arbitration_id in stamps:
            stamps[msg.arbitration_id].append(msg.timestamp)
    return phase_ms(stamps[frame_id], stamps[chamber_id])


def periodic(port: int, seconds: float, phase_ms: float | None = None) -> None:
    """python-can's send_periodic of a static frame every 10 ms for ``seconds``.

    With ``phase_ms``, its frames go out that long after the emulator's CHAMBER_PRESSURES in every period
    (the task keeps absolute deadlines from its first frame), rather than wherever this process happened
    to start it. A task's first frame leaves 0.6 ms or more after it was asked for (its thread's start),
    so each try is checked on the task's own frames (their echoes) and, if more than PHASE_TOLERANCE_MS
    off, stopped and tried again that much earlier. While it tries, this process is pinned to the lowest
    CPU, away from the emulator's (a thread started while the emulator spins or computes on its CPU
    starts later still); the task that kept its phase is then let run on any CPU again, as an unphased
    one does. Once the task runs, a MARKER_ID frame tells the receiver (phased or not)."""
    import can

    frame = can.Message(arbitration_id=STATIC_ID, is_extended_id=True, data=bytes(8))
    if phase_ms is None:
        bus = _bus(port)
        task = bus.send_periodic(frame, PERIOD_S)
    else:
        from emulator.bus import dbc

        cpus = os.sched_getaffinity(0)
        os.sched_setaffinity(0, {min(cpus)})
        chamber_id = dbc.load().get_message_by_name("CHAMBER_PRESSURES").frame_id
        bus = _bus(port)
        period_ms = PERIOD_S * 1e3
        asked = phase_ms
        for _ in range(PHASE_TRIES):
            task = _start_at(bus, frame, chamber_id, asked)
            got = _own_phase(bus, chamber_id, STATIC_ID, 0.2)
            off = (got - phase_ms + period_ms / 2) % period_ms - period_ms / 2
            if abs(off) <= PHASE_TOLERANCE_MS:
                break
            task.stop()
            asked = (asked - off) % period_ms  # ask that much earlier next time
            time.sleep(2 * PERIOD_S)  # its thread ends at its next deadline
        else:
            raise SystemExit(
                f"periodic: no send_periodic task within {PHASE_TOLERANCE_MS} ms of the phase "
                f"{phase_ms} ms in {PHASE_TRIES} tries"
            )
        os.sched_setaffinity(task.thread.native_id, cpus)  # on its phase: free to run anywhere again
    bus.send(can.Message(arbitration_id=MARKER_ID, is_extended_id=True, data=bytes(8)))
    time.sleep(seconds)
    task.stop()
    bus.shutdown()


def phase_ms(t: list[float], ref: list[float], period_s: float = PERIOD_S) -> float:
    """Where the frames stamped ``t`` fall in the period after those stamped ``ref`` [ms, 0 to the
    period]: the circular mean of their offsets. Senders on absolute deadlines of one clock keep their
    phase for a whole run, so it is set by when each started; at a receiver that takes frames one at a
    time, a sender whose frames come just after another's wait behind them in every period."""
    if not t or not ref:
        return float("nan")
    angle = 2 * np.pi * ((np.asarray(t) - ref[0]) % period_s) / period_s
    mean = np.angle(np.mean(np.exp(1j * angle)))
    return float((mean % (2 * np.pi)) / (2 * np.pi) * period_s * 1e3)


def _figures(t: list[float]) -> tuple[float, float, float, float]:
    """Period deviation |period - 10 ms| [ms]: p50, p99, p99.9 and max."""
    dev = np.abs(np.diff(np.asarray(t)) - PERIOD_S) * 1e3
    return (
        float(np.median(dev)),
        float(np.percentile(dev, 99)),
        float(np.percentile(dev, 99.9)),
        float(dev.max()),
    )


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
    ap.add_argument(
        "--yield-us", type=int, metavar="US", help="the emulator's --yield-us (default: its own default)"
    )
    ap.add_argument(
        "--lead-us", type=int, metavar="US", help="the emulator's --compute-lead-us (default: none)"
    )
    ap.add_argument(
        "--spin-us", type=int, metavar="US", help="the emulator's --spin-us (default: its own default)"
    )
    ap.add_argument(
        "--emu",
        action="append",
        default=[],
        metavar="ARG",
        help="one more argument of `emulator run` (repeat: --emu=--rt-priority --emu=none)",
    )
    ap.add_argument(
        "--soak",
        type=float,
        metavar="S",
        help="a soak run of S seconds: also samples the emulator's RSS every 10 s",
    )
    ap.add_argument(
        "--receiver-cpu",
        type=int,
        metavar="N",
        help="pin the receiver to CPU N (the emulator pins itself to the highest)",
    )
    ap.add_argument(
        "--periodic-phase-ms",
        type=float,
        metavar="MS",
        help="start send_periodic MS after a CHAMBER_PRESSURES frame, so that its frames keep "
        "that phase to the emulator's (default: wherever its process starts; the run prints "
        "the phase it got)",
    )
    ap.add_argument(
        "--driver-phase-ms",
        type=float,
        metavar="MS",
        help="start the demand driver's period MS after a CHAMBER_PRESSURES frame (default: "
        "wherever it starts); its ~0.3 ms of work a period falls there",
    )
    ap.add_argument(
        "--dump",
        type=Path,
        metavar="JSON",
        help="write every stamp the receiver took, and the pid of each process, to JSON "
        "(for benchmarks/trace_receiver.py)",
    )
    ap.add_argument("--role", choices=("receiver", "driver", "periodic"), help=argparse.SUPPRESS)
    ap.add_argument("--port", type=int, help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.role:
        if args.role == "receiver":
            receiver(args.port, args.seconds, args.receiver_cpu)
        elif args.role == "periodic":
            periodic(args.port, args.seconds, args.periodic_phase_ms)
        else:
            driver(args.port, args.seconds, args.driver_phase_ms)
        return
    if args.soak:
        args.seconds = args.soak
    port = random.randint(40000, 59999)
    me = [sys.executable, __file__, "--port", str(port)]
    extra = [] if args.yield_us is None else ["--yield-us", str(args.yield_us)]
    extra += [] if args.lead_us is None else ["--compute-lead-us", str(args.lead_us)]
    extra += [] if args.spin_us is None else ["--spin-us", str(args.spin_us)]
    extra += args.emu
    emu = subprocess.Popen(
        [
            sys.executable,
            *EMU,
            "run",
            "--interface",
            "udp_multicast",
            "--channel",
            GROUP,
            "--bus-kwargs",
            f"port={port}",
            *extra,
        ],
        stdout=subprocess.PIPE,
        text=True,
        cwd=REPO,
    )
    print(emu.stdout.readline().strip())  # compiled and on the bus
    rss: list[tuple[float, float]] = []
    sampler = threading.Thread(target=_sample_rss, args=(emu, rss), daemon=True)
    sampler.start()
    margin = 1.0
    pin = [] if args.receiver_cpu is None else ["--receiver-cpu", str(args.receiver_cpu)]
    phase = [] if args.periodic_phase_ms is None else ["--periodic-phase-ms", str(args.periodic_phase_ms)]
    rx = subprocess.Popen(
        [*me, "--role", "receiver", "--seconds", str(args.seconds + margin), *pin],
        stdout=subprocess.PIPE,
        text=True,
    )
    if rx.stdout.readline().strip() != "ready":
        raise SystemExit("the receiver did not start")
    driver_phase = [] if args.driver_phase_ms is None else ["--driver-phase-ms", str(args.driver_phase_ms)]
    helpers = [
        subprocess.Popen([*me, "--role", "driver", "--seconds", str(args.seconds), *driver_phase]),
        subprocess.Popen([*me, "--role", "periodic", "--seconds", str(args.seconds), *phase]),
    ]
    arrivals = json.loads(rx.communicate()[0])
    for h in helpers:
        h.wait()
    if args.dump:
        roles = dict(
            zip(
                (emu.pid, rx.pid, *(h.pid for h in helpers), os.getpid()),
                ("emulator", "receiver", "driver", "periodic", "bench"),
                strict=True,
            )
        )
        args.dump.write_text(json.dumps({**arrivals, "roles": roles}))
    emu.send_signal(2)
    emu_out = emu.communicate(timeout=30)[0].strip().splitlines()
    chamber, static = arrivals["chamber"], arrivals["static"]
    counters = np.asarray(arrivals["counter"])
    missed_chamber = int(np.sum((np.diff(counters) - 1) % 16))
    expected_static = round((static[-1] - static[0]) / PERIOD_S) + 1 if static else 0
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
        print(
            f"emulator RSS: {r0:.1f} MB after {t0:.0f} s, {r1:.1f} MB after {t1:.0f} s "
            f"({slope:+.2f} MB/hour, {len(rss)} samples)"
        )
    ok = e[1] <= 1.0 and e[3] <= 2.0 and missed_chamber == 0
    print(f"emulator p99 / send_periodic p99 at the receiver: {e[1] / s[1]:.2f}")
    before = arrivals["chamber_before"]
    if before:  # what this bench counted before session 13: from the receiver's start
        b = _figures(before + chamber)
        print(
            f"  counted from the receiver's start instead, with the {len(before)} CHAMBER_PRESSURES frames "
            f"taken while the helpers started: emulator p99 {b[1]:.3f} ms, max {b[3]:.3f} ms, "
            f"ratio {b[1] / s[1]:.2f}"
        )
    ek, sk = _figures(arrivals["chamber_k"]), _figures(arrivals["static_k"])
    print(
        f"at the receiver's socket (kernel stamps, as candump's): emulator p50 {ek[0]:.3f} ms, p99 "
        f"{ek[1]:.3f} ms, max {ek[3]:.3f} ms; send_periodic p50 {sk[0]:.3f} ms, p99 {sk[1]:.3f} ms, "
        f"max {sk[3]:.3f} ms; ratio of the p99s {ek[1] / sk[1]:.2f}"
    )
    print(
        f"phase at the socket, after CHAMBER_PRESSURES in each 10 ms period: send_periodic "
        f"{phase_ms(arrivals['static_k'], arrivals['chamber_k']):.2f} ms, the demand driver "
        f"{phase_ms(arrivals['demand_k'], arrivals['chamber_k']):.2f} ms"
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
                print(
                    f"  {who}'s frames taken {label}: {len(late)}, lag p99 {p99:.3f} ms, "
                    f"{int(np.sum(late > 0.5))} later than 0.5 ms"
                )
    print(f"goals (p99 <= 1 ms, max <= 2 ms, 0 missed): {'met' if ok else 'NOT met'}")


if __name__ == "__main__":
    main()
