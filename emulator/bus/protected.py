"""An E2E-protected message received: the receiver's checks, then the E2E state machine.

Every message the EBS sends the emulator cyclically (``BRAKE_DEMAND``,
``VALVE_COMMANDS``, ``PRESSURE_DEMAND``) is judged the same way. A frame
passes the receiver's own checks if it comes from an allowed source address,
its DLC is the DBC's, its CRC (byte 7) is right and each of its value signals
is within the DBC's range (or, where the message allows it, J1939 "not
available"); its alive counter then goes to the E2E state machine
(:mod:`emulator.bus.e2e_state`), which decides whether its values are used.
A rejected frame is counted by reason and the last good values stay.

Time here is the frame index of the pipeline (no clock).
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import IntEnum, StrEnum

import can
import cantools

from emulator.bus import dbc, e2e, j1939
from emulator.bus.e2e_state import Check, E2EConfig, E2EReceiver, Phase


class Reason(StrEnum):
    """Why a frame's values were not used; the first six are counted in the REJECTS messages, in order."""

    DLC = "dlc"
    CRC = "crc"
    REPEATED = "repeated"
    JUMPED = "jumped"
    RANGE = "range"
    SENDER = "sender"
    #: In sequence, but the state machine is still resynchronising (not a rejection).
    SYNC = "sync"


REJECTIONS = tuple(r for r in Reason if r is not Reason.SYNC)


class StreamState(IntEnum):
    """EMULATOR_STATUS' DemandState, ValveCommandState and PressureDemandState."""

    NEVER = 0  # no frame yet
    VALID = 1  # the values are in use
    TIMED_OUT = 2  # no usable frame for longer than the timeout: the fallback applies
    RESYNC = 3  # frames arrive, but not yet N in sequence (after start, timeout or lost sync)


@dataclass(frozen=True)
class ProtectedConfig:
    """The checks of one E2E-protected stream."""

    timeout_ms: int = 100
    #: Source addresses allowed to send it; None: any.
    allowed_sources: frozenset[int] | None = None
    #: The E2E state machine's N, MaxDeltaCounter, window and errors allowed in it (its timeout is ours).
    e2e_resync: int = 2
    e2e_max_delta: int = 3
    e2e_window: int = 10
    e2e_max_errors: int = 2

    def e2e_config(self, frame_ms: int) -> E2EConfig:
        if self.timeout_ms <= 0:
            raise ValueError(f"timeout must be positive, got {self.timeout_ms} ms")
        timeout = max(1, round(self.timeout_ms / frame_ms))
        return E2EConfig(self.e2e_resync, self.e2e_max_delta, self.e2e_window, self.e2e_max_errors, timeout)


#: A state machine's check -> the reason its frame's values were not used.
NOT_USED: dict[Check, Reason] = {
    Check.REPEATED: Reason.REPEATED,
    Check.WRONG_SEQUENCE: Reason.JUMPED,
    Check.SYNC: Reason.SYNC,
}


@dataclass(frozen=True)
class _Value:
    start: int
    bits: int
    raw: dbc.Raw

    def of(self, word: int) -> int:
        return (word >> self.start) & ((1 << self.bits) - 1)


class ProtectedReceiver:
    """One stream's receiver: frames in, the raw values of the last frame used out.

    ``values``: the message's value signals, in order (checked against the DBC
    range); ``not_available``: whether all ones in a value ("not available") is
    allowed; ``counter``: whether the message carries an alive counter and CRC
    (EBC1 carries neither, so each frame that passes is taken as the next).
    """

    def __init__(
        self,
        db: cantools.database.can.Database,
        name: str,
        values: tuple[str, ...],
        e2e_config: E2EConfig,
        allowed_sources: frozenset[int] | None,
        *,
        not_available: bool = False,
        counter: bool = True,
    ) -> None:
        self.message = dbc.message(db, name)
        self.allowed_sources = allowed_sources
        self._values = tuple(self._value(name) for name in values)
        self._not_available = not_available
        self._key = j1939.pgn_key(self.message.frame_id)
        self._e2e = counter
        if counter:
            self._counter = self._value("Counter")
        self.machine = E2EReceiver(e2e_config)
        self.rejected: dict[Reason, int] = dict.fromkeys(REJECTIONS, 0)
        self.accepted = 0
        #: Frames in sequence but not used, because the state machine was still resynchronising.
        self.syncing = 0
        self._implicit_counter = 0
        self._last_seen: int | None = None  # the last frame that passed the receiver's checks
        #: The raw values of the last frame used (all zeros before the first).
        self.raw: tuple[int, ...] = (0,) * len(values)

    def _value(self, name: str) -> _Value:
        sig = self.message.get_signal_by_name(name)
        return _Value(sig.start, sig.length, dbc.Raw.of(sig))

    def handles(self, msg: can.Message) -> bool:
        """Is ``msg`` this stream's frame (cheap: one shift and compare)?"""
        return msg.is_extended_id and j1939.pgn_key(msg.arbitration_id) == self._key

    def receive(self, msg: can.Message, frame: int) -> Reason | None:
        """Check and judge one frame received during frame ``frame``; the reason if not used."""
        reason = self._check(msg, frame)
        if reason is None:
            self.accepted += 1
        elif reason is Reason.SYNC:
            self.syncing += 1
        else:
            self.rejected[reason] += 1
        return reason

    def _check(self, msg: can.Message, frame: int) -> Reason | None:
        allowed = self.allowed_sources
        if allowed is not None and j1939.source_address(msg.arbitration_id) not in allowed:
            return Reason.SENDER  # another node: not this stream's sender, so not its state machine's
        data = bytes(msg.data)
        word = int.from_bytes(data, "little")
        reason = self._content(msg, data, word)
        if reason is not None:
            self.machine.error(frame)
            return reason
        if self._e2e:
            counter = self._counter.of(word)
        else:
            counter = self._implicit_counter = (self._implicit_counter + 1) % e2e.COUNTER_MODULUS
        self._last_seen = frame
        verdict = self.machine.receive(frame, counter)
        if not verdict.used:
            return NOT_USED[verdict.check]
        self.raw = tuple(v.of(word) for v in self._values)
        return None

    def _content(self, msg: can.Message, data: bytes, word: int) -> Reason | None:
        """The receiver's own checks, before the counter: length, CRC, range."""
        if msg.is_remote_frame or msg.dlc != self.message.length or len(data) != self.message.length:
            return Reason.DLC
        if self._e2e and not e2e.crc_ok(data):
            return Reason.CRC
        for v in self._values:
            raw = v.of(word)
            if not v.raw.low <= raw <= v.raw.high and not (self._not_available and raw == (1 << v.bits) - 1):
                return Reason.RANGE
        return None

    def in_use(self, frame: int) -> bool:
        return self.machine.in_use(frame)

    def state(self, frame: int) -> StreamState:
        m = self.machine
        if m.in_use(frame):
            return StreamState.VALID
        timeout = m.config.timeout_frames
        if self._last_seen is not None and frame - self._last_seen <= timeout and m.phase is Phase.SYNC:
            return StreamState.RESYNC
        return StreamState.NEVER if m.last_used is None else StreamState.TIMED_OUT

    def age_frames(self, frame: int) -> int | None:
        """Frames since the last values used (None: never)."""
        return self.machine.age_frames(frame)

    def decoded(self, i: int) -> float | None:
        """Value ``i`` of the last frame used, physical (None: not available)."""
        v, raw = self._values[i], self.raw[i]
        if self._not_available and raw == (1 << v.bits) - 1:
            return None
        return v.raw.decode(raw)
