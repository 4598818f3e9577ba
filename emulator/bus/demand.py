"""Decoding the brake demand with end-to-end checks, and the demand-timeout policy.

A ``BRAKE_DEMAND`` frame is accepted only if its DLC is 8, its CRC (byte 7)
is right, its alive counter advanced by exactly 1, and its pedal position is
within the DBC's range; otherwise it is rejected and counted by reason, and
the last good demand stays. Counter rules: a repeated counter is rejected
and the reference kept; a jump (frames lost) is rejected and the reference
moves to the new counter, so the next in-sequence frame is accepted again.
The first frame, and the first after a timeout, set the reference.

Time here is the frame index of the pipeline (no clock): with no valid demand
for longer than the timeout (in whole frames), the timeout policy applies (release:
pedal 0; hold: the last valid demand) until valid frames return.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from enum import IntEnum, StrEnum

import can
import cantools

from emulator.bus import dbc, e2e, j1939


class Reason(StrEnum):
    """Why a frame was rejected; the order of the EMULATOR_REJECTS signals."""

    DLC = "dlc"
    CRC = "crc"
    REPEATED = "repeated"
    JUMPED = "jumped"
    RANGE = "range"
    SENDER = "sender"


class DemandState(IntEnum):
    """EMULATOR_STATUS.DemandState."""

    NEVER = 0
    VALID = 1
    TIMED_OUT = 2


class Policy(StrEnum):
    RELEASE = "release"
    HOLD = "hold"


class Source(StrEnum):
    """Which message carries the demand."""

    BRAKE_DEMAND = "brake_demand"  # our DBC's E2E-protected frame
    EBC1 = "ebc1"  # J1939 EBC1 BrakePedalPosition (SPN 521), no counter or CRC


@dataclass(frozen=True)
class DemandConfig:
    timeout_ms: int = 100
    policy: Policy = Policy.RELEASE
    source: Source = Source.BRAKE_DEMAND
    #: Source addresses allowed to send the demand; None: any.
    allowed_sources: frozenset[int] | None = None


def _pgn_key(frame_id: int) -> int:
    """The identifier without priority and source address: equal for one PGN from any sender."""
    return (frame_id >> 8) & 0x3FFFF


@dataclass
class DemandReceiver:
    """The demand side of the pipeline: frames in, pedal percent out."""

    db: cantools.database.can.Database
    config: DemandConfig = field(default_factory=DemandConfig)
    frame_ms: int = 10
    rejected: dict[Reason, int] = field(default_factory=lambda: dict.fromkeys(Reason, 0))
    accepted: int = 0

    def __post_init__(self) -> None:
        name = "BRAKE_DEMAND" if self.config.source is Source.BRAKE_DEMAND else "EBC1"
        self._message = dbc.message(self.db, name)
        signal = "PedalPosition" if self.config.source is Source.BRAKE_DEMAND else "BrakePedalPosition"
        sig = self._message.get_signal_by_name(signal)
        self._pedal_start, self._pedal_bits = sig.start, sig.length
        self._pedal_raw = dbc.Raw.of(sig)
        self._key = _pgn_key(self._message.frame_id)
        self._e2e = self.config.source is Source.BRAKE_DEMAND
        if self._e2e:
            counter = self._message.get_signal_by_name("Counter")
            self._counter_start, self._counter_bits = counter.start, counter.length
        if self.config.timeout_ms <= 0:
            raise ValueError(f"demand timeout must be positive, got {self.config.timeout_ms} ms")
        self._timeout_frames = max(1, round(self.config.timeout_ms / self.frame_ms))
        self._last_counter: int | None = None
        self._last_valid_frame: int | None = None
        self._pedal_pct = 0.0

    def handles(self, msg: can.Message) -> bool:
        """Is ``msg`` a demand frame (cheap: one shift and compare)?"""
        return msg.is_extended_id and _pgn_key(msg.arbitration_id) == self._key

    def _field(self, data: bytes, start: int, bits: int) -> int:
        return (int.from_bytes(data, "little") >> start) & ((1 << bits) - 1)

    def receive(self, msg: can.Message, frame: int) -> Reason | None:
        """Check and take one demand frame received during frame ``frame``; the reason if rejected."""
        reason = self._check(msg, frame)
        if reason is None:
            self.accepted += 1
        else:
            self.rejected[reason] += 1
        return reason

    def _check(self, msg: can.Message, frame: int) -> Reason | None:
        allowed = self.config.allowed_sources
        if allowed is not None and j1939.source_address(msg.arbitration_id) not in allowed:
            return Reason.SENDER
        data = bytes(msg.data)
        if msg.dlc != self._message.length or len(data) != self._message.length:
            return Reason.DLC
        if self._e2e:
            if not e2e.crc_ok(data):
                return Reason.CRC
            counter = self._field(data, self._counter_start, self._counter_bits)
            fresh = self._last_counter is None or self.state(frame) is not DemandState.VALID
            if not fresh:
                step = e2e.counter_step(self._last_counter, counter)
                if step == 0:
                    return Reason.REPEATED
                if step != 1:
                    self._last_counter = counter  # resynchronise on the sender's sequence
                    return Reason.JUMPED
            self._last_counter = counter
        raw = self._field(data, self._pedal_start, self._pedal_bits)
        if not self._pedal_raw.low <= raw <= self._pedal_raw.high:
            return Reason.RANGE
        self._pedal_pct = self._pedal_raw.decode(raw)
        self._last_valid_frame = frame
        return None

    def state(self, frame: int) -> DemandState:
        if self._last_valid_frame is None:
            return DemandState.NEVER
        if frame - self._last_valid_frame > self._timeout_frames:
            return DemandState.TIMED_OUT
        return DemandState.VALID

    def age_frames(self, frame: int) -> int | None:
        """Frames since the last valid demand (None: never)."""
        return None if self._last_valid_frame is None else frame - self._last_valid_frame

    def pedal_pct(self, frame: int) -> float:
        """The demand to apply over frame ``frame`` [%]."""
        state = self.state(frame)
        if state is DemandState.NEVER:
            return 0.0
        if state is DemandState.TIMED_OUT and self.config.policy is Policy.RELEASE:
            return 0.0
        return self._pedal_pct
