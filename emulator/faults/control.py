"""EMULATOR_CONTROL: faults of the catalogue injected and cleared at run time, by frame, and the
vehicle restarted at a speed (stop after stop in one run).

Refused (and counted) unless enabled (``emulator run --allow-control``), from a
source address not allowed, with a bad length or CRC, with a counter the E2E
state machine refuses, or naming an unknown kind, target or value. Every
frame taken or refused is logged with its reason.

The control message is sent on events, not cyclically. Its state machine
(:mod:`emulator.bus.e2e_state`, the same as the demand's) therefore uses the
frame that sets the counter reference at once (N = 0) and has no timeout: a
frame is taken unless it repeats the last counter. Send each command with
the next counter (``emulator control --counter``).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import can
import cantools

from emulator.bus import dbc, e2e, j1939
from emulator.bus.e2e_state import Check, E2EConfig, E2EReceiver
from emulator.bus.events import EventLog
from emulator.faults.catalogue import BY_CODE, Kind, message_target, seam_of
from emulator.faults.injector import Fault, FaultSet
from emulator.faults.params import REQUIRED, FaultError

CLEAR, INJECT, CLEAR_ALL, RESTART = 0, 1, 2, 3
VALUE_DEFAULT = -32768  # the Value field's "use the kind's default"
#: A restart's Value: the vehicle's new speed in units of this [km/h], 0 to the vehicle's range.
RESTART_KMH_PER_UNIT = 0.01
RESTART_MAX_KMH = 250.0
#: Allowed senders by default: the EBS / test tool (0x0B) and J1939's off-board diagnostic tool (0xF9).
DEFAULT_SOURCES = frozenset({0x0B, 0xF9})


#: Sporadic: the first frame and the frame after a jump are taken at once; a repeat never; no timeout.
CONTROL_E2E = E2EConfig(resync=0, timeout_frames=None)


@dataclass
class ControlConfig:
    enabled: bool = False
    allowed_sources: frozenset[int] = DEFAULT_SOURCES
    e2e: E2EConfig = CONTROL_E2E


@dataclass
class ControlReceiver:
    db: cantools.database.can.Database
    config: ControlConfig = field(default_factory=ControlConfig)
    accepted: int = 0
    refused: int = 0
    repeated: int = 0  # of the refused: the counter repeated the last one
    #: A restart taken and not yet applied: the vehicle's new speed [km/h].
    restart_kmh: float | None = None

    def __post_init__(self) -> None:
        self._message = dbc.message(self.db, "EMULATOR_CONTROL")
        self._key = j1939.pgn_key(self._message.frame_id)
        counter = self._message.get_signal_by_name("Counter")
        self._counter_start, self._counter_bits = counter.start, counter.length
        self.machine = E2EReceiver(self.config.e2e)

    def handles(self, msg: can.Message) -> bool:
        return msg.is_extended_id and j1939.pgn_key(msg.arbitration_id) == self._key

    def receive(self, msg: can.Message, frame: int, faults: FaultSet, t_s: float, log: EventLog) -> bool:
        """Act on one control frame received in frame ``frame`` (simulated time ``t_s``); True if taken."""
        sa = j1939.source_address(msg.arbitration_id)
        try:
            what = self._act(msg, sa, frame, faults, t_s)
        except FaultError as exc:
            self.refused += 1
            log.append(f"t={t_s:.2f} s: EMULATOR_CONTROL from 0x{sa:02X} refused: {exc}")
            return False
        self.accepted += 1
        log.append(f"t={t_s:.2f} s: EMULATOR_CONTROL from 0x{sa:02X}: {what}")
        return True

    def _act(self, msg: can.Message, sa: int, frame: int, faults: FaultSet, t_s: float) -> str:
        if not self.config.enabled:
            raise FaultError("control is off (emulator run --allow-control)")
        if sa not in self.config.allowed_sources:
            allowed = ", ".join(f"0x{a:02X}" for a in sorted(self.config.allowed_sources))
            raise FaultError(f"source address 0x{sa:02X} not allowed ({allowed})")
        data = bytes(msg.data)
        if msg.is_remote_frame or len(data) != self._message.length:
            self.machine.error(frame)
            raise FaultError(f"DLC {len(data)}, expected {self._message.length}")
        if not e2e.crc_ok(data):
            self.machine.error(frame)
            raise FaultError("CRC does not match")
        counter = (int.from_bytes(data, "little") >> self._counter_start) & ((1 << self._counter_bits) - 1)
        verdict = self.machine.receive(frame, counter)
        if not verdict.used:
            self.repeated += verdict.check is Check.REPEATED
            why = "repeats the last" if verdict.check is Check.REPEATED else "is out of sequence with the"
            raise FaultError(f"Counter {counter} {why} counter (E2E: {verdict.check.value})")
        s = self._message.decode(data, decode_choices=False, scaling=False)
        slot = f"ctl{int(s['Slot'])}"
        command = int(s["Command"])
        if command == CLEAR_ALL:
            return f"cleared {faults.clear_all(t_s)} fault(s)"
        if command == RESTART:
            self.restart_kmh = restart_speed_kmh(int(s["Value"]))
            return f"vehicle restarted at {self.restart_kmh:g} km/h (distance 0)"
        if command == CLEAR:
            if not faults.clear(slot, t_s):
                raise FaultError(f"no active fault in slot {slot}")
            return f"cleared {slot}"
        if command != INJECT:
            raise FaultError(
                f"Command {command}: expected 0 (clear), 1 (inject), 2 (clear all) or 3 (restart)"
            )
        kind, given, obj = injected_fault(self.db, int(s["Kind"]), int(s["Target"]), int(s["Value"]))
        duration = int(s["Duration"]) * 0.1
        fault = Fault(
            slot, kind.name, seam_of(kind, given), obj, t_s, t_s + duration if duration else None, given
        )
        faults.clear(slot, t_s)
        faults.add(fault)
        until = f" for {duration:.1f} s" if duration else " until cleared"
        return f"injected {kind.name} {given} in {slot}{until}"

    def take_restart(self) -> float | None:
        """The restart speed taken since the last call [km/h], once (None: none)."""
        kmh, self.restart_kmh = self.restart_kmh, None
        return kmh


def restart_speed_kmh(value: int) -> float:
    """A restart's speed [km/h] from the Value field (its default: standing)."""
    kmh = 0.0 if value == VALUE_DEFAULT else value * RESTART_KMH_PER_UNIT
    if not 0.0 <= kmh <= RESTART_MAX_KMH:
        raise FaultError(f"restart at {kmh:g} km/h: expected 0 to {RESTART_MAX_KMH:g} km/h")
    return kmh


def injected_fault(
    db: cantools.database.can.Database, code: int, target: int, value: int
) -> tuple[Kind, dict, Any]:
    """The fault an inject command of EMULATOR_CONTROL describes: its kind, its parameters and the fault
    object, checked as the ECU checks them (FaultError names what is wrong)."""
    kind = BY_CODE.get(code)
    if kind is None:
        raise FaultError(f"Kind {code}: not a fault code (emulator faults lists them)")
    given: dict = {}
    if kind.target is not None:
        choices = kind.param(kind.target).choices
        if not 0 <= target < len(choices):
            listed = ", ".join(f"{i}={c}" for i, c in enumerate(choices))
            raise FaultError(f"Target {target}: {kind.name} takes 0-{len(choices) - 1} ({listed})")
        given[kind.target] = choices[target]
    if kind.value is not None and value != VALUE_DEFAULT:
        p = kind.param(kind.value)
        number = value * kind.scale
        given[kind.value] = round(number) if p.kind == "int" else number
    for p in kind.params:
        if p.default is REQUIRED and p.name not in given:
            raise FaultError(f"{kind.name} needs {p.name}, which this frame does not give")
    return kind, given, kind.build(given, lambda name: message_target(db, name))


def encode(
    db: cantools.database.can.Database,
    command_code: int,
    slot: int = 0,
    kind: Kind | None = None,
    params: dict | None = None,
    duration_s: float = 0.0,
    source_address: int = 0x0B,
    counter: int = 0,
    restart_kmh: float = 0.0,
) -> can.Message:
    """An EMULATOR_CONTROL frame (CRC set): the inverse of :meth:`ControlReceiver.receive`.

    ``params`` may give the kind's target and value parameters only; the
    others take their defaults on the bus.
    """
    params = dict(params or {})
    target = value = 0
    if command_code == INJECT:
        if kind is None:
            raise FaultError("inject needs a fault kind (emulator faults lists them)")
        value = VALUE_DEFAULT
        if kind.target is not None:
            p = kind.param(kind.target)
            if kind.target not in params:
                raise FaultError(f"{kind.target}: missing ({kind.name} needs it: {p.expected()})")
            choice = params.pop(kind.target)
            if choice not in p.choices:
                raise FaultError(f"{kind.target}: {choice!r}: expected {p.expected()}")
            target = p.choices.index(choice)
        if kind.value is not None and kind.value in params:
            try:
                number = kind.param(kind.value).check(params.pop(kind.value))
            except FaultError as exc:
                raise FaultError(f"{kind.value}: {exc}") from None
            value = round(number / kind.scale)
            if not -32767 <= value <= 32767:
                raise FaultError(f"{kind.value}: {number}: beyond what the Value field carries")
        if params:
            carried = " and ".join(x for x in (kind.target, kind.value) if x) or "nothing"
            raise FaultError(f"{', '.join(params)}: EMULATOR_CONTROL carries {carried} for {kind.name}")
        injected_fault(db, kind.code, target, value)  # checked as the ECU checks it: no frame it refuses
    if command_code == RESTART:
        value = round(restart_kmh / RESTART_KMH_PER_UNIT)
        restart_speed_kmh(value)  # checked as the ECU checks it
    if not 0 <= slot <= 15:
        raise FaultError(f"slot {slot}: expected 0-15")
    if not 0.0 <= duration_s <= 25.5:
        raise FaultError(f"duration {duration_s} s: expected 0 (until cleared) to 25.5 s")
    msg = dbc.message(db, "EMULATOR_CONTROL")
    raw = {
        "Command": command_code,
        "Slot": slot,
        "Kind": kind.code if kind else 0,
        "Target": target,
        "Value": value,
        "Duration": round(duration_s * 10),
        "Counter": counter % e2e.COUNTER_MODULUS,
        "CRC": 0,
    }
    data = e2e.seal(bytearray(msg.encode(raw, scaling=False, strict=False)))
    return can.Message(
        arbitration_id=j1939.with_source(msg.frame_id, source_address), is_extended_id=True, data=data
    )
