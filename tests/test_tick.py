"""The pipeline tick in simulated time: demand in, pressures out, cadence, E2E, determinism."""

from __future__ import annotations

import can
import numpy as np
import pytest

from emulator.bus import e2e
from emulator.bus.demand import DemandConfig, Policy
from emulator.bus.tester import DemandSender, decode
from emulator.model.states import S
from emulator.pipeline.tick import build, frames_now, tick
from emulator.runner.offline import simulate

PROFILE = [0.0] * 10 + [100.0] * 100 + [0.0] * 100  # pedal per frame


def _run(params, db, pedal, *, send=None, config=None):
    """Tick through ``pedal`` (per frame); returns decoded frames per tick (index = frame of the state)."""
    ecu = build(params, db, demand=config)
    tester = DemandSender(db)
    first = frames_now(ecu)  # packing is sending: each call advances the alive counters
    out = [[d for m in first if (d := decode(db, m))]]
    raw = [first]
    for n, p in enumerate(pedal):
        rx = [tester.frame(p)] if send is None or send(n) else []
        frames = tick(ecu, rx)
        raw.append(frames)
        out.append([d for m in frames if (d := decode(db, m))])
    return ecu, out, raw


def _series(out, name, signal):
    return np.array([next(d[signal] for n, d in frames if n == name) for frames in out])


def test_pressures_follow_the_demand(params, db):
    _, out, _ = _run(params, db, PROFILE)
    fl, rr = _series(out, "CHAMBER_PRESSURES", "PressureFL"), _series(out, "CHAMBER_PRESSURES", "PressureRR")
    assert fl[:11].max() == 0.0  # demand of frame 10 is applied over [t10, t11)
    assert fl[110] > 700 and rr[110] > 700
    assert fl[-1] < 5 and rr[-1] < 5


def test_chamber_frames_equal_the_offline_trace_quantised(params, db):
    _, out, _ = _run(params, db, PROFILE)
    rows = np.array([p / 100 * params.si("input.yh_full") for p in [*PROFILE, 0.0]])
    trace = simulate(params, rows)
    pa = params.si("air.p_a")
    for sig, state in (("PressureFL", S.pk1), ("PressureRL", S.pk3)):
        sent = _series(out, "CHAMBER_PRESSURES", sig)
        model = np.clip((trace.y[:, state] - pa) / 1e3, 0, 1000)
        assert np.abs(sent - model).max() <= 0.125 + 1e-9  # half the 0.25 kPa resolution


def test_cadence_counters_and_crcs(params, db):
    ecu, out, raw = _run(params, db, PROFILE)
    names = [[n for n, _ in frames] for frames in out]
    assert all(n.count("CHAMBER_PRESSURES") == 1 for n in names)  # every 10 ms frame
    status_frames = [k for k, n in enumerate(names) if "EMULATOR_STATUS" in n]
    assert status_frames == list(range(0, len(out), 10))  # every 100 ms
    frame_ms = ecu.tx.period_ms
    for name in ecu.tx.names:  # each at its cycle from its start delay, read here from cantools' DBC
        m = db.get_message_by_name(name)
        delay = m.dbc.attributes.get("GenMsgStartDelayTime")
        start = 0 if delay is None else delay.value
        sent = [k for k, n in enumerate(names) if name in n]
        assert sent == list(range(start // frame_ms, len(out), m.cycle_time // frame_ms)), name
    # spread: a frame carries the 10 ms messages and at most one slower one (and DM1 once a second)
    fast = [n for n in ecu.tx.names if db.get_message_by_name(n).cycle_time == frame_ms]
    slow_per_frame = [sum(n in ecu.tx.names and n not in fast for n in frame) for frame in names]
    assert max(slow_per_frame) == 1 and min(slow_per_frame) == 0
    counters = _series(out, "CHAMBER_PRESSURES", "Counter").astype(int)
    assert np.all(np.diff(counters) % 16 == 1)
    for frames in raw:
        for m in frames:
            if (decode(db, m) or ("",))[0] in (
                "CHAMBER_PRESSURES",
                "CIRCUIT_PRESSURES_1",
                "CIRCUIT_PRESSURES_2",
                "ROD_STROKES",
            ):
                assert e2e.crc_ok(m.data)
    sim = [next(d["SimTime"] for n, d in out[k] if n == "EMULATOR_STATUS") for k in status_frames]
    assert sim == pytest.approx([k * 0.01 for k in status_frames])


def test_deterministic(params, db):
    _, _, a = _run(params, db, PROFILE)
    _, _, b = _run(params, db, PROFILE)
    assert [[bytes(m.data) for m in f] for f in a] == [[bytes(m.data) for m in f] for f in b]


@pytest.mark.parametrize(("policy", "hold"), [(Policy.RELEASE, False), (Policy.HOLD, True)])
def test_demand_loss_applies_the_timeout_policy(params, db, policy, hold):
    pedal = [100.0] * 150
    _, out, _ = _run(params, db, pedal, send=lambda n: n < 60, config=DemandConfig(policy=policy))
    status = [next(d for n, d in f if n == "EMULATOR_STATUS") for f in out[::10]]
    assert [s["DemandState"] for s in status[1:6]] == [1] * 5
    assert status[-1]["DemandState"] == 2  # timed out, and says so
    fl = _series(out, "CHAMBER_PRESSURES", "PressureFL")
    assert (fl[-1] > 700) == hold and (fl[-1] < 50) == (not hold)


def test_hostile_frames_are_counted_and_ignored(params, db):
    ecu = build(params, db)
    tester = DemandSender(db)
    garbage = [
        can.Message(arbitration_id=0x1FFFFFFF, is_extended_id=True, data=bytes(8)),
        can.Message(arbitration_id=0x7FF, is_extended_id=False, data=b"\x01"),
    ]
    bad = tester.frame(100)
    bad.data[7] ^= 0xFF
    for _ in range(5):
        tick(ecu, [*garbage, bad])
    frames = tick(ecu, [])
    while "EMULATOR_REJECTS" not in ecu.tx.due(ecu.frame):  # up to its next frame (every 100 ms)
        frames = tick(ecu, [])
    rejects = dict(decode(db, m) for m in frames)["EMULATOR_REJECTS"]
    assert rejects["RejectedCrc"] == 5 and ecu.demand.rejected["crc"] == 5
    assert ecu.ignored == 10 and ecu.last_pedal_pct == 0.0
