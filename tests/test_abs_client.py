"""The reference ABS as a bus client (emulator/testers/abs_client.py), on real python-can buses: what it
lets through its receive filter, and how it treats a frame that fails its E2E checks."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import can

from emulator.bus import dbc, e2e, j1939
from emulator.testers.abs_client import AbsClient

DB = dbc.load()
SPEEDS = dbc.message(DB, "WHEEL_SPEEDS")
OTHER_SOURCE = 0x33


def _wheel_speeds(counter: int, kmh: float, frame_id: int = SPEEDS.frame_id) -> can.Message:
    signals = {f"WheelSpeed{w}": kmh for w in ("FL", "FR", "RL", "RR")} | {"Counter": counter, "CRC": 0}
    data = e2e.seal(bytearray(SPEEDS.encode(signals)))
    return can.Message(arbitration_id=frame_id, data=data, is_extended_id=True)


def _pair():
    channel = f"abs-client-{id(object())}"
    return can.Bus(interface="virtual", channel=channel), can.Bus(interface="virtual", channel=channel)


def test_the_filter_passes_wheel_speeds_from_any_sender_and_priority_and_nothing_else():
    tx, rx = _pair()
    try:
        AbsClient(rx, DB)
        other_sender = j1939.with_source(SPEEDS.frame_id, OTHER_SOURCE)
        other_priority = SPEEDS.frame_id ^ (0x7 << 26)  # priority 3 becomes 4
        assert len({SPEEDS.frame_id, other_sender, other_priority}) == 3
        pressures = dbc.message(DB, "EMULATOR_TRUTH").frame_id
        for fid in (pressures, SPEEDS.frame_id, other_sender, other_priority):
            tx.send(_wheel_speeds(0, 10.0, fid))
        tx.send(can.Message(arbitration_id=SPEEDS.frame_id & 0x7FF, data=bytes(8), is_extended_id=False))
        got = []
        while (msg := rx.recv(timeout=0.2)) is not None:
            got.append(msg.arbitration_id)
        assert got == [SPEEDS.frame_id, other_sender, other_priority]
    finally:
        tx.shutdown()
        rx.shutdown()


def test_a_frame_with_a_bad_crc_or_a_counter_gap_is_not_used_and_the_last_commands_go_again():
    tx, rx = _pair()
    try:
        client = AbsClient(rx, DB)
        first = client.answer(_wheel_speeds(0, 50.0))
        assert first is not None and client.stats.answered == 1
        sent = dbc.message(DB, "VALVE_COMMANDS").decode(bytes(first.data))
        bad = _wheel_speeds(1, 0.0)
        bad.data[7] ^= 0xFF
        again = client.answer(bad)
        gap = client.answer(_wheel_speeds(3, 0.0))  # counter 1 was never used: 0 → 3 skips
        assert (client.stats.bad_crc, client.stats.counter_gaps, client.stats.answered) == (1, 1, 1)
        for msg in (again, gap):
            resent = dbc.message(DB, "VALVE_COMMANDS").decode(bytes(msg.data))
            assert all(resent[f"Valves{w}"] == sent[f"Valves{w}"] for w in ("FL", "FR", "RL", "RR"))
            assert e2e.crc_ok(bytes(msg.data))
        assert client.answer(_wheel_speeds(4, 50.0)) is not None and client.stats.answered == 2
    finally:
        tx.shutdown()
        rx.shutdown()


def test_the_client_has_its_controller_compiled_before_its_first_frame():
    """Compiling (or loading from the cache) the ABS's step takes 0.3 s to over 1 s, longer than the
    command timeout: a client that did it on its first frame would leave the first part of the stop
    without ABS. In a fresh interpreter, constructing the client must leave nothing for the first
    step to compile."""
    probe = (
        "import can\n"
        "from emulator.bus import dbc\n"
        "from emulator.testers.abs import abs_step\n"
        "from emulator.testers.abs_client import AbsClient\n"
        "client = AbsClient(can.Bus(interface='virtual', channel='warm-up'), dbc.load())\n"
        "before = len(abs_step.overloads)\n"
        "client.abs.step((80.0, 80.0, 80.0, 80.0))\n"
        "print(before, len(abs_step.overloads))\n"
    )
    out = subprocess.run(
        [sys.executable, "-c", probe],
        capture_output=True,
        text=True,
        check=True,
        cwd=Path(__file__).resolve().parents[1],
    ).stdout.split()
    before, after = map(int, out)
    assert before >= 1 and after == before, (before, after)
