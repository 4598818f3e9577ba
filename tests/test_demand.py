"""Every rejection reason, the E2E resynchronisation, the timeout policies, EBC1 as the demand."""

from __future__ import annotations

import can
import pytest

from emulator.bus import e2e, j1939
from emulator.bus.demand import DemandConfig, DemandReceiver, DemandState, Policy, Reason, Source
from emulator.bus.tester import DemandSender


def _receiver(db, **kw) -> DemandReceiver:
    return DemandReceiver(db, DemandConfig(**kw))


def _synced(db, pedal: float = 10.0, **kw) -> tuple[DemandReceiver, DemandSender, int]:
    """A receiver that has taken a demand: the reference frame and N=2 in sequence; the next frame index."""
    rx, tx = _receiver(db, **kw), DemandSender(db)
    resync = rx.config.e2e_resync
    for n in range(resync + 1):
        assert rx.receive(tx.frame(pedal), n) is (None if n == resync else Reason.SYNC)
    return rx, tx, resync + 1


def test_valid_sequence_is_used_after_n_in_sequence_frames(db):
    rx, tx = _receiver(db), DemandSender(db)
    assert rx.state(0) is DemandState.NEVER
    pedal = []
    for n, expected in enumerate([Reason.SYNC, Reason.SYNC, None]):
        assert rx.receive(tx.frame(42.5), n) is expected
        pedal.append(rx.pedal_pct(n))
    assert pedal == [0.0, 0.0, pytest.approx(42.5)]
    for n in range(3, 20):
        assert rx.receive(tx.frame(42.5), n) is None
    assert (
        rx.accepted == 18
        and rx.syncing == 2
        and sum(rx.rejected.values()) == 0
        and rx.pedal_pct(20) == pytest.approx(42.5)
    )
    assert rx.state(20) is DemandState.VALID


@pytest.mark.parametrize("resync", [1, 2, 5])
def test_resync_count_is_configurable(db, resync):
    rx, tx = _receiver(db, e2e_resync=resync), DemandSender(db)
    verdicts = [rx.receive(tx.frame(20.0), n) for n in range(resync + 2)]
    assert verdicts == [Reason.SYNC] * resync + [None, None]  # the reference, then N in sequence
    assert rx.state(resync) is DemandState.VALID


def test_wrong_dlc(db):
    rx, tx = _receiver(db), DemandSender(db)
    m = tx.frame(50)
    short = can.Message(arbitration_id=m.arbitration_id, is_extended_id=True, data=m.data[:7])
    assert rx.receive(short, 0) is Reason.DLC
    assert rx.pedal_pct(0) == 0.0 and rx.state(0) is DemandState.NEVER


def test_bad_crc_keeps_the_last_good_demand(db):
    rx, tx, n = _synced(db, 30)
    bad = tx.frame(90)
    bad.data[7] ^= 0x55
    assert rx.receive(bad, n) is Reason.CRC
    assert rx.pedal_pct(n) == pytest.approx(30)
    # The failed frame took one counter value: the next step is 2, a lost frame, not an error.
    assert rx.receive(tx.frame(31), n + 1) is None
    assert rx.machine.lost == 1 and rx.pedal_pct(n + 1) == pytest.approx(31)


def test_repeated_counter(db):
    rx, tx, n = _synced(db, 10)
    tx.counter = (tx.counter - 1) % 16
    assert rx.receive(tx.frame(80), n) is Reason.REPEATED
    assert rx.pedal_pct(n) == pytest.approx(10)
    assert rx.receive(tx.frame(20), n + 1) is None  # the next counter follows
    assert rx.pedal_pct(n + 1) == pytest.approx(20)


def test_a_jump_loses_sync_and_needs_n_frames_again(db):
    rx, tx, n = _synced(db, 10)
    tx.counter = (tx.counter + 4) % 16  # a step of 5 > MaxDeltaCounter 3
    assert rx.receive(tx.frame(70), n) is Reason.JUMPED
    assert rx.state(n) is DemandState.RESYNC and rx.pedal_pct(n) == 0.0  # the release policy applies
    assert rx.receive(tx.frame(70), n + 1) is Reason.SYNC
    assert rx.receive(tx.frame(70), n + 2) is None
    assert rx.pedal_pct(n + 2) == pytest.approx(70) and rx.machine.sync_losses == 1


@pytest.mark.parametrize("step", [2, 3])
def test_a_small_loss_is_no_error(db, step):
    rx, tx, n = _synced(db, 10)
    tx.counter = (tx.counter + step - 1) % 16
    assert rx.receive(tx.frame(55), n) is None
    assert rx.machine.lost == step - 1 and rx.pedal_pct(n) == pytest.approx(55)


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
    rx = _receiver(db, allowed_sources=frozenset({0x0B}), e2e_resync=1)
    good, other = DemandSender(db, source_address=0x0B), DemandSender(db, source_address=0x27)
    assert rx.receive(good.frame(50), 0) is Reason.SYNC
    assert rx.receive(other.frame(50), 1) is Reason.SENDER  # another node's counter is not ours
    assert rx.receive(good.frame(50), 2) is None


def test_only_demand_pgns_are_handled(db):
    rx = _receiver(db)
    other = can.Message(arbitration_id=0x18FEF100, is_extended_id=True, data=bytes(8))
    standard = can.Message(arbitration_id=0x123, is_extended_id=False, data=bytes(8))
    assert not rx.handles(other) and not rx.handles(standard)
    assert rx.handles(DemandSender(db, source_address=0x33).frame(1))


@pytest.mark.parametrize(("policy", "expected"), [(Policy.RELEASE, 0.0), (Policy.HOLD, 60.0)])
def test_timeout_policy(db, policy, expected):
    rx, tx, n = _synced(db, 60, timeout_ms=100, policy=policy)
    last = n - 1
    assert rx.pedal_pct(last + 10) == pytest.approx(60) and rx.state(last + 10) is DemandState.VALID
    assert rx.state(last + 11) is DemandState.TIMED_OUT  # 110 ms without a demand used
    assert rx.pedal_pct(last + 11) == pytest.approx(expected)
    tx.counter = 9  # after a timeout the first frame sets a new reference, then N more in sequence
    assert [rx.receive(tx.frame(25), 30 + k) for k in range(3)] == [Reason.JUMPED, Reason.SYNC, None]
    assert rx.state(31) is DemandState.VALID and rx.pedal_pct(32) == pytest.approx(25)


def test_ebc1_brake_pedal_position_as_the_demand(db):
    rx = _receiver(db, source=Source.EBC1)  # no counter: used at once
    m = db.get_message_by_name("EBC1")
    data = bytearray([0xFF] * 8)
    data[1] = round(40.0 / 0.4)
    frame = can.Message(arbitration_id=j1939.with_source(m.frame_id, 0x0B), is_extended_id=True, data=data)
    assert rx.handles(frame) and rx.receive(frame, 0) is None
    assert rx.pedal_pct(0) == pytest.approx(40.0)
    data[1] = 0xFB  # J1939 special value: out of range
    frame = can.Message(arbitration_id=frame.arbitration_id, is_extended_id=True, data=data)
    assert rx.receive(frame, 1) is Reason.RANGE
