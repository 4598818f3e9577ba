"""The lock-step loop: simulated time moves on when every client has answered, not with a clock.

Frame k: send the frames of the state at t_k (those the last tick computed), then ``SIM_STEP`` k;
wait until every client named has sent ``SIM_STEP_DONE`` k; then the tick takes what they sent
(and anything else received meanwhile) over frame k -> k+1, exactly as the offline runner feeds
it, and the next frame starts at once. The run goes as fast as its slowest participant.

What the tick takes is put in an order that does not depend on how the answers raced on the bus:
each client's frames in the order it sent them, client by client in the order the clients are
named, then the frames of other senders in their order of arrival. The bus log gets them in that
order, stamped with simulated time, so that two runs give the same log and ``emulator replay``
reruns it. A client's READYs (it repeats them until the first ``SIM_STEP``, as many times as the
start took) are counted, not logged: the log would differ from run to run by how many.

Frames that come before frame 0 are not applied (no tick takes them): they are logged and
the J1939 node answers its own, as during the address claim.

A client that does not answer within ``timeout_ms`` (wall) ends the run: :attr:`LockstepStats.timed_out`
says which, at which frame, and what it last sent. An answer from a sender not named, with a bad
CRC, for a frame already answered, or for one not yet asked is ignored and counted.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import can

from emulator.bus import j1939
from emulator.bus.lockstep import READY, Answer, Codec
from emulator.pipeline.tick import tick
from emulator.runner.histogram import DeviationHistogram
from emulator.runner.realtime import NS, LoopStats, RealTimeLoop
from emulator.runner.udp_echo import ECHO, UdpPath

#: Default wall time a client has to answer a SIM_STEP [ms] (``--lockstep-timeout-ms``).
TIMEOUT_MS = 2000
#: Default wall time the clients have to say READY [s]: they may be compiling their own code.
START_TIMEOUT_S = 60.0


@dataclass(frozen=True)
class Silence:
    """A client that did not answer: its address, the frame, and the last frame it sent (if any)."""

    client: int
    frame: int
    waited_ms: int
    last_name: str | None = None
    last_frame: int | None = None

    def line(self) -> str:
        """The one line the run ends with."""
        return "error: " + self.describe()

    def describe(self) -> str:
        what = (
            "it had sent nothing"
            if self.last_name is None
            else f"it last sent {self.last_name} during frame {self.last_frame}"
        )
        asked = "READY (before frame 0)" if self.frame == READY else f"SIM_STEP frame {self.frame}"
        return (
            f"lock-step client {self.client:#04x} did not answer {asked} within "
            f"{self.waited_ms} ms; {what}. The run ended there (the log is complete)"
        )


@dataclass
class LockstepStats(LoopStats):
    """The lock-step loop's counts, and the wall time from each SIM_STEP to its last answer."""

    round_trips: DeviationHistogram = field(default_factory=DeviationHistogram)
    readies: int = 0  # READY frames received (a client repeats it until the first SIM_STEP)
    stale: int = 0  # answers for a frame already answered (duplicates, late READYs)
    unasked: int = 0  # answers for a frame not yet sent
    foreign: int = 0  # SIM_STEP_DONE from a source address not among the clients
    bad_answers: int = 0  # SIM_STEP_DONE with a bad length or CRC
    before_start: int = 0  # other frames received before frame 0 (no tick takes them)
    timed_out: Silence | None = None
    wall_s: float = 0.0

    def summary(self) -> str:
        rt = self.round_trips
        trips = (
            "no round trips"
            if rt.count == 0
            else f"round trip p50 {rt.percentile_ms(50):.3f} ms, p99 {rt.percentile_ms(99):.3f} ms, "
            f"max {rt.percentile_ms(100):.3f} ms"
        )
        simulated = self.ticks * self.period_ns / NS
        speed = f", {simulated / self.wall_s:.1f}x real time" if self.wall_s > 0 and self.ticks else ""
        return (
            f"lock-step: {self.ticks} ticks ({simulated:g} s simulated in {self.wall_s:.2f} s{speed}); "
            f"{trips}; {self.sent} frames sent, {self.received} received, {self.send_errors} send "
            f"errors, {self.receive_errors} receive errors; answers ignored: {self.stale} stale or "
            f"repeated, {self.unasked} for a frame not asked, {self.foreign} from other senders, "
            f"{self.bad_answers} with a bad CRC"
            + (f"; {self.before_start} frames before frame 0 not applied" if self.before_start else "")
            + (f"; {self.log_dropped} log lines dropped (stdout too slow)" if self.log_dropped else "")
        )


class _Batch:
    """What has arrived for the frame being answered, per client and from others, and who answered."""

    def __init__(self, clients: tuple[int, ...]) -> None:
        self.clients = clients
        self.now: dict[int, list[can.Message]] = {c: [] for c in clients}
        self.later: dict[int, list[can.Message]] = {c: [] for c in clients}  # sent after its answer
        self.local: list[can.Message] = []  # from the clients in the ECU's process
        self.others: list[can.Message] = []
        self.done: set[int] = set()
        #: Per client: the name of the last frame it sent, and the frame during which it came.
        self.last: dict[int, tuple[str, int]] = {}

    def add(self, sa: int | None, msg: can.Message) -> None:
        if sa in self.now:
            (self.later if sa in self.done else self.now)[sa].append(msg)
        else:
            self.others.append(msg)

    def take(self) -> list[can.Message]:
        """The frames of the frame answered, answers included, in their order; the next frame begins."""
        logged, self.local = self.local, []
        for c in self.clients:
            logged += self.now[c]
            self.now[c], self.later[c] = self.later[c], []
        logged += self.others
        self.others = []
        self.done = set()
        return logged


@dataclass
class LockstepLoop(RealTimeLoop):
    """Runs ``ecu`` on ``bus`` in lock-step with the clients at ``clients`` (source addresses), for
    ``duration_s`` of simulated time (frames 0 .. N, the last SIM_STEP flagged) or until ``stop``."""

    clients: tuple[int, ...] = (0x0B,)
    timeout_ms: int = TIMEOUT_MS
    start_timeout_s: float = START_TIMEOUT_S
    #: Clients in this process (a scenario's tester, the demo's driver): each answers frame k with
    #: the frames of state k, at once, before the clients on the bus are waited for. Their frames go
    #: out on the bus (an EBS under test sees them) and come first in the tick, in this order.
    local: tuple[Answer, ...] = ()

    def __post_init__(self) -> None:
        super().__post_init__()
        if not self.clients and not self.local:
            raise ValueError("--lockstep-clients: at least one client")
        if len(set(self.clients)) != len(self.clients):
            raise ValueError(f"--lockstep-clients: an address named twice in {self._names()}")
        if not 1 <= self.timeout_ms <= 3_600_000:
            raise ValueError(f"--lockstep-timeout-ms {self.timeout_ms}: expected 1 to 3600000")
        self._codec = Codec(self.ecu.status.db)
        self._names_by_key = {j1939.pgn_key(m.frame_id): m.name for m in self.ecu.status.db.messages}
        self._batch = _Batch(self.clients)
        self._sim_t = 0.0
        self._ready: set[int] = set()
        #: On udp_multicast, our frames are packed once, and dropped before they are unpacked when
        #: they come back (the echoes of a frame's batch would delay the clients' answers).
        self._fast = UdpPath(self.bus) if UdpPath.usable(self.bus) else None

    def _names(self) -> str:
        return ", ".join(f"{c:#04x}" for c in self.clients)

    def _new_stats(self, period_ns: int) -> LoopStats:
        return LockstepStats(period_ns)

    def _stamp(self) -> float:
        return self._sim_t

    def _transmit(self, msg: can.Message) -> None:
        if self._fast is None:
            self.bus.send(msg)
        else:
            self._fast.send(msg)

    def _during_claim(self, msg: can.Message) -> bool:
        msg.timestamp = self._sim_t
        if self._codec.is_done(msg):
            self._answer(msg, READY)
            return False
        return True

    def _answer(self, msg: can.Message, frame: int) -> None:
        """A SIM_STEP_DONE while frame ``frame`` (or READY) is awaited: note, count or ignore it."""
        stats: LockstepStats = self.stats  # type: ignore[assignment]
        sa = j1939.source_address(msg.arbitration_id)
        value = self._codec.read_done(msg)
        batch = self._batch
        if value is None:
            stats.bad_answers += 1
        elif sa not in batch.now:
            stats.foreign += 1
        elif value == READY:  # (repeated until the client saw frame 0: not an error)
            stats.readies += 1
            if frame == READY:
                self._ready.add(sa)
            return  # not logged (see the module's docstring)
        elif frame == READY or value > frame:
            stats.unasked += 1
        elif value < frame or sa in batch.done:
            stats.stale += 1
        else:
            batch.add(sa, msg)  # the answer closes its client's frames: logged after them
            batch.done.add(sa)
            return
        batch.add(sa, msg)

    def _loop(self, stats: LoopStats, pending: list[can.Message], limit: int | None, period_ns: int) -> None:
        ecu = self.ecu
        st: LockstepStats = stats  # type: ignore[assignment]
        t0 = time.perf_counter()
        try:
            if not self._await(st, READY, round(self.start_timeout_s * NS)):
                return
            t0 = time.perf_counter()  # the run's wall time: from frame 0
            timeout_ns = self.timeout_ms * 1_000_000
            while True:
                frame = ecu.frame
                last = self.stop.is_set() or (limit is not None and st.ticks >= limit)
                self._sim_t = ecu.t
                for msg in pending:
                    self._send(st, msg)
                sent_ns = time.perf_counter_ns()
                self._send(st, self._codec.step(frame, last, ecu.j1939.node.address))
                if not last:  # (nothing would act on their answers to the last)
                    self._answer_locally(st, frame, pending)
                if not self._await(st, frame, timeout_ns):
                    return
                st.round_trips.record(time.perf_counter_ns() - sent_ns)
                rx = self._take()
                if last:
                    return
                pending = tick(ecu, rx, 0)
                st.ticks += 1
                if self._ticked(st, pending):
                    return
        finally:
            st.wall_s = time.perf_counter() - t0
            if self._fast is not None:
                self._fast.close()

    def _answer_locally(self, stats: LockstepStats, frame: int, sent: list[can.Message]) -> None:
        """The local clients' answers to ``frame`` (whose frames were ``sent``): on the bus, and first
        in the tick (logged with what is received, as input)."""
        for answer in self.local:
            for msg in answer(frame, sent):
                msg.timestamp = self._sim_t
                try:
                    self._transmit(msg)
                except (can.CanError, OSError):
                    stats.send_errors += 1  # (the tick still takes it: it is this process's input)
                self._sent.append((msg.arbitration_id, bytes(msg.data)))
                msg.is_rx = True
                self._batch.local.append(msg)

    def _take(self) -> list[can.Message]:
        """The frames of the frame just answered, logged in their order; the tick's, without answers."""
        logged = self._batch.take()
        rx = []
        for msg in logged:
            msg.timestamp = self._sim_t
            if self.on_frame is not None:
                self.on_frame(msg)
            if not self._codec.is_done(msg):
                rx.append(msg)
        self.stats.received += len(rx)
        return rx

    def _waiting(self, frame: int) -> list[int]:
        have = self._ready if frame == READY else self._batch.done
        return [c for c in self.clients if c not in have]

    def _await(self, stats: LockstepStats, frame: int, timeout_ns: int) -> bool:
        """Receive until every client has answered ``frame`` (True), or until ``timeout_ns`` (wall)
        passed or the run was stopped before frame 0 (False; a timeout is in ``stats.timed_out``)."""
        deadline = time.perf_counter_ns() + timeout_ns
        batch = self._batch
        while self._waiting(frame):
            if frame == READY and self.stop.is_set():
                return False
            left = deadline - time.perf_counter_ns()
            if left <= 0:
                c = self._waiting(frame)[0]
                name, at = batch.last.get(c, (None, None))
                stats.timed_out = Silence(c, frame, timeout_ns // 1_000_000, name, at)
                self.ecu.log.append(stats.timed_out.line())
                self._take()  # what did come is logged
                return False
            wait_s = min(left, NS // 10) / NS
            try:
                msg = self.bus.recv(timeout=wait_s) if self._fast is None else self._fast.recv(wait_s)
            except Exception:  # as in the wall-clock loop: a backend's error must not end the run
                stats.receive_errors += 1
                continue
            if msg is ECHO or (msg is not None and (msg.arbitration_id, bytes(msg.data)) in self._sent):
                stats.echoes += 1
                continue
            if msg is None:
                continue
            msg.is_rx = True
            sa = j1939.source_address(msg.arbitration_id) if msg.is_extended_id else None
            if sa is not None and sa in batch.now:
                name = self._names_by_key.get(j1939.pgn_key(msg.arbitration_id), f"{msg.arbitration_id:08X}")
                batch.last[sa] = (name, self.ecu.frame)
            if self._codec.is_done(msg):
                self._answer(msg, frame)
            elif frame == READY:
                self._before_start(stats, msg)
            else:
                batch.add(sa, msg)
        return True

    def _before_start(self, stats: LockstepStats, msg: can.Message) -> None:
        """A frame received before frame 0 (not a READY): logged, as during the address claim, and
        given to the J1939 node if it is the node's; no tick takes it (only what comes after a
        SIM_STEP acts on the next frame). ``emulator replay`` reads it as it reads the claim's."""
        stats.before_start += 1
        msg.timestamp = self._sim_t
        if self.on_frame is not None:
            self.on_frame(msg)
        stage = self.ecu.j1939
        if stage.handles(msg):
            for line in stage.receive(msg):
                self.ecu.log.append(line)
            for out in stage.take_frames():
                self._send(stats, out)
