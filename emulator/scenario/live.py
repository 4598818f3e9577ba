"""Running a scenario on a bus in real time: the same file, ECU, faults and verdicts as offline.

The ECU runs in :class:`~emulator.runner.realtime.RealTimeLoop`. Unless the
demand is external (the EBS under test sends BRAKE_DEMAND), a tester thread
plays the scenario's timeline (or its candump frames) on a second handle of
the bus. The recording is in simulated time, as offline; frames received are
stamped with the tick they arrived in.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable

import can

from emulator.bus import dbc
from emulator.bus.tester import DemandSender, drive
from emulator.runner.realtime import RealTimeLoop
from emulator.scenario.runner import Result, make_ecu, new_recording
from emulator.scenario.spec import Scenario
from emulator.scenario.verdicts import judge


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
    drive(bus, DemandSender(db), scn.duration_s, lambda t: float(pedal[min(n - 1, int(t / frame_s + 1e-9))]))


def run_live(scn: Scenario, bus: can.BusABC, open_tester_bus: Callable[[], can.BusABC] | None, db,
             *, external: bool = False, on_log: Callable[[str], None] | None = None) -> Result:  # fmt: skip
    """Run ``scn`` on ``bus`` for its duration; ``open_tester_bus`` gives the tester its own handle."""
    if scn.valves is not None:
        raise ValueError(f"{scn.file}: valves: the modulators' commands are not on the bus yet "
                         "(VALVE_COMMANDS): run this scenario offline, without --live")  # fmt: skip
    ecu = make_ecu(scn, db)
    rec = new_recording(scn, ecu, db)

    loop = RealTimeLoop(ecu, bus, scn.duration_s, on_frame=lambda m: rec.frames(ecu.t, [m]),
                        on_tick=rec.next_row, on_log=on_log)  # fmt: skip
    stop = threading.Event()
    tester = None
    if not external and scn.demand.form != "external":
        tester_bus = open_tester_bus() if open_tester_bus is not None else bus
        tester = threading.Thread(target=_tester, args=(scn, tester_bus, db, stop), daemon=True)
    runner = threading.Thread(target=loop.run, daemon=True)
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
    return Result(scn, judge(scn, rec), wall, list(ecu.log), recording=rec)
