"""The lock-step clock's two messages, and a client that follows it (docs/bus.md, "Lock-step").

``SIM_STEP`` (from the ECU) closes frame k: the messages of the state at t_k
have been sent. Each lock-step client then sends what it has to say for frame
k (commands, demand) and ``SIM_STEP_DONE`` with ``Frame`` = k from its own
source address. Once every client has answered, the ECU applies what they sent
over frame k -> k+1 and goes on at once. Before frame 0 each client sends
``SIM_STEP_DONE`` with ``Frame`` = :data:`READY`, again every
:data:`READY_REPEAT_S` until the first ``SIM_STEP`` comes (the ECU may start
after it), so that no client misses the start.

Both messages carry an alive counter and a CRC-8/SAE-J1850 in byte 7, as the
other 10 ms messages do; the ECU ignores (and counts) an answer whose CRC
fails. The counter of ``SIM_STEP_DONE`` is not checked (``Frame`` orders the
answers); it counts the answers from 0 at frame 0's, the READYs on their own.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field

import can
import cantools

from emulator.bus import dbc, e2e, j1939

STEP = "SIM_STEP"
DONE = "SIM_STEP_DONE"
#: ``SIM_STEP_DONE.Frame`` of a client ready to start (before frame 0).
READY = 0xFFFF_FFFF
#: A client repeats its READY this often [s] until the first SIM_STEP arrives.
READY_REPEAT_S = 0.1


@dataclass(frozen=True)
class Step:
    """A decoded SIM_STEP: the frame just closed, and whether it is the run's last."""

    frame: int
    last: bool


class Codec:
    """Packs and reads SIM_STEP and SIM_STEP_DONE as the DBC lays them out (one counter per sender)."""

    def __init__(self, db: cantools.database.can.Database) -> None:
        self.step_msg, self.done_msg = dbc.message(db, STEP), dbc.message(db, DONE)
        self.step_key = j1939.pgn_key(self.step_msg.frame_id)
        self.done_key = j1939.pgn_key(self.done_msg.frame_id)
        self._step_counter = 0
        #: The answers' counter (0 on frame 0's), and the READYs' own: however many READYs the start
        #: took, the answers are the same frames.
        self._done_counter = 0
        self._ready_counter = 0

    def step(self, frame: int, last: bool, source_address: int) -> can.Message:
        """The next SIM_STEP for ``frame`` (counter +1 mod 16, CRC set)."""
        data = bytearray(
            self.step_msg.encode(
                {"Frame": frame, "Last": int(last), "Counter": self._step_counter, "CRC": 0}, strict=False
            )
        )
        self._step_counter = (self._step_counter + 1) % e2e.COUNTER_MODULUS
        return can.Message(
            arbitration_id=j1939.with_source(self.step_msg.frame_id, source_address),
            is_extended_id=True,
            is_rx=False,
            data=e2e.seal(data),
        )

    def done(self, frame: int, source_address: int) -> can.Message:
        """The next SIM_STEP_DONE for ``frame`` (or :data:`READY`) from ``source_address``."""
        counter = self._ready_counter if frame == READY else self._done_counter
        data = bytearray(self.done_msg.encode({"Frame": frame, "Counter": counter, "CRC": 0}))
        if frame == READY:
            self._ready_counter = (counter + 1) % e2e.COUNTER_MODULUS
        else:
            self._done_counter = (counter + 1) % e2e.COUNTER_MODULUS
        return can.Message(
            arbitration_id=j1939.with_source(self.done_msg.frame_id, source_address),
            is_extended_id=True,
            is_rx=False,
            data=e2e.seal(data),
        )

    def is_step(self, msg: can.Message) -> bool:
        return msg.is_extended_id and j1939.pgn_key(msg.arbitration_id) == self.step_key

    def is_done(self, msg: can.Message) -> bool:
        return msg.is_extended_id and j1939.pgn_key(msg.arbitration_id) == self.done_key

    def read_step(self, msg: can.Message) -> Step | None:
        """The SIM_STEP in ``msg`` (None: its length or CRC is wrong)."""
        data = bytes(msg.data)
        if len(data) != self.step_msg.length or not e2e.crc_ok(data):
            return None
        return Step(int.from_bytes(data[0:4], "little"), bool(data[4] & 1))

    def read_done(self, msg: can.Message) -> int | None:
        """The frame a SIM_STEP_DONE answers (None: its length or CRC is wrong)."""
        data = bytes(msg.data)
        if len(data) != self.done_msg.length or not e2e.crc_ok(data):
            return None
        return int.from_bytes(data[0:4], "little")


#: A lock-step client's answer to frame k: the frames received since SIM_STEP k-1 (those of the
#: state at t_k among them) -> the frames to send for frame k (they act over frame k -> k+1).
Answer = Callable[[int, list[can.Message]], list[can.Message]]


class LockstepTimeout(RuntimeError):
    """The ECU's SIM_STEP did not come within the client's timeout."""


@dataclass
class FollowerStats:
    """What a lock-step client saw: frames answered, SIM_STEPs with a bad CRC, and the last frame."""

    answered: int = 0
    bad_steps: int = 0
    last_frame: int | None = None
    ended: bool = False  # the ECU sent the run's last SIM_STEP


@dataclass
class Follower:
    """A lock-step client on ``bus`` at ``source_address``: READY until the first SIM_STEP, then for
    each SIM_STEP k, ``answer(k, frames since the last SIM_STEP)`` sent, then SIM_STEP_DONE k.

    The frames are the bus's, after its filters: a client that sets filters must let SIM_STEP
    through (:meth:`step_filter`)."""

    bus: can.BusABC
    db: cantools.database.can.Database
    source_address: int
    answer: Answer
    stats: FollowerStats = field(default_factory=FollowerStats)

    def __post_init__(self) -> None:
        self.codec = Codec(self.db)

    def step_filter(self) -> can.typechecking.CanFilter:
        """A bus filter passing SIM_STEP from any source address, at any priority."""
        key_bits = j1939.pgn_key(~0) << 8
        return {"can_id": self.codec.step_msg.frame_id & key_bits, "can_mask": key_bits, "extended": True}

    def run(self, stop: threading.Event, timeout_s: float | None = None) -> FollowerStats:
        """Follow the ECU until its last SIM_STEP, or ``stop``. ``timeout_s``: no SIM_STEP for this long
        (wall) after the first raises :class:`LockstepTimeout`; before the first, READY is repeated."""
        pending: list[can.Message] = []
        next_ready = 0.0
        started = False
        last_seen = time.monotonic()
        while not stop.is_set():
            if not started and time.monotonic() >= next_ready:
                self.bus.send(self.codec.done(READY, self.source_address))
                next_ready = time.monotonic() + READY_REPEAT_S
            msg = self.bus.recv(timeout=READY_REPEAT_S if not started else 0.1)
            if msg is None:
                if started and timeout_s is not None and time.monotonic() - last_seen > timeout_s:
                    raise LockstepTimeout(
                        f"no SIM_STEP for {timeout_s:g} s after frame {self.stats.last_frame}"
                    )
                continue
            if not self.codec.is_step(msg):
                pending.append(msg)
                continue
            step = self.codec.read_step(msg)
            if step is None:
                self.stats.bad_steps += 1
                continue
            started, last_seen = True, time.monotonic()
            for out in self.answer(step.frame, pending):
                self.bus.send(out)
            pending = []
            self.bus.send(self.codec.done(step.frame, self.source_address))
            self.stats.answered += 1
            self.stats.last_frame = step.frame
            if step.last:
                self.stats.ended = True
                break
        return self.stats
