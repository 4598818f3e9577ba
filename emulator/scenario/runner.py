"""Running a scenario: offline in simulated time, through the same tick as the live ECU.

Offline, the scenario's tester puts a BRAKE_DEMAND frame (counter, CRC) in
front of every tick, or the recorded frames of a candump log at their times;
the ECU's frames go to the recording. Nothing reads a clock, so the same
file gives bit-identical traces and the same verdicts.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass

import can

from emulator.bus import dbc
from emulator.bus.demand import DemandConfig, Policy
from emulator.bus.sensors import WHEEL_SENSORS
from emulator.bus.tester import DemandSender
from emulator.bus.valve_inputs import HeldCommands
from emulator.faults.injector import Fault
from emulator.inputs.valve_timeline import ValveTimeline
from emulator.pipeline.tick import Ecu, build, frames_now, tick
from emulator.scenario import timeline
from emulator.scenario.record import FaultWindow, Recording
from emulator.scenario.spec import Scenario
from emulator.scenario.verdicts import Outcome, judge
from emulator.testers.abs import ReferenceAbs

#: Frames between two progress reports of :func:`run_offline`.
PROGRESS_FRAMES = 100


@dataclass
class Result(Outcome):
    """A scenario's outcome with its recording."""

    recording: Recording | None = None


class TimelineSource:
    """A scenario's valve timeline as the receive stage's valve source (frame n's inputs)."""

    def __init__(self, line: ValveTimeline, frame_s: float) -> None:
        self.line, self.frame_s = line, frame_s

    def at(self, n: int) -> tuple[tuple[int, ...], tuple[float | None, ...]]:
        row = self.line.rows(n, n + 1, self.frame_s)[0]
        bits = tuple(int(b) for b in row[:4])
        return bits, tuple(row[8 + j] / 1e3 if row[4 + j] else None for j in range(4))


def valve_source(scn: Scenario) -> HeldCommands | TimelineSource | None:
    """Where the scenario's modulator commands come from (the ABS sets a held one each frame)."""
    if scn.valves is None:
        return None
    if scn.valves.abs:
        return HeldCommands()
    return TimelineSource(scn.valves.timeline, timeline.FRAME_S)


def make_ecu(scn: Scenario, db, valves=None, faults: list[Fault] | None = None, **kwargs) -> Ecu:
    """The ECU of a scenario: its parameters, initial state, demand settings, faults (``faults``: these
    objects of ``scn.make_faults``, to move their windows; default fresh ones) and vehicle."""
    config = DemandConfig(timeout_ms=scn.demand.timeout_ms, policy=Policy(scn.demand.policy))
    faults = scn.make_faults(db) if faults is None else faults
    return build(
        scn.params,
        db,
        demand=config,
        drained=scn.drained,
        faults=faults,
        vehicle=scn.vehicle,
        valves=valves,
        **kwargs,
    )


def abs_step(ecu: Ecu, abs_: ReferenceAbs | None, held: HeldCommands | TimelineSource | None) -> None:
    """The reference ABS, a client: this frame's wheel-speed readings (after the sensor faults) set
    the next frame's commands, as over the bus."""
    if abs_ is None or not isinstance(held, HeldCommands):
        return
    r = ecu.readings
    held.bits = abs_.step(tuple(r.get(n, 0.0) for n in WHEEL_SENSORS))


def new_recording(scn: Scenario, ecu: Ecu, db) -> Recording:
    rec = Recording(
        ecu.integrator.frame_s, db, p_atm=scn.params.si("air.p_a"), vehicle=scn.vehicle is not None
    )
    rec.faults = [FaultWindow(f.id, f.kind, f.start_s, f.end_s) for f in scn.faults]
    return rec


def demand_frames(scn: Scenario, db, n_frames: int) -> Callable[[int], list[can.Message]]:
    """The BRAKE_DEMAND frames the offline tester sends in tick n (each made when its tick comes: a soak
    run's would not fit in memory made at once)."""
    d = scn.demand
    if d.form == "external":
        return lambda n: []
    if d.replay is not None:
        ticks = d.replay.ticks()
        return lambda n: ticks.get(n, [])
    pedal = d.pedal_per_frame(n_frames)
    sender = DemandSender(db)
    return lambda n: [sender.frame(float(pedal[n]))] if n < len(pedal) else []


def run_offline(scn: Scenario, db=None, progress: Callable[[int], None] | None = None) -> Result:
    """Run ``scn`` in simulated time; ``progress(k)`` is told of every k frames done."""
    db = db or dbc.load()
    source = valve_source(scn)
    ecu = make_ecu(scn, db, valves=source)
    abs_ = ReferenceAbs(ecu.integrator.frame_s) if scn.valves is not None and scn.valves.abs else None
    rec = new_recording(scn, ecu, db)
    n_frames = round(scn.duration_s / ecu.integrator.frame_s)
    feed = demand_frames(scn, db, n_frames)
    t0 = time.perf_counter()
    pending = frames_now(ecu)
    rec.row(ecu)
    rec.frames(0.0, pending)
    abs_step(ecu, abs_, source)
    for n in range(n_frames):
        rx = feed(n)
        rec.frames(n * ecu.integrator.frame_s, rx)
        pending = tick(ecu, rx)
        rec.next_row(ecu)
        abs_step(ecu, abs_, source)
        rec.frames(ecu.t, pending)
        if progress is not None and (n + 1) % PROGRESS_FRAMES == 0:
            progress(PROGRESS_FRAMES)
    wall = time.perf_counter() - t0
    return Result(scn, judge(scn, rec), wall, list(ecu.log), recording=rec)
