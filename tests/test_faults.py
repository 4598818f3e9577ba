"""Sensor, bus and demand faults through the pipeline: each changes what it should and nothing else.

Every test runs a short scenario offline with the fault and the same scenario
without it, and compares model traces, sensor readings and the frames on the bus.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import yaml

from emulator.bus import dbc, e2e
from emulator.bus.demand import DemandState
from emulator.faults.catalogue import CATALOGUE, MESSAGES
from emulator.scenario.document import parse as parse_document
from emulator.scenario.loader import parse as parse_scenario
from emulator.scenario.runner import run_offline

DB = dbc.load()
BASE = {
    "name": "fault-probe",
    "description": "a held application with one fault from 1 s to 2 s",
    "duration_s": 3.0,
    "demand": {"breakpoints": "0:0,0.2:0,0.25:60,2.5:60,2.55:0"},
    "expect": [{"id": "runs", "kind": "within", "signal": "pedal_pct", "min": 0}],
}
START, END = 1.0, 2.0
ROWS = slice(round(START / 0.01) + 1, round(END / 0.01))


def _run(fault: dict | None = None, **changes):
    doc = dict(BASE, **changes)
    if fault is not None:
        doc["faults"] = [dict(fault, id="f", start=START, end=END)]
    scn = parse_scenario(parse_document(yaml.safe_dump(doc), Path("probe.yaml")))
    return run_offline(scn, DB).recording


@pytest.fixture(scope="module")
def healthy():
    return _run()


def _frames(rec, name: str) -> list:
    key = (DB.get_message_by_name(name).frame_id >> 8) & 0x3FFFF
    return [(t, m) for t, m in rec.bus if (m.arbitration_id >> 8) & 0x3FFFF == key]


def _in_window(frames) -> list:
    return [(t, m) for t, m in frames if START <= t < END]


def _model_same(rec, healthy) -> None:
    for name in ("pk1_kpa", "pk3_kpa", "pk4_kpa", "pz1_kpa"):
        assert np.array_equal(rec.column(name), healthy.column(name)), name


# --- sensors ---------------------------------------------------------------------------------------


def test_sensor_stuck_reads_constant_while_the_model_moves(healthy):
    rec = _run(
        {"kind": "sensor_stuck", "sensor": "pk4"}, demand={"breakpoints": "0:0,0.2:0,0.25:60,1.5:60,1.55:0"}
    )
    stuck = rec.column("sensor.pk4")[ROWS]
    model = rec.column("pk4_kpa")[ROWS]
    assert np.ptp(stuck) == 0.0 and np.ptp(model) > 100.0
    assert stuck[0] == pytest.approx(rec.column("pk4_kpa")[ROWS.start - 1])  # the reading at the start
    assert np.array_equal(rec.column("sensor.pk3"), rec.column("pk3_kpa"))  # the other sensors follow
    assert np.ptp(rec.column("bus.CHAMBER_PRESSURES.PressureRR")[ROWS]) == 0.0


def test_sensor_stuck_at_a_given_value():
    rec = _run({"kind": "sensor_stuck", "sensor": "pz1", "value": 123.0})
    assert np.all(rec.column("sensor.pz1")[ROWS] == 123.0)
    assert np.all(rec.column("bus.CIRCUIT_PRESSURES_1.PressureZ1")[ROWS] == 123.0)


@pytest.mark.parametrize(
    ("fault", "expect"),
    [
        ({"kind": "sensor_offset", "offset": 25.0}, lambda m, t: m + 25.0),
        ({"kind": "sensor_gain", "gain": 0.5}, lambda m, t: 0.5 * m),
        ({"kind": "sensor_drift", "rate": 40.0}, lambda m, t: m + 40.0 * (t - START)),
    ],
)
def test_sensor_offset_gain_drift(healthy, fault, expect):
    rec = _run(dict(fault, sensor="pk1"))
    t = rec.t[ROWS]
    assert np.allclose(rec.column("sensor.pk1")[ROWS], expect(rec.column("pk1_kpa")[ROWS], t), atol=1e-9)
    outside = np.r_[0 : ROWS.start - 1, ROWS.stop + 1 : rec.n_rows]
    assert np.array_equal(rec.column("sensor.pk1")[outside], rec.column("pk1_kpa")[outside])
    _model_same(rec, healthy)


def test_sensor_noise_is_seeded(healthy):
    a = _run({"kind": "sensor_noise", "sensor": "pk2", "sigma": 5.0, "seed": 7})
    b = _run({"kind": "sensor_noise", "sensor": "pk2", "sigma": 5.0, "seed": 7})
    c = _run({"kind": "sensor_noise", "sensor": "pk2", "sigma": 5.0, "seed": 8})
    noise = a.column("sensor.pk2")[ROWS] - a.column("pk2_kpa")[ROWS]
    assert np.array_equal(a.column("sensor.pk2"), b.column("sensor.pk2"))
    assert not np.array_equal(a.column("sensor.pk2"), c.column("sensor.pk2"))
    assert abs(noise.mean()) < 3 * 5.0 / np.sqrt(noise.size)
    assert 0.7 * 5.0 < noise.std() < 1.3 * 5.0
    _model_same(a, healthy)


@pytest.mark.parametrize(
    ("kind", "raw"),
    [("sensor_dropout", 0xFFF), ("sensor_error", 0xFE0), ("sensor_out_of_range", 4001)],
)
def test_sensor_indications_on_the_bus(kind, raw):
    rec = _run({"kind": kind, "sensor": "pk3"})
    assert np.all(np.isnan(rec.column("sensor.pk3")[ROWS]))
    sig = DB.get_message_by_name("CHAMBER_PRESSURES").get_signal_by_name("PressureRL")
    for _t, m in _in_window(_frames(rec, "CHAMBER_PRESSURES")):
        word = int.from_bytes(bytes(m.data), "little")
        assert (word >> sig.start) & 0xFFF == raw
        assert e2e.crc_ok(m.data)
    # the application pressure (J1939 B) is computed from the sensors that still read
    assert np.allclose(rec.column("sensor.application")[ROWS], rec.column("sensor.pk4")[ROWS])


# --- bus -------------------------------------------------------------------------------------------


def test_drop_all_removes_the_message_and_only_it(healthy):
    rec = _run({"kind": "drop", "message": "ROD_STROKES"})
    assert _in_window(_frames(rec, "ROD_STROKES")) == []
    assert len(_in_window(_frames(rec, "CHAMBER_PRESSURES"))) == 100
    assert len(_frames(rec, "ROD_STROKES")) == len(_frames(healthy, "ROD_STROKES")) - 100
    _model_same(rec, healthy)


def test_drop_every_nth_and_at_a_seeded_rate():
    every = _run({"kind": "drop", "message": "CHAMBER_PRESSURES", "mode": "every", "n": 4})
    assert len(_in_window(_frames(every, "CHAMBER_PRESSURES"))) == 75
    rate = [
        _run({"kind": "drop", "message": "CHAMBER_PRESSURES", "mode": "rate", "rate": 0.3, "seed": s})
        for s in (1, 1, 2)
    ]
    kept = [len(_in_window(_frames(r, "CHAMBER_PRESSURES"))) for r in rate]
    assert kept[0] == kept[1]  # seeded: the same frames
    assert all(50 <= k <= 90 for k in kept)  # about 70 of 100 kept


def test_delay_holds_frames():
    rec = _run({"kind": "delay", "message": "CIRCUIT_PRESSURES_2", "delay_ms": 50})
    healthy = _run()
    times = [t for t, _ in _frames(rec, "CIRCUIT_PRESSURES_2")]
    assert len(times) == len(_frames(healthy, "CIRCUIT_PRESSURES_2"))  # none lost: released after the fault
    assert not any(START <= t < START + 0.05 - 1e-9 for t in times)  # the first 50 ms held back
    sent = [bytes(m.data) for _, m in _frames(rec, "CIRCUIT_PRESSURES_2")]
    assert sent == [
        bytes(m.data) for _, m in _frames(healthy, "CIRCUIT_PRESSURES_2")
    ]  # same content, in order


def test_duplicate_sends_twice():
    rec = _run({"kind": "duplicate", "message": "CHAMBER_PRESSURES"})
    assert len(_in_window(_frames(rec, "CHAMBER_PRESSURES"))) == 200


def test_freeze_counter_keeps_the_crc_right():
    rec = _run({"kind": "freeze_counter", "message": "CHAMBER_PRESSURES"})
    frames = _in_window(_frames(rec, "CHAMBER_PRESSURES"))
    counters = {bytes(m.data)[6] & 0x0F for _, m in frames}
    assert len(counters) == 1
    assert all(e2e.crc_ok(m.data) for _, m in frames)


def test_corrupt_crc():
    rec = _run({"kind": "corrupt_crc", "message": "CHAMBER_PRESSURES"})
    assert not any(e2e.crc_ok(m.data) for _, m in _in_window(_frames(rec, "CHAMBER_PRESSURES")))
    assert all(e2e.crc_ok(m.data) for _, m in _in_window(_frames(rec, "CIRCUIT_PRESSURES_1")))


def test_silent_ecu_sends_nothing(healthy):
    rec = _run({"kind": "silent", "message": "all"})
    ours = [m for t, m in rec.bus if START <= t < END and (m.arbitration_id & 0xFF) == 0x80]
    assert ours == []
    _model_same(rec, healthy)


def test_babble_floods_with_top_priority():
    rec = _run({"kind": "babble", "frame_id": 0, "per_frame": 5})
    babble = [m for t, m in rec.bus if m.arbitration_id == 0]
    assert len(babble) == 5 * 100


def test_wrong_dlc():
    rec = _run({"kind": "wrong_dlc", "message": "EMULATOR_STATUS", "dlc": 3})
    assert {len(m.data) for _, m in _in_window(_frames(rec, "EMULATOR_STATUS"))} == {3}
    assert {len(m.data) for _, m in _frames(rec, "CHAMBER_PRESSURES")} == {8}


# --- demand ----------------------------------------------------------------------------------------


def test_demand_loss_triggers_the_timeout_policy():
    rec = _run({"kind": "demand_loss"})
    state = rec.column("status.DemandState")
    assert np.all(state[round(1.2 / 0.01) : round(2.0 / 0.01)] == int(DemandState.TIMED_OUT))
    assert rec.column("pedal_pct")[round(1.5 / 0.01)] == 0.0  # release policy
    assert rec.column("pk1_kpa")[round(1.9 / 0.01)] < 5.0
    assert rec.column("pedal_pct")[round(2.2 / 0.01)] == pytest.approx(60.0)  # back once frames arrive


def test_corrupt_crc_of_the_demand_is_rejected_and_counted():
    rec = _run({"kind": "corrupt_crc", "message": "BRAKE_DEMAND"})
    # one demand frame a frame while it lasts; the last EMULATOR_REJECTS (every 100 ms) holds the count
    assert rec.column("status.RejectedCrc")[-1] == round((END - START) / 0.01)


def test_a_wheel_sensor_dropout_reads_zero_while_the_wheel_turns():
    rec = _run(
        {"kind": "wheel_sensor_dropout", "sensor": "wrl"},
        vehicle={"v0_kmh": 40},
        demand={"breakpoints": "0:0"},
    )
    coasting = rec.column("sensor.wfl")
    assert np.all(coasting > 39.0)  # the truck coasts at 40 km/h
    assert np.all(rec.column("sensor.wrl")[ROWS] == 0.0)
    assert rec.column("sensor.wrl")[ROWS.start - 2] == pytest.approx(coasting[ROWS.start - 2], abs=0.01)
    assert rec.column("sensor.wrl")[ROWS.stop + 1] == pytest.approx(coasting[ROWS.stop + 1], abs=0.01)


def test_every_kind_in_the_catalogue_has_a_test_here():
    tested = {
        "wheel_sensor_dropout",
        "sensor_stuck",
        "sensor_offset",
        "sensor_gain",
        "sensor_drift",
        "sensor_noise",
        "sensor_dropout",
        "sensor_error",
        "sensor_out_of_range",
        "drop",
        "delay",
        "duplicate",
        "freeze_counter",
        "corrupt_crc",
        "silent",
        "babble",
        "wrong_dlc",
        "demand_loss",
    }
    pneumatic = {k for k, v in CATALOGUE.items() if v.seam == "parameters"}  # test_fault_physics/_vehicle
    assert tested | pneumatic == set(CATALOGUE)
    assert set(MESSAGES) <= {m.name for m in DB.messages}
