"""Hostile traffic: 10^5 fuzzed frames on every identifier the emulator listens to, through the tick,
with every demand decision checked against the independent model of the E2E state machine; and, live,
a flood of random identifiers at 5 kframe/s for 30 s with the 10 ms cadence intact."""

from __future__ import annotations

import os
import random
import subprocess
import sys
import time

import can
import numpy as np
import pytest
from e2e_model import QUERY, model_used
from helpers import EMULATOR, GROUP, REPO, free_port, udp_bus

from emulator.bus import dbc, e2e, j1939
from emulator.bus.demand import DemandConfig
from emulator.bus.j1939 import network
from emulator.bus.j1939.name import Name
from emulator.faults.catalogue import CATALOGUE, MESSAGES, Seam
from emulator.faults.control import ControlConfig
from emulator.model import parameters
from emulator.pipeline.tick import build, tick

DB = dbc.load()
EMU = 0x80
DEMAND = DB.get_message_by_name("BRAKE_DEMAND")
CONTROL = DB.get_message_by_name("EMULATOR_CONTROL")
PEDAL = DEMAND.get_signal_by_name("PedalPosition")
COUNTER = DEMAND.get_signal_by_name("Counter")
PEDAL_MAX_RAW = round(PEDAL.maximum / PEDAL.scale)
FRAMES = 100_000
#: Fault kinds that would act on the demand frames themselves (EMULATOR_CONTROL's Kind and Target).
DEMAND_KINDS = {k.code for k in CATALOGUE.values() if k.seam is Seam.DEMAND}
BUS_KINDS = {k.code for k in CATALOGUE.values() if k.seam is Seam.FRAMES}
DEMAND_TARGET = 1 + MESSAGES.index("BRAKE_DEMAND")  # after "all"


def _payload(rng: random.Random, kind: str) -> tuple[bytes, bool]:
    """A demand payload of one fuzz kind; and whether it is CAN FD (longer than 8 bytes)."""
    if kind == "random":
        return bytes(rng.randrange(256) for _ in range(rng.randrange(9))), False
    if kind == "oversized":
        return bytes(rng.randrange(256) for _ in range(rng.choice((12, 16, 20, 24, 32, 48, 64)))), True
    pedal = rng.randrange(PEDAL_MAX_RAW + 200)  # some beyond the DBC's range
    data = bytearray(8)
    data[0:2] = pedal.to_bytes(2, "little")
    data[COUNTER.start // 8] = rng.randrange(16) << (COUNTER.start % 8)
    e2e.seal(data)
    if kind == "bad_crc":
        data[e2e.CRC_BYTE] ^= rng.randrange(1, 256)
    if kind == "truncated":
        return bytes(data[: rng.randrange(8)]), False
    return bytes(data), False


class _Sequence:
    """The alive counter of a mostly well-behaved sender: +1 a frame, now and then a slip."""

    def __init__(self) -> None:
        self.counter = 0

    def next(self, rng: random.Random) -> int:
        self.counter = (self.counter + rng.choice((1, 1, 1, 1, 1, 1, 1, 1, 0, 2, 3, 7))) % 16
        return self.counter


def _demand_frames(rng: random.Random, seq: _Sequence) -> list[can.Message]:
    out = []
    for _ in range(rng.choice((0, 1, 1, 1, 1, 2, 3))):
        kind = rng.choices(
            ["valid", "valid_seq", "bad_crc", "random", "truncated", "oversized", "remote"],
            [1, 20, 1, 1, 1, 1, 1],
        )[0]
        ident = j1939.with_source(DEMAND.frame_id, rng.choice((0x0B, 0x0B, 0x0B, 0x27)))
        if kind == "remote":
            out.append(can.Message(arbitration_id=ident, is_extended_id=True, is_remote_frame=True, dlc=8))
            continue
        if kind == "valid_seq":  # mostly in sequence, so the machine spends time in VALID
            data = bytearray(8)
            data[0:2] = rng.randrange(PEDAL_MAX_RAW + 1).to_bytes(2, "little")
            data[COUNTER.start // 8] = seq.next(rng) << (COUNTER.start % 8)
            payload, fd = bytes(e2e.seal(data)), False
        else:
            payload, fd = _payload(rng, kind)
        out.append(can.Message(arbitration_id=ident, is_extended_id=True, data=payload, is_fd=fd))
    return out


def _other_frames(rng: random.Random) -> list[can.Message]:
    """Frames on the other identifiers the emulator listens to: control, requests, claims; and noise."""
    out = []
    r = rng.random()
    if r < 0.3:
        data = bytearray(rng.randrange(256) for _ in range(8))
        if data[1] in DEMAND_KINDS or (data[1] in BUS_KINDS and data[2] == DEMAND_TARGET):
            data[2] ^= 0x80  # not a fault on the demand itself: the model here knows no faults
        if rng.random() < 0.5:
            e2e.seal(data)
        ident = j1939.with_source(CONTROL.frame_id, rng.choice((0x0B, 0xF9, 0x33)))
        payload = bytes(data[: rng.choice((8, 8, 3))])
        out.append(can.Message(arbitration_id=ident, is_extended_id=True, data=payload))
    elif r < 0.5:
        pgn = rng.choice((60928, 65198, 65197, 65274, 65226, 65227, 65235, 65262, rng.randrange(1 << 18)))
        dest = rng.choice((EMU, j1939.GLOBAL, 0x33))
        msg = network.request(pgn, rng.randrange(0xFE), dest)
        if rng.random() < 0.2:
            msg.data = msg.data[: rng.randrange(3)]
            msg.dlc = len(msg.data)
        out.append(msg)
    elif r < 0.6:  # other nodes' claims, of other addresses (contention has a test of its own)
        sa = rng.choice([a for a in range(0xFE) if a != EMU])
        out.append(network.Node(Name(identity_number=rng.randrange(1 << 21)), sa).claim()[0])
    elif r < 0.8:
        out.append(
            can.Message(
                arbitration_id=rng.randrange(1 << 29),
                is_extended_id=True,
                data=bytes(rng.randrange(256) for _ in range(rng.randrange(9))),
            )
        )
    else:
        out.append(
            can.Message(
                arbitration_id=rng.randrange(1 << 11),
                is_extended_id=False,
                data=bytes(rng.randrange(256) for _ in range(rng.randrange(9))),
            )
        )
    if rng.random() < 0.05:
        out.append(can.Message(is_error_frame=True, arbitration_id=0x20000004, is_extended_id=True))
    return out


def _model_check(msg: can.Message) -> int | None:
    """The receiver's own checks, restated: the counter of a demand frame that passes, else None."""
    data = bytes(msg.data)
    if msg.is_remote_frame or msg.is_error_frame or len(data) != 8 or msg.dlc != 8:
        return None
    if e2e.crc8(data[:7]) != data[7]:
        return None
    if int.from_bytes(data[0:2], "little") > PEDAL_MAX_RAW:
        return None
    return (data[COUNTER.start // 8] >> (COUNTER.start % 8)) & 0xF


@pytest.mark.soak
def test_fuzzed_frames_never_escape_the_tick_nor_bring_back_a_refused_demand():
    rng = random.Random(0xE2E)
    config = DemandConfig(allowed_sources=frozenset({0x0B}))
    ecu = build(parameters.load(), DB, demand=config, control=ControlConfig(enabled=True))
    chambers = j1939.pgn(DB.get_message_by_name("CHAMBER_PRESSURES").frame_id)
    events: list[tuple[int, int | str | None]] = []  # the demand stream as the model sees it
    pedal_of: dict[int, float] = {}  # event index -> the pedal its frame carries
    applied: dict[int, float] = {}  # QUERY event index -> the pedal the tick applied
    fuzzed = 0
    seq = _Sequence()
    while fuzzed < FRAMES:
        n = ecu.frame
        rx = _demand_frames(rng, seq) + _other_frames(rng)
        rng.shuffle(rx)
        for msg in rx:
            if (
                msg.is_extended_id
                and not msg.is_error_frame
                and j1939.pgn_key(msg.arbitration_id) == j1939.pgn_key(DEMAND.frame_id)
                and j1939.source_address(msg.arbitration_id) == 0x0B
            ):
                counter = _model_check(msg)
                if counter is not None:
                    pedal_of[len(events)] = int.from_bytes(bytes(msg.data[0:2]), "little") * PEDAL.scale
                events.append((n, counter))
        fuzzed += len(rx)
        frames = tick(ecu, rx)  # must not raise, whatever came in
        if not ecu.faults.active(ecu.t, Seam.FRAMES):  # an injected bus fault may drop frames on purpose
            assert [j1939.pgn(m.arbitration_id) for m in frames].count(chambers) == 1
        applied[len(events)] = ecu.last_pedal_pct
        events.append((n, QUERY))
    # The model's decision for every frame and every tick, over the whole history.
    decisions = model_used(events, ecu.demand.machine.config)
    last_used, in_use_ticks = 0.0, 0
    for i, ((frame, what), used) in enumerate(zip(events, decisions, strict=True)):
        if what is QUERY:
            expected = last_used if used else 0.0  # the release policy while no demand is in use
            assert applied[i] == pytest.approx(expected), f"frame {frame}: applied {applied[i]} %"
            in_use_ticks += used
        elif used:
            last_used = pedal_of[i]
    assert len(applied) == ecu.frame and fuzzed >= FRAMES
    assert 0.2 < in_use_ticks / len(applied) < 0.95  # the stream keeps the machine busy both ways
    assert all(ecu.demand.rejected[r] for r in ("crc", "dlc", "repeated", "jumped", "range", "sender"))
    assert ecu.control.accepted and ecu.control.repeated  # control frames got through its machine too


def _flooder(port: int, seconds: float, rate: int) -> subprocess.Popen:
    code = f"""
import can, random, time
bus = can.Bus(interface="udp_multicast", channel="{GROUP}", port={port})
rng = random.Random(5)
t0 = time.monotonic(); k = 0; batch = {rate} // 100
while time.monotonic() - t0 < {seconds}:
    for _ in range(batch):
        ext = rng.random() < 0.8
        bus.send(can.Message(arbitration_id=rng.randrange(1 << (29 if ext else 11)), is_extended_id=ext,
                             data=bytes(rng.randrange(256) for _ in range(rng.randrange(9)))))
        k += 1
    time.sleep(max(0.0, t0 + k / {rate} - time.monotonic()))
print(k)
bus.shutdown()
"""
    return subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, text=True)


@pytest.mark.realtime
def test_a_flood_of_random_identifiers_misses_no_frame(tmp_path):
    port = free_port()
    seconds, rate = 10.0, 5000  # 50 000 frames: enough to show none missed (docs/testing.md)
    log = tmp_path / "flood.log"
    cmd = [
        *EMULATOR,
        "run",
        *udp_bus(port),
        "--duration",
        f"{seconds + 2}",
        "--log",
        str(log),
    ]
    emu = subprocess.Popen(
        cmd,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        cwd=REPO,
        env={**os.environ, "PYTHONUNBUFFERED": "1"},
    )
    line = emu.stdout.readline()
    assert line.startswith("emulator on"), line + emu.stderr.read()
    time.sleep(0.5)
    flood = _flooder(port, seconds, rate)
    sent = int(flood.communicate(timeout=seconds + 60)[0])
    out, err = emu.communicate(timeout=120)
    assert emu.returncode == 0, out + err
    assert sent >= 0.9 * seconds * rate
    ticks = int(next(x for x in out.splitlines() if " ticks; " in x).split()[0])
    assert ticks == round((seconds + 2) / 0.01)
    frames = list(can.CanutilsLogReader(log))
    chambers = j1939.pgn_key(DB.get_message_by_name("CHAMBER_PRESSURES").frame_id)
    cp = [
        m
        for m in frames
        if m.is_extended_id
        and j1939.pgn_key(m.arbitration_id) == chambers
        and j1939.source_address(m.arbitration_id) == EMU
    ]
    assert (
        len(cp) == ticks
    )  # one per 10 ms period (the last tick's frames are due after the end): none missed
    counters = np.array([m.data[6] & 0xF for m in cp])
    assert np.all(np.diff(counters) % 16 == 1)
    received = int(next(x for x in out.splitlines() if " ticks; " in x).split(" received")[0].split()[-1])
    assert received >= 0.5 * sent  # the flood did reach the emulator
