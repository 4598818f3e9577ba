"""Running a scenario on a bus in real time: the same file, ECU, faults and verdicts as offline.

The ECU runs in :class:`~emulator.runner.realtime.RealTimeLoop`. Unless the
demand is external (the EBS under test sends BRAKE_DEMAND), a tester thread
plays the scenario's timeline (or its candump frames) on a second handle of
the bus. The recording is in simulated time, as offline; frames received are
stamped with the tick they arrived in.

A scenario with ``valves:`` closes the loop over the bus: a timeline is sent
by the tester as VALVE_COMMANDS and PRESSURE_DEMAND beside the demand, and
``abs: reference`` runs the reference ABS as a bus client, in a process of
its own where the bus crosses processes (:class:`AbsProcess`), else in a
thread. The ECU then computes each frame :data:`LEAD_US` before its
deadline, so that the ABS's answer to a frame acts over the next one: one
frame of latency, as offline. The verdicts are the offline ones within the
tolerances of docs/scenarios.md (the bus quantises the wheel speeds; an
answer can miss its frame on a loaded machine).
"""

from __future__ import annotations

import multiprocessing
import threading
import time
from collections.abc import Callable
from typing import Protocol

import can

from emulator.bus import dbc
from emulator.bus.tester import CommandSender, DemandSender, drive
from emulator.runner.realtime import RealTimeLoop
from emulator.scenario import timeline
from emulator.scenario.runner import Result, TimelineSource, make_ecu, new_recording
from emulator.scenario.spec import Scenario
from emulator.scenario.verdicts import judge
from emulator.testers.abs_client import AbsClient

#: The compute lead of a closed-loop scenario [us] (emulator run --compute-lead-us).
LEAD_US = 3000


class AbsRunner(Protocol):
    """The reference ABS beside a live scenario: started before it, stopped after it."""

    def start(self) -> None: ...

    def stop(self) -> str:
        """Stop it; its summary."""
        ...


class AbsThread:
    """The reference ABS in a thread, on a handle of its own (a bus that does not cross processes)."""

    def __init__(self, bus: can.BusABC, db) -> None:
        self._bus, self._stop = bus, threading.Event()
        self._client = AbsClient(bus, db)
        self._thread = threading.Thread(target=self._client.run, args=(self._stop,), daemon=True)

    def start(self) -> None:
        self._thread.start()

    def stop(self) -> str:
        self._stop.set()
        self._thread.join(timeout=2.0)
        self._bus.shutdown()
        return self._client.stats.summary()


def _abs_child(open_bus: Callable[[], can.BusABC], dbc_path: str | None, ready, stop, out) -> None:
    bus = open_bus()
    try:
        client = AbsClient(bus, dbc.load(dbc_path))
        ready.set()
        out.put(client.run(stop).summary())
    finally:
        bus.shutdown()


class AbsProcess:
    """The reference ABS in a process of its own (``open_bus`` must be picklable and open a bus that
    crosses processes: socketcan, udp_multicast)."""

    def __init__(self, open_bus: Callable[[], can.BusABC], dbc_path: str | None = None) -> None:
        ctx = multiprocessing.get_context("spawn")  # not fork: the parent has threads and compiled code
        self._ready, self._stop, self._out = ctx.Event(), ctx.Event(), ctx.Queue()
        args = (open_bus, dbc_path, self._ready, self._stop, self._out)
        self._proc = ctx.Process(target=_abs_child, args=args, daemon=True)

    def start(self) -> None:
        self._proc.start()
        if not self._ready.wait(timeout=60.0):
            raise RuntimeError("the reference ABS process did not start within 60 s")

    def stop(self) -> str:
        self._stop.set()
        try:
            return self._out.get(timeout=10.0)
        finally:
            self._proc.join(timeout=5.0)


def _tester(scn: Scenario, bus: can.BusABC, db, stop: threading.Event) -> None:
    d = scn.demand
    if d.replay is not None:
        t0 = time.monotonic()
        for t, m in d.replay.frames:
            if stop.is_set() or t > scn.duration_s:
                return
            time.sleep(max(0.0, t0 + t - time.monotonic()))
            bus.send(can.Message(arbitration_id=m.arbitration_id, is_extended_id=True, data=bytes(m.data)))
        return
    frame_s = dbc.frame_ms(db) / 1e3
    n = round(scn.duration_s / frame_s) + 1
    pedal = d.pedal_per_frame(n)
    extra = None
    if scn.valves is not None and scn.valves.timeline is not None:  # the timeline, as an EBS would send it
        source, commands = TimelineSource(scn.valves.timeline, timeline.FRAME_S), CommandSender(db)

        def extra(t: float) -> list[can.Message]:
            bits, setpoints = source.at(min(n - 1, int(t / frame_s + 1e-9)))
            return [commands.valves(bits), commands.setpoints(setpoints)]

    drive(bus, DemandSender(db), scn.duration_s, lambda t: float(pedal[min(n - 1, int(t / frame_s + 1e-9))]),
          extra=extra)  # fmt: skip


def run_live(scn: Scenario, bus: can.BusABC, open_tester_bus: Callable[[], can.BusABC] | None, db,
             *, external: bool = False, on_log: Callable[[str], None] | None = None,
             abs_runner: AbsRunner | None = None) -> Result:  # fmt: skip
    """Run ``scn`` on ``bus`` for its duration; ``open_tester_bus`` gives the tester its own handle.
    A scenario with ``abs: reference`` needs ``abs_runner`` (:class:`AbsProcess`, :class:`AbsThread`)."""
    closed = scn.valves is not None
    if closed and scn.valves.abs and abs_runner is None:
        raise ValueError(f"{scn.file}: valves: abs: reference needs the reference ABS on the bus")
    ecu = make_ecu(scn, db)  # the modulators' commands come from the bus
    rec = new_recording(scn, ecu, db)

    lead_ns = LEAD_US * 1000 if closed else 0
    loop = RealTimeLoop(ecu, bus, scn.duration_s, on_frame=lambda m: rec.frames(ecu.t, [m]),
                        on_tick=rec.next_row, on_log=on_log, lead_ns=lead_ns)  # fmt: skip
    stop = threading.Event()
    tester = None
    if not external and scn.demand.form != "external":
        tester_bus = open_tester_bus() if open_tester_bus is not None else bus
        tester = threading.Thread(target=_tester, args=(scn, tester_bus, db, stop), daemon=True)
    runner = threading.Thread(target=loop.run, daemon=True)
    if closed and scn.valves.abs:
        abs_runner.start()  # listening before the first frame
    runner.start()
    while runner.is_alive() and ecu.frame == 0:  # the loop compiles (or loads) the model first
        time.sleep(0.001)
    t0 = time.perf_counter()
    if tester is not None:
        tester.start()
    runner.join()
    stop.set()
    if tester is not None:
        tester.join(timeout=2.0)
        if open_tester_bus is not None:
            tester_bus.shutdown()
    wall = time.perf_counter() - t0
    log = list(ecu.log)
    if closed and scn.valves.abs:
        log.append("reference ABS: " + abs_runner.stop())
        if on_log is not None:
            on_log(log[-1])
    return Result(scn, judge(scn, rec), wall, log, recording=rec)
