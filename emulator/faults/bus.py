"""Bus faults: they act on frames (the frames seam), outgoing or, for BRAKE_DEMAND, incoming.

Each works on the list of frames of one tick and keeps what it needs between
ticks (a delay line, a frozen counter, a seeded generator). A fault names a
message of the DBC (``Target``); it touches only that message's frames.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass, field

import can
import numpy as np

from emulator.bus import dbc, e2e, j1939

#: The tick period [ms], which the delay line counts in: the DBC's frame.
FRAME_MS = dbc.frame_ms()


@dataclass(frozen=True)
class Target:
    """The frames of one message: its identifier without priority and source address, and the
    position of its alive counter (bits) when it has one."""

    name: str
    key: int | None  # None: every frame
    counter_start: int | None = None
    counter_bits: int = 0

    def matches(self, msg: can.Message) -> bool:
        return self.key is None or (msg.is_extended_id and j1939.pgn_key(msg.arbitration_id) == self.key)


class BusFault:
    """A fault on frames: ``apply`` while it is active, ``idle`` while it is not (the frames pass,
    unless the fault still holds some, as a delay line does)."""

    def apply(self, frames: list[can.Message], frame: int) -> list[can.Message]:
        raise NotImplementedError

    def idle(self, frames: list[can.Message], frame: int) -> list[can.Message]:
        return frames


def _copy(msg: can.Message, data: bytes | bytearray | None = None) -> can.Message:
    return can.Message(
        arbitration_id=msg.arbitration_id,
        is_extended_id=msg.is_extended_id,
        data=bytearray(msg.data if data is None else data),
        is_rx=msg.is_rx,
    )


@dataclass
class Drop(BusFault):
    """Drops ``mode`` = all frames, every ``n``-th, or each with probability ``rate`` (seeded)."""

    target: Target
    mode: str = "all"
    n: int = 2
    rate: float = 0.5
    seed: int = 0
    _count: int = field(default=0, init=False)
    _rng: np.random.Generator = field(init=False)

    def __post_init__(self) -> None:
        self._rng = np.random.default_rng(self.seed)

    def _drops(self) -> bool:
        if self.mode == "all":
            return True
        if self.mode == "every":
            self._count += 1
            return self._count % self.n == 0
        return bool(self._rng.random() < self.rate)

    def apply(self, frames: list[can.Message], frame: int) -> list[can.Message]:
        return [m for m in frames if not (self.target.matches(m) and self._drops())]


@dataclass
class Delay(BusFault):
    """Holds each frame for ``frames`` ticks (``delay_ms`` rounded to the frame period)."""

    target: Target
    frames: int
    _line: deque = field(default_factory=deque, init=False)

    def apply(self, frames: list[can.Message], frame: int) -> list[can.Message]:
        out = []
        for m in frames:
            if self.target.matches(m):
                self._line.append((frame + self.frames, m))
            else:
                out.append(m)
        return self._due(frame) + out

    def idle(self, frames: list[can.Message], frame: int) -> list[can.Message]:
        """After the fault: the held frames leave when due and the target's new frames queue
        behind them (first in, first out), until the line is empty."""
        out = []
        for m in frames:
            if self._line and self.target.matches(m):
                self._line.append((max(frame, self._line[-1][0]), m))
            else:
                out.append(m)
        return self._due(frame) + out

    def _due(self, frame: int) -> list[can.Message]:
        due = []
        while self._line and self._line[0][0] <= frame:
            due.append(self._line.popleft()[1])
        return due


def _rewrite(target: Target, frames: list[can.Message], fn) -> list[can.Message]:
    """Each frame of ``target`` replaced by the frames ``fn(frame)`` returns; the others as they are."""
    out: list[can.Message] = []
    for m in frames:
        out.extend(fn(m) if target.matches(m) else (m,))
    return out


@dataclass
class Duplicate(BusFault):
    """Sends each frame twice."""

    target: Target

    def apply(self, frames: list[can.Message], frame: int) -> list[can.Message]:
        return _rewrite(self.target, frames, lambda m: (m, _copy(m)))


@dataclass
class FreezeCounter(BusFault):
    """The alive counter stays at its value in the first frame of the fault; the CRC stays right."""

    target: Target
    _frozen: int | None = field(default=None, init=False)

    def apply(self, frames: list[can.Message], frame: int) -> list[can.Message]:
        if self.target.counter_start is None:
            return frames
        return _rewrite(self.target, frames, self._freeze)

    def _freeze(self, m: can.Message) -> tuple[can.Message]:
        start, bits = self.target.counter_start, self.target.counter_bits
        mask = ((1 << bits) - 1) << start
        word = int.from_bytes(bytes(m.data), "little")
        if self._frozen is None:
            self._frozen = (word & mask) >> start
        word = (word & ~mask) | (self._frozen << start)
        return (_copy(m, e2e.seal(bytearray(word.to_bytes(len(m.data), "little")))),)


@dataclass
class CorruptCrc(BusFault):
    """The CRC byte inverted: a frame whose check fails."""

    target: Target

    def apply(self, frames: list[can.Message], frame: int) -> list[can.Message]:
        return _rewrite(self.target, frames, self._corrupt)

    @staticmethod
    def _corrupt(m: can.Message) -> tuple[can.Message]:
        if len(m.data) <= e2e.CRC_BYTE:
            return (m,)
        data = bytearray(m.data)
        data[e2e.CRC_BYTE] ^= 0xFF
        return (_copy(m, data),)


@dataclass
class Silent(BusFault):
    """Nothing of the target is sent (a silent ECU when the target is every frame)."""

    target: Target

    def apply(self, frames: list[can.Message], frame: int) -> list[can.Message]:
        return [m for m in frames if not self.target.matches(m)]


@dataclass
class Babble(BusFault):
    """A babbling node: ``per_frame`` frames of identifier ``frame_id`` every tick (0: top priority)."""

    target: Target
    frame_id: int = 0
    per_frame: int = 10

    def apply(self, frames: list[can.Message], frame: int) -> list[can.Message]:
        noise = [
            can.Message(arbitration_id=self.frame_id, is_extended_id=True, data=bytes(8), is_rx=False)
            for _ in range(self.per_frame)
        ]
        return noise + frames


@dataclass
class WrongDlc(BusFault):
    """The target's frames cut (or padded with zeros) to ``dlc`` bytes."""

    target: Target
    dlc: int

    def apply(self, frames: list[can.Message], frame: int) -> list[can.Message]:
        return _rewrite(
            self.target, frames, lambda m: (_copy(m, bytes(m.data)[: self.dlc].ljust(self.dlc, b"\0")),)
        )
