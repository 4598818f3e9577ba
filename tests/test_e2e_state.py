"""The E2E receive state machine: the stuck counter, the lost frames, the window, and an independent
model of the machine checked against the real one on random streams."""

from __future__ import annotations

import random

import can
import numpy as np
import pytest
from e2e_model import QUERY, model_used

from emulator.bus import e2e
from emulator.bus.demand import DemandConfig, DemandState, Reason
from emulator.bus.e2e_state import Check, E2EConfig, E2EReceiver, Phase
from emulator.bus.tester import DemandSender, decode
from emulator.pipeline.tick import build, frames_now, tick


def _stuck(tester: DemandSender, pedal: float, counter: int) -> can.Message:
    tester.counter = counter
    return tester.frame(pedal)


def _bad_crc(msg: can.Message) -> can.Message:
    data = bytearray(msg.data)
    data[e2e.CRC_BYTE] ^= 0xA5
    return can.Message(arbitration_id=msg.arbitration_id, is_extended_id=True, data=data)


def _chambers(db, frames) -> float | None:
    for m in frames:
        d = decode(db, m)
        if d and d[0] == "CHAMBER_PRESSURES":
            return max(d[1][s] for s in ("PressureFL", "PressureFR", "PressureRL", "PressureRR"))
    return None


def _signal(db, frames, name: str, signal: str) -> float:
    return next(d[1][signal] for m in frames if (d := decode(db, m)) and d[0] == name)


def _status(db, frames) -> dict | None:
    for m in frames:
        d = decode(db, m)
        if d and d[0] == "EMULATOR_STATUS":
            return d[1]
    return None


def test_a_stuck_counter_releases_the_brakes_and_keeps_them_released(params, db):
    """The issue's case: a valid demand, 2 s of bad CRCs (the demand times out), then PedalPosition
    100 % with the counter stuck at 3 and a correct CRC, for 3 s."""
    ecu, tester = build(params, db), DemandSender(db)
    for _ in range(105):  # about 1 s of 40 %; the last good counter is 104 % 16 = 8
        tick(ecu, [tester.frame(40.0)])
    applied = _chambers(db, frames_now(ecu))
    for _ in range(200):
        tick(ecu, [_bad_crc(tester.frame(40.0))])
    assert ecu.demand.state(ecu.frame) is DemandState.TIMED_OUT
    before = dict(ecu.demand.rejected)
    highest, states = 0.0, set()
    for _ in range(300):
        frames = tick(ecu, [_stuck(tester, 100.0, 3)])
        highest = max(highest, _chambers(db, frames))
        if (s := _status(db, frames)) is not None:
            states.add(s["DemandState"])
    assert applied > 3 * 60.0  # the valid demand did brake
    assert highest < 60.0, f"the stuck sender braked to {highest} kPa"
    new = {r: ecu.demand.rejected[r] - before[r] for r in before}
    # The first stuck frame sets the counter reference (out of sequence with the last good one);
    # every one after it repeats it.
    assert new[Reason.REPEATED] == 299 and new[Reason.JUMPED] == 1
    assert states == {int(DemandState.RESYNC)}  # frames arrive but are not used, and the status says so


def test_a_stuck_counter_in_a_valid_stream_loses_sync(params, db):
    ecu, tester = build(params, db), DemandSender(db)
    for _ in range(50):
        tick(ecu, [tester.frame(60.0)])
    stuck = (tester.counter - 1) % 16  # the last counter sent: every frame from here repeats it
    pedal = []
    for _ in range(100):
        tick(ecu, [_stuck(tester, 60.0, stuck)])
        pedal.append(ecu.last_pedal_pct)
    limit = DemandConfig().e2e_max_errors
    # The errors allowed in the window keep the last good demand; one more loses the sync: released.
    assert pedal[:limit] == [60.0] * limit and set(pedal[limit:]) == {0.0}
    assert ecu.demand.machine.sync_losses == 1


def test_every_other_frame_lost_holds_the_demand_steady(params, db):
    """Frames at 50 Hz with a counter step of 2: lost frames, not a wrong sequence."""
    ecu, tester = build(params, db), DemandSender(db)
    for n in range(300):
        frame = tester.frame(60.0)
        tick(ecu, [frame] if n % 2 == 0 else [])
    pedal = []
    p22 = []
    for n in range(300):
        frame = tester.frame(60.0)
        frames = tick(ecu, [frame] if n % 2 == 0 else [])
        pedal.append(ecu.last_pedal_pct)
        p22.append(_signal(db, frames, "CIRCUIT_PRESSURES_2", "PressureP22"))
    assert set(pedal) == {60.0}
    assert np.ptp(p22) <= 0.25  # steady to the sensor's resolution
    assert ecu.demand.rejected[Reason.JUMPED] == 0 and ecu.demand.machine.lost == 299
    assert ecu.demand.state(ecu.frame) is DemandState.VALID


def test_a_single_bad_frame_keeps_the_demand(params, db):
    ecu, tester = build(params, db), DemandSender(db)
    for _ in range(20):
        tick(ecu, [tester.frame(50.0)])
    tick(ecu, [_bad_crc(tester.frame(50.0))])
    assert ecu.last_pedal_pct == 50.0
    tick(ecu, [tester.frame(51.0)])
    assert ecu.last_pedal_pct == 51.0 and ecu.demand.machine.sync_losses == 0


def test_errors_in_the_window_lose_sync_and_it_recovers():
    cfg = E2EConfig(resync=2, max_delta=3, window=10, max_errors=2, timeout_frames=10)
    m = E2EReceiver(cfg)
    counter = 0
    frame = 0

    def good() -> Check:
        nonlocal counter, frame
        counter = (counter + 1) % 16
        frame += 1
        return m.receive(frame, counter).check

    for _ in range(5):
        good()
    assert m.phase is Phase.VALID
    for _ in range(2):  # an error, then 8 good frames, then another error: two in the window, allowed
        frame += 1
        m.error(frame)
    assert m.phase is Phase.VALID
    frame += 1
    m.error(frame)  # the third error in 10 frames
    assert m.phase is Phase.SYNC and m.sync_losses == 1
    assert [good(), good(), good()] == [Check.SYNC, Check.OK, Check.OK]


def test_control_style_machine_takes_the_first_frame_and_refuses_repeats():
    m = E2EReceiver(E2EConfig(resync=0, timeout_frames=None))
    assert m.receive(0, 7) == (Check.SYNC, True)
    assert m.receive(500, 7) == (Check.REPEATED, False)
    assert m.receive(900, 8) == (Check.OK, True)
    assert m.receive(901, 1) == (Check.WRONG_SEQUENCE, True)  # N = 0: the new reference is used at once


@pytest.mark.parametrize(
    "kw",
    [
        {"resync": -1},
        {"max_delta": 0},
        {"max_delta": 15},
        {"window": 0},
        {"max_errors": 10, "window": 10},
        {"timeout_frames": 0},
    ],
)
def test_bad_configuration_is_refused(kw):
    with pytest.raises(ValueError, match="E2E"):
        E2EConfig(**kw)


# The independent model (tests/e2e_model.py), checked against the machine on random streams.


def _random_stream(rng: random.Random, length: int) -> list[tuple[int, int | None]]:
    """Frames with a mix of good steps, losses, repeats, jumps, failures and silences."""
    events, frame, counter = [], 0, rng.randrange(16)
    for _ in range(length):
        r = rng.random()
        frame += 1 if r > 0.05 else rng.randrange(2, 30)
        r = rng.random()
        if r < 0.55:
            counter = (counter + 1) % 16
        elif r < 0.65:
            counter = (counter + rng.randrange(2, 4)) % 16
        elif r < 0.75:
            pass  # repeated
        elif r < 0.82:
            counter = rng.randrange(16)
        else:
            events.append((frame, None))
            continue
        events.append((frame, counter))
    return events


@pytest.mark.parametrize(
    "cfg",
    [
        E2EConfig(),
        E2EConfig(resync=1),
        E2EConfig(resync=0, timeout_frames=None),
        E2EConfig(resync=4, max_delta=1, window=5, max_errors=0, timeout_frames=3),
    ],
)
def test_the_machine_agrees_with_an_independent_model(cfg):
    rng = random.Random(1939)
    for _ in range(40):
        events = _random_stream(rng, 500)
        m = E2EReceiver(cfg)
        got = [(m.error(f) if c is None else m.receive(f, c)).used for f, c in events]
        assert got == model_used(events, cfg)
        queries = [(f, c) for f, c in events] + [(events[-1][0] + k, QUERY) for k in range(1, 30)]
        m2 = E2EReceiver(cfg)
        got2 = [
            m2.in_use(f) if c is QUERY else (m2.error(f) if c is None else m2.receive(f, c)).used
            for f, c in queries
        ]
        assert got2 == model_used(queries, cfg)
        assert any(got) and not all(got)  # the streams exercise both outcomes
