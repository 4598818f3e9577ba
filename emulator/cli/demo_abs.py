"""``emulator demo --abs``: a full stop with the reference ABS closing the loop over the bus.

Three parties on one bus, as on a test bench: the ECU (the real-time loop),
the reference ABS (:mod:`emulator.testers.abs_client`: WHEEL_SPEEDS in,
VALVE_COMMANDS out) and a driver that brakes fully and watches. The ECU
computes each frame just before its deadline (``--compute-lead-us``), so the
ABS's answers act over the next frame: one frame of latency, as offline.
"""

from __future__ import annotations

import argparse
import sys
import threading
import time
from pathlib import Path

import can

from emulator.bus import dbc
from emulator.bus.tester import WHEELS, DemandSender, decode, drive
from emulator.cli.bus_args import BusError
from emulator.cli.demo import buses, candump, locked
from emulator.cli.run import ecu_from_namespace, ecu_options
from emulator.output.buslog import BusLog
from emulator.runner.realtime import RealTimeLoop
from emulator.testers.abs import BACKUP, DUMP, HOLD, INLET, PASS
from emulator.testers.abs_client import AbsClient

#: The demo's stop, unless the vehicle options say otherwise: the unloaded truck, whose rear axle locks
#: on a wet road without ABS.
VEHICLE, ROAD, V0_KMH = "truck-4x2-unloaded", "wet", 80.0
BRAKE_AT_S = 0.5
MAX_S = 15.0
AFTER_STOP_S = 0.5
#: Compute each frame this long before its deadline (the ABS answers within the rest of the period).
LEAD_US = 3000
TRACE_EVERY_S = 0.25
#: The threads share the GIL: switch often, so that the ABS answers within the frame.
SWITCH_INTERVAL_S = 0.0005
VALVE_NAMES = {PASS: "pass", HOLD: "hold", BACKUP | INLET: "apply", DUMP: "dump"}


def run_abs_demo(args: argparse.Namespace) -> int:
    if args.road is None and args.road_left is None and args.road_right is None:
        args.road = ROAD
    if args.v0_kmh is None:
        args.v0_kmh = V0_KMH
    if args.vehicle is None:
        args.vehicle = VEHICLE
    if not args.v0_kmh > 0:
        raise ValueError(f"--v0-kmh {args.v0_kmh:g}: the ABS demo needs a moving vehicle")
    ecu = ecu_from_namespace(args)
    db = dbc.load(args.dbc)
    try:
        (ecu_bus, abs_bus, driver_bus), where, label = buses(args, 3)
    except (OSError, can.CanError) as exc:
        raise BusError(f"cannot open a bus for the demo: {exc}") from None
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    log_path, png = out / "demo_abs.log", out / "demo_abs.png"
    logger = BusLog(log_path, channel=label, options=ecu_options(args))
    log, lock = locked(logger)
    previous_switch = sys.getswitchinterval()
    sys.setswitchinterval(SWITCH_INTERVAL_S)
    stop = threading.Event()
    loop = RealTimeLoop(ecu, ecu_bus, stop=stop, on_frame=log, spin_ns=0, lead_ns=LEAD_US * 1000)
    box: dict = {}
    worker = threading.Thread(target=lambda: box.setdefault("stats", loop.run()), daemon=True)
    client = AbsClient(abs_bus, db)
    abs_thread = threading.Thread(target=lambda: box.setdefault("abs", client.run(stop)), daemon=True)
    road = args.road or f"{args.road_left or 'dry'} left, {args.road_right or 'dry'} right"
    print(
        f"demo on {where}: the ECU ({args.vehicle} at {args.v0_kmh:g} km/h on {road}), the reference "
        f"ABS as a bus client, and a driver braking fully at {BRAKE_AT_S:g} s",
        flush=True,
    )
    rows: dict[str, list[float]] = {
        k: []
        for k in (
            "VehicleSpeed",
            "Distance",
            *(f"{p}{w}" for p in ("WheelSpeed", "Pressure", "Valves") for w in WHEELS),
        )
    }
    times: list[float] = []
    latest: dict[str, float] = {f"Valves{w}": 0 for w in WHEELS}
    state = {"stopped_at": None, "next_trace": BRAKE_AT_S, "t_brake": None}
    worker.start()
    abs_thread.start()
    try:
        while worker.is_alive() and ecu.frame == 0:  # compiled and sending
            time.sleep(0.01)

        def received(t: float, msg: can.Message) -> None:
            d = decode(db, msg)
            if d is None:
                return
            name, s = d
            if name in ("WHEEL_SPEEDS", "CHAMBER_PRESSURES", "VALVE_COMMANDS"):
                latest.update(
                    {k: v for k, v in s.items() if k.startswith(("WheelSpeed", "Pressure", "Valves"))}
                )
            if name == "WHEEL_SPEEDS" and t >= state["next_trace"] and state["stopped_at"] is None:
                state["next_trace"] += TRACE_EVERY_S
                print(candump(msg, label, _trace_line(latest)), flush=True)
            if name != "EMULATOR_TRUTH" or t < BRAKE_AT_S:
                return
            times.append(t - BRAKE_AT_S)
            for k in rows:
                rows[k].append(float(s[k]) if k in s else float(latest.get(k, 0.0)))
            if s["Stopped"] == 1 and state["stopped_at"] is None:
                state["stopped_at"] = t
                state["distance"] = s["Distance"]

        def done() -> bool:
            return (
                state["stopped_at"] is not None and time.monotonic() - t0 > state["stopped_at"] + AFTER_STOP_S
            )

        t0 = time.monotonic()
        drive(
            driver_bus,
            DemandSender(db),
            MAX_S,
            lambda t: 100.0 if t >= BRAKE_AT_S else 0.0,
            on_receive=received,
            until=done,
        )
    finally:
        stop.set()
        worker.join(10)
        abs_thread.join(10)
        sys.setswitchinterval(previous_switch)
        with lock:
            logger.close()
        for bus in (ecu_bus, abs_bus, driver_bus):
            bus.shutdown()
    stats = box.get("stats")
    if stats is not None:
        print("ECU: " + stats.summary())
    if "abs" in box:
        print("ABS: " + box["abs"].summary())
    if state["stopped_at"] is None:
        print(f"not stopped within {MAX_S:g} s")
    else:
        start = rows["Distance"][0] if rows["Distance"] else 0.0
        print(
            f"stopped {state['stopped_at'] - BRAKE_AT_S:.2f} s after braking, in "
            f"{state['distance'] - start:.2f} m (EMULATOR_TRUTH)"
        )
    from emulator.output import plot  # matplotlib: imported only when a figure is made

    plot.write_abs_trace(
        times, rows, png, f"ABS stop on {where}: {args.v0_kmh:g} km/h, {road}, as the bus carried it"
    )
    print(f"wrote {log_path} (candump -L format) and {png}")
    return 0


def _trace_line(latest: dict[str, float]) -> str:
    speeds = " ".join(f"{w} {latest.get(f'WheelSpeed{w}', 0.0):5.1f}" for w in WHEELS)
    valves = " ".join(
        f"{w} {VALVE_NAMES.get(int(latest[f'Valves{w}']), int(latest[f'Valves{w}'])):4}" for w in WHEELS
    )
    kpa = " ".join(f"{w} {latest.get(f'Pressure{w}', 0.0):5.1f}" for w in WHEELS)
    return f"WHEEL_SPEEDS km/h {speeds} | valves {valves} | kPa {kpa}"
