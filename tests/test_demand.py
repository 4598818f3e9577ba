"""Every rejection reason, the counter resynchronisation, the timeout policies, EBC1 as the demand."""

from __future__ import annotations

import can
import pytest

from emulator.bus import dbc, e2e, j1939
from emulator.bus.demand import DemandConfig, DemandReceiver, DemandState, Policy, Reason, Source
from emulator.bus.tester import DemandSender


@pytest.fixture(scope="module")
def db():
    return dbc.load()


def _receiver(db, **kw) -> DemandReceiver:
    return DemandReceiver(db, DemandConfig(**kw))


def test_valid_sequence_is_accepted(db):
    rx, tx = _receiver(db), DemandSender(db)
    for n in range(20):
        assert rx.receive(tx.frame(42.5), n) is None
    assert rx.accepted == 20 and rx.pedal_pct(20) == pytest.approx(42.5)
    assert rx.state(20) is DemandState.VALID


def test_wrong_dlc(db):
    rx, tx = _receiver(db), DemandSender(db)
    m = tx.frame(50)
    short = can.Message(arbitration_id=m.arbitration_id, is_extended_id=True, data=m.data[:7])
    assert rx.receive(short, 0) is Reason.DLC
    assert rx.pedal_pct(0) == 0.0 and rx.state(0) is DemandState.NEVER


def test_bad_crc_keeps_the_last_good_demand(db):
    rx, tx = _receiver(db), DemandSender(db)
    rx.receive(tx.frame(30), 0)
    bad = tx.frame(90)
    bad.data[7] ^= 0x55
    assert rx.receive(bad, 1) is Reason.CRC
    assert rx.pedal_pct(1) == pytest.approx(30)
    assert rx.receive(tx.frame(31), 2) is Reason.JUMPED  # the CRC-failed frame consumed counter 1


def test_repeated_counter(db):
    rx, tx = _receiver(db), DemandSender(db)
    rx.receive(tx.frame(10), 0)
    tx.counter = 0
    assert rx.receive(tx.frame(80), 1) is Reason.REPEATED
    assert rx.pedal_pct(1) == pytest.approx(10)
    assert rx.receive(tx.frame(20), 2) is None  # counter 1 follows 0


def test_jump_is_rejected_then_resynchronised(db):
    rx, tx = _receiver(db), DemandSender(db)
    rx.receive(tx.frame(10), 0)  # counter 0
    tx.counter = 5
    assert rx.receive(tx.frame(70), 1) is Reason.JUMPED
    assert rx.pedal_pct(1) == pytest.approx(10)
    assert rx.receive(tx.frame(70), 2) is None  # counter 6 follows 5
    assert rx.pedal_pct(2) == pytest.approx(70)


def test_out_of_range_value(db):
    rx, tx = _receiver(db), DemandSender(db)
    m = tx.frame(0)
    raw = bytearray(m.data)
    raw[0:2] = (10001).to_bytes(2, "little")  # 100.01 %
    e2e.seal(raw)
    assert (
        rx.receive(can.Message(arbitration_id=m.arbitration_id, is_extended_id=True, data=raw), 0)
        is Reason.RANGE
    )
    assert rx.rejected[Reason.RANGE] == 1 and rx.pedal_pct(0) == 0.0


def test_sender_allowlist(db):
    rx = _receiver(db, allowed_sources=frozenset({0x0B}))
    assert rx.receive(DemandSender(db, source_address=0x27).frame(50), 0) is Reason.SENDER
    assert rx.receive(DemandSender(db, source_address=0x0B).frame(50), 1) is None


def test_only_demand_pgns_are_handled(db):
    rx = _receiver(db)
    other = can.Message(arbitration_id=0x18FEF100, is_extended_id=True, data=bytes(8))
    standard = can.Message(arbitration_id=0x123, is_extended_id=False, data=bytes(8))
    assert not rx.handles(other) and not rx.handles(standard)
    assert rx.handles(DemandSender(db, source_address=0x33).frame(1))


@pytest.mark.parametrize(("policy", "expected"), [(Policy.RELEASE, 0.0), (Policy.HOLD, 60.0)])
def test_timeout_policy(db, policy, expected):
    rx, tx = _receiver(db, timeout_ms=100, policy=policy), DemandSender(db)
    rx.receive(tx.frame(60), 0)
    assert rx.pedal_pct(10) == pytest.approx(60) and rx.state(10) is DemandState.VALID  # 100 ms: not yet
    assert rx.state(11) is DemandState.TIMED_OUT
    assert rx.pedal_pct(11) == pytest.approx(expected)
    tx.counter = 9  # after a timeout any counter is taken as the new reference
    assert rx.receive(tx.frame(25), 30) is None
    assert rx.state(30) is DemandState.VALID and rx.pedal_pct(30) == pytest.approx(25)


def test_ebc1_brake_pedal_position_as_the_demand(db):
    rx = _receiver(db, source=Source.EBC1)
    m = db.get_message_by_name("EBC1")
    data = bytearray([0xFF] * 8)
    data[1] = round(40.0 / 0.4)
    frame = can.Message(arbitration_id=j1939.with_source(m.frame_id, 0x0B), is_extended_id=True, data=data)
    assert rx.handles(frame) and rx.receive(frame, 0) is None
    assert rx.pedal_pct(0) == pytest.approx(40.0)
    data[1] = 0xFB  # J1939 special value: out of range
    frame = can.Message(arbitration_id=frame.arbitration_id, is_extended_id=True, data=data)
    assert rx.receive(frame, 1) is Reason.RANGE
