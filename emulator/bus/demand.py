"""Decoding the brake demand with end-to-end checks, and the demand-timeout policy.

A ``BRAKE_DEMAND`` frame passes the receiver's own checks if it comes from
an allowed source address, its DLC is 8, its CRC (byte 7) is right and its
pedal position is within the DBC's range; its alive counter then goes to
the E2E state machine (:mod:`emulator.bus.e2e_state`), which decides whether
its demand is used. A rejected frame is counted by reason and the last good
demand stays.

Time here is the frame index of the pipeline (no clock). While the state
machine holds no data in use (no demand yet, a timeout, a lost sync being
regained), the timeout policy applies: release (pedal 0) or hold (the last
demand used).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from enum import IntEnum, StrEnum

import can
import cantools

from emulator.bus import dbc, e2e, j1939
from emulator.bus.e2e_state import Check, E2EConfig, E2EReceiver, Phase


class Reason(StrEnum):
    """Why a frame's demand was not used; the first six are EMULATOR_REJECTS' signals, in order."""

    DLC = "dlc"
    CRC = "crc"
    REPEATED = "repeated"
    JUMPED = "jumped"
    RANGE = "range"
    SENDER = "sender"
    #: In sequence, but the state machine is still resynchronising (EMULATOR_E2E.DemandSyncFrames).
    SYNC = "sync"


REJECTIONS = tuple(r for r in Reason if r is not Reason.SYNC)


class DemandState(IntEnum):
    """EMULATOR_STATUS.DemandState."""

    NEVER = 0  # no demand frame yet
    VALID = 1  # the demand is in use
    TIMED_OUT = 2  # no usable demand frame for longer than the timeout: the policy applies
    RESYNC = (
        3  # frames arrive, but not yet N in sequence (after start, timeout or lost sync): the policy applies
    )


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
    #: The E2E state machine's N, MaxDeltaCounter, window and errors allowed in it (its timeout is ours).
    e2e_resync: int = 2
    e2e_max_delta: int = 3
    e2e_window: int = 10
    e2e_max_errors: int = 2

    def e2e_config(self, frame_ms: int) -> E2EConfig:
        if self.timeout_ms <= 0:
            raise ValueError(f"demand timeout must be positive, got {self.timeout_ms} ms")
        timeout = max(1, round(self.timeout_ms / frame_ms))
        if self.source is Source.EBC1:  # no counter: every frame that passes the checks is in sequence
            return E2EConfig(0, 1, self.e2e_window, self.e2e_max_errors, timeout)
        return E2EConfig(self.e2e_resync, self.e2e_max_delta, self.e2e_window, self.e2e_max_errors, timeout)


#: A state machine's check -> the reason its frame's data was not used.
NOT_USED: dict[Check, Reason] = {
    Check.REPEATED: Reason.REPEATED,
    Check.WRONG_SEQUENCE: Reason.JUMPED,
    Check.SYNC: Reason.SYNC,
}


@dataclass
class DemandReceiver:
    """The demand side of the pipeline: frames in, pedal percent out."""

    db: cantools.database.can.Database
    config: DemandConfig = field(default_factory=DemandConfig)
    #: The pipeline's frame [ms] (the DBC's), in which the timeout is counted.
    frame_ms: int = field(default=0)
    #: Frames rejected, by reason (the state machine's SYNC frames are not rejections: see ``syncing``).
    rejected: dict[Reason, int] = field(default_factory=lambda: dict.fromkeys(REJECTIONS, 0))
    accepted: int = 0
    #: Frames in sequence but not used, because the state machine was still resynchronising.
    syncing: int = 0

    def __post_init__(self) -> None:
        self.frame_ms = self.frame_ms or dbc.frame_ms(self.db)
        name = "BRAKE_DEMAND" if self.config.source is Source.BRAKE_DEMAND else "EBC1"
        self._message = dbc.message(self.db, name)
        signal = "PedalPosition" if self.config.source is Source.BRAKE_DEMAND else "BrakePedalPosition"
        sig = self._message.get_signal_by_name(signal)
        self._pedal_start, self._pedal_bits = sig.start, sig.length
        self._pedal_raw = dbc.Raw.of(sig)
        self._key = j1939.pgn_key(self._message.frame_id)
        self._e2e = self.config.source is Source.BRAKE_DEMAND
        if self._e2e:
            counter = self._message.get_signal_by_name("Counter")
            self._counter_start, self._counter_bits = counter.start, counter.length
        self.machine = E2EReceiver(self.config.e2e_config(self.frame_ms))
        self._implicit_counter = 0  # EBC1 carries none
        self._last_seen: int | None = None  # the last frame that passed the receiver's checks
        self._pedal_pct = 0.0

    def handles(self, msg: can.Message) -> bool:
        """Is ``msg`` a demand frame (cheap: one shift and compare)?"""
        return msg.is_extended_id and j1939.pgn_key(msg.arbitration_id) == self._key

    def _field(self, data: bytes, start: int, bits: int) -> int:
        return (int.from_bytes(data, "little") >> start) & ((1 << bits) - 1)

    def receive(self, msg: can.Message, frame: int) -> Reason | None:
        """Check and judge one demand frame received during frame ``frame``; the reason if not used."""
        reason = self._check(msg, frame)
        if reason is None:
            self.accepted += 1
        elif reason is Reason.SYNC:
            self.syncing += 1
        else:
            self.rejected[reason] += 1
        return reason

    def _check(self, msg: can.Message, frame: int) -> Reason | None:
        allowed = self.config.allowed_sources
        if allowed is not None and j1939.source_address(msg.arbitration_id) not in allowed:
            return Reason.SENDER  # another node: not this message's sender, so not its state machine's
        data = bytes(msg.data)
        reason = self._content(msg, data)
        if reason is not None:
            self.machine.error(frame)
            return reason
        if self._e2e:
            counter = self._field(data, self._counter_start, self._counter_bits)
        else:
            counter = self._implicit_counter = (self._implicit_counter + 1) % e2e.COUNTER_MODULUS
        self._last_seen = frame
        verdict = self.machine.receive(frame, counter)
        if not verdict.used:
            return NOT_USED[verdict.check]
        self._pedal_pct = self._pedal_raw.decode(self._field(data, self._pedal_start, self._pedal_bits))
        return None

    def _content(self, msg: can.Message, data: bytes) -> Reason | None:
        """The receiver's own checks, before the counter: length, CRC, range."""
        if msg.is_remote_frame or msg.dlc != self._message.length or len(data) != self._message.length:
            return Reason.DLC
        if self._e2e and not e2e.crc_ok(data):
            return Reason.CRC
        raw = self._field(data, self._pedal_start, self._pedal_bits)
        if not self._pedal_raw.low <= raw <= self._pedal_raw.high:
            return Reason.RANGE
        return None

    def state(self, frame: int) -> DemandState:
        m = self.machine
        if m.in_use(frame):
            return DemandState.VALID
        timeout = m.config.timeout_frames
        if self._last_seen is not None and frame - self._last_seen <= timeout and m.phase is Phase.SYNC:
            return DemandState.RESYNC
        return DemandState.NEVER if m.last_used is None else DemandState.TIMED_OUT

    def age_frames(self, frame: int) -> int | None:
        """Frames since the last demand used (None: never)."""
        return self.machine.age_frames(frame)

    def pedal_pct(self, frame: int) -> float:
        """The demand to apply over frame ``frame`` [%]."""
        if self.machine.in_use(frame):
            return self._pedal_pct
        if self.config.policy is Policy.HOLD and self.machine.last_used is not None:
            return self._pedal_pct
        return 0.0
