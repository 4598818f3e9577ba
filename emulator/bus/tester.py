"""The other side of the bus: a demand sender and a frame decoder, built on cantools alone.

Used by the demo, the tests and the benchmarks to drive the emulator as an
EBS would: it encodes BRAKE_DEMAND with cantools (not with the emulator's own
packer), so tests cross-check the two.
"""

from __future__ import annotations

import functools
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import ClassVar

import can
import cantools

from emulator.bus import dbc, e2e, j1939
from emulator.bus.driver_input import DRIVER_INPUT, DRIVER_SOURCE_ADDRESS

TESTER_SOURCE_ADDRESS = 0x0B


@dataclass
class SealedSender:
    """A one-value E2E-protected message as its sender sends it: the value of :attr:`SIGNAL` in
    :attr:`MESSAGE`, the alive counter +1 mod 16, the CRC set."""

    MESSAGE: ClassVar[str] = "BRAKE_DEMAND"
    SIGNAL: ClassVar[str] = "PedalPosition"
    db: cantools.database.can.Database
    source_address: int = TESTER_SOURCE_ADDRESS
    counter: int = 0
    _msg: cantools.database.can.Message = field(init=False)

    def __post_init__(self) -> None:
        self._msg = dbc.message(self.db, self.MESSAGE)

    def frame(self, value: float, others: dict[str, float] | None = None) -> can.Message:
        """The next frame with ``value`` in the physical unit of :attr:`SIGNAL` (and the message's
        ``others`` signals, if it has more)."""
        signals = {self.SIGNAL: value, **(others or {}), "Counter": self.counter, "CRC": 0}
        data = bytearray(self._msg.encode(signals))
        self.counter = (self.counter + 1) % e2e.COUNTER_MODULUS
        return can.Message(
            arbitration_id=j1939.with_source(self._msg.frame_id, self.source_address),
            is_extended_id=True,
            data=e2e.seal(data),
        )


@dataclass
class DemandSender(SealedSender):
    """BRAKE_DEMAND: ``frame(pedal_pct)``."""


WHEELS = ("FL", "FR", "RL", "RR")


@dataclass
class CommandSender:
    """VALVE_COMMANDS and PRESSURE_DEMAND as an EBS sends them: one alive counter each, CRC set."""

    db: cantools.database.can.Database
    source_address: int = TESTER_SOURCE_ADDRESS
    counters: dict[str, int] = field(default_factory=lambda: {"VALVE_COMMANDS": 0, "PRESSURE_DEMAND": 0})

    def _frame(self, name: str, raw: dict[str, int]) -> can.Message:
        m = dbc.message(self.db, name)
        raw = {**raw, "Counter": self.counters[name], "CRC": 0}
        self.counters[name] = (self.counters[name] + 1) % e2e.COUNTER_MODULUS
        data = bytearray(m.encode(raw, scaling=False, strict=False))
        return can.Message(
            arbitration_id=j1939.with_source(m.frame_id, self.source_address),
            is_extended_id=True,
            data=e2e.seal(data),
        )

    def valves(self, bits: tuple[int, int, int, int]) -> can.Message:
        """The next VALVE_COMMANDS: per wheel (fl, fr, rl, rr) bit 0 B, bit 1 I, bit 2 E."""
        return self._frame("VALVE_COMMANDS", {f"Valves{w}": b for w, b in zip(WHEELS, bits, strict=True)})

    def setpoints(self, kpa: tuple[float | None, float | None, float | None, float | None]) -> can.Message:
        """The next PRESSURE_DEMAND: per wheel a setpoint [kPa gauge], None for "not available" (pass)."""
        m = dbc.message(self.db, "PRESSURE_DEMAND")
        raw = {}
        for w, value in zip(WHEELS, kpa, strict=True):
            s = m.get_signal_by_name(f"Setpoint{w}")
            raw[s.name] = (1 << s.length) - 1 if value is None else round((value - s.offset) / s.scale)
        return self._frame("PRESSURE_DEMAND", raw)


@functools.cache
def _by_pgn(db: cantools.database.can.Database) -> dict[int, cantools.database.can.Message]:
    """The DBC's messages by PGN, the first of the DBC's order where two share one."""
    return {j1939.pgn(m.frame_id): m for m in reversed(db.messages)}


def message_of(
    db: cantools.database.can.Database, frame_id: int, extended: bool
) -> cantools.database.can.Message | None:
    """The DBC's message of a frame, matched by PGN (any source address); 29-bit identifiers only."""
    return _by_pgn(db).get(j1939.pgn(frame_id)) if extended else None


def decode(db: cantools.database.can.Database, msg: can.Message) -> tuple[str, dict] | None:
    """(message name, signals) of a frame of the DBC, matched by PGN (any source address)."""
    m = message_of(db, msg.arbitration_id, msg.is_extended_id)
    return None if m is None else (m.name, m.decode(bytes(msg.data), decode_choices=False, scaling=True))


def drive(
    bus: can.BusABC,
    sender: DemandSender,
    seconds: float,
    pedal: Callable[[float], float],
    on_receive: Callable[[float, can.Message], None] | None = None,
    extra: Callable[[float], list[can.Message]] | None = None,
    period_s: float | None = None,
    until: Callable[[], bool] | None = None,
) -> None:
    """Play a demand for ``seconds``: a BRAKE_DEMAND of ``pedal(t)`` % every period on absolute deadlines.

    ``extra(t)`` may return further frames to send after each demand (malformed ones, say);
    every frame received meanwhile goes to ``on_receive(t, msg)`` (t since the start [s]);
    without it the tester only sends. ``until()`` true ends the play early.
    """
    period_s = dbc.frame_ms(sender.db) / 1e3 if period_s is None else period_s
    t0 = time.monotonic()
    k = 0
    while (t := time.monotonic() - t0) < seconds and not (until is not None and until()):
        bus.send(sender.frame(pedal(t)))
        for msg in extra(t) if extra is not None else ():
            bus.send(msg)
        k += 1
        due = t0 + k * period_s
        if on_receive is None:
            time.sleep(max(0.0, due - time.monotonic()))
            continue
        while (left := due - time.monotonic()) > 0:
            msg = bus.recv(timeout=left)
            if msg is not None:
                on_receive(time.monotonic() - t0, msg)


@dataclass
class SteeringSender(SealedSender):
    """DRIVER_INPUT as a driver node sends it: ``frame(steering_wheel_deg, accelerator_pct)``, the
    wheel positive to the left, the accelerator 0-100 % (0: released)."""

    MESSAGE: ClassVar[str] = DRIVER_INPUT
    SIGNAL: ClassVar[str] = "SteeringWheelAngle"
    source_address: int = DRIVER_SOURCE_ADDRESS

    def frame(self, value: float, others: dict[str, float] | None = None) -> can.Message:
        return super().frame(value, {"AcceleratorPedal": 0.0, **(others or {})})

    def driving(self, steering_wheel_deg: float, accelerator_pct: float) -> can.Message:
        """The next frame with the wheel at ``steering_wheel_deg`` and the accelerator at
        ``accelerator_pct`` [%]."""
        return self.frame(steering_wheel_deg, {"AcceleratorPedal": accelerator_pct})
