"""Verdicts that cannot mislead: a J1939 indicator is never a pass unless asked for, measured values
keep the digits that decide, and a failure says when it began."""

from __future__ import annotations

import textwrap

import pytest

from emulator.scenario.loader import load_scenario
from emulator.scenario.runner import run_offline

HEAD = """\
name: verdicts
description: probe
duration_s: 3.0
demand:
  breakpoints: "0:0,0.5:0,0.6:60,3:60"
"""


def _result(tmp_path, faults: str, expect: str):
    path = tmp_path / "v.yaml"
    path.write_text(HEAD + textwrap.dedent(faults) + textwrap.dedent(expect))
    return run_offline(load_scenario(path))


def _run(tmp_path, faults: str, expect: str):
    return {v.id: v for v in _result(tmp_path, faults, expect).verdicts}


def test_an_error_indicator_never_passes_a_bound(tmp_path):
    v = _run(
        tmp_path,
        """\
        faults:
          - {id: err, kind: sensor_error, sensor: pk4, start: 2.0}
        """,
        """\
        expect:
          - {id: bound, kind: within, signal: bus.CHAMBER_PRESSURES.PressureRR, min: 250, during: [2.5, 3.0]}
          - {id: asked, kind: within, signal: bus.CHAMBER_PRESSURES.PressureRR, indicator: error,
             during: [2.5, 3.0]}
          - {id: before, kind: within, signal: bus.CHAMBER_PRESSURES.PressureRR, min: 250, during: [1.5, 1.9]}
        """,
    )
    assert not v["bound"].passed and "J1939 error" in v["bound"].measured
    assert v["asked"].passed and v["before"].passed


def test_measured_values_keep_the_digits_that_decide(tmp_path):
    v = _run(
        tmp_path,
        """\
        faults:
          - {id: stuck, kind: sensor_stuck, sensor: pk1, value: 300.000001, start: 1.0}
        """,
        """\
        expect:
          - {id: hair, kind: within, signal: sensor.pk1, max: 300, during: [2.0, 3.0]}
        """,
    )
    assert not v["hair"].passed
    assert "300.000001" in v["hair"].measured  # 6 significant digits would say 300, inside the bound


def test_a_failure_gives_the_time_of_the_first_violation(tmp_path):
    result = _result(
        tmp_path,
        "",
        """\
        expect:
          - {id: low, kind: within, signal: pk1_kpa, max: 100, during: [0.0, 3.0]}
          - {id: never, kind: never_exceeds, signal: pk3_kpa, max: 100}
        """,
    )
    rec = result.recording
    for verdict, signal in zip(result.verdicts, ("pk1_kpa", "pk3_kpa"), strict=True):
        assert not verdict.passed
        first = int((rec.column(signal) > 100 + 1e-9).argmax())  # the first row above the bound
        assert f"first outside at {first * rec.frame_s:g} s" in verdict.measured


@pytest.mark.parametrize(
    ("expect", "message"),
    [
        ("{id: e, kind: within, signal: pk1_kpa, indicator: error}", "indicators are sent on the bus"),
        (
            "{id: e, kind: within, signal: bus.B.BrakePrimaryPressure, indicator: error, min: 1}",
            "give indicator alone",
        ),
        ("{id: e, kind: within, signal: bus.B.BrakePrimaryPressure, indicator: broken}", "expected one of"),
    ],
)
def test_indicator_mistakes_are_refused(tmp_path, expect, message):
    from emulator.scenario.document import ScenarioError

    path = tmp_path / "v.yaml"
    path.write_text(HEAD + f"expect:\n  - {expect}\n")
    with pytest.raises(ScenarioError, match=message):
        load_scenario(path)


def test_a_message_the_dbc_starts_later_is_judged_from_its_start(tmp_path):
    """EMULATOR_REJECTS and EBC2 start after the first frame (the DBC's GenMsgStartDelayTime): a
    window from 0 judges them from their first frame, not as missing before it; a window wholly before
    that has nothing to judge; and a message that never comes still fails from when it was due."""
    result = _result(
        tmp_path,
        "",
        """\
        expect:
          - {id: whole, kind: within, signal: status.RejectedCrc, equals: 0}
          - {id: wheels, kind: never_exceeds, signal: bus.EBC2.FrontAxleSpeed, max: 1}
          - {id: early, kind: within, signal: status.RejectedCrc, equals: 0, at: 0}
        """,
    )
    v = {x.id: x for x in result.verdicts}
    assert v["whole"].passed and v["wheels"].passed
    assert not v["early"].passed and "no value" in v["early"].measured
    db, rec = result.recording.db, result.recording
    for signal, message in (("status.RejectedCrc", "EMULATOR_REJECTS"), ("bus.EBC2.FrontAxleSpeed", "EBC2")):
        start = db.get_message_by_name(message).dbc.attributes["GenMsgStartDelayTime"].value
        assert start > 0  # (else this test shows nothing)
        column = rec.column(signal)
        first = round(start / 1e3 / rec.frame_s)
        assert all(x != x for x in column[:first]) and column[first] == column[first]  # NaN, then a value

    silent = _result(
        tmp_path,
        """\
        faults:
          - {id: quiet, kind: silent, start: 0.0}
        """,
        """\
        expect:
          - {id: whole, kind: within, signal: status.RejectedCrc, equals: 0}
        """,
    )
    (verdict,) = silent.verdicts
    start = db.get_message_by_name("EMULATOR_REJECTS").dbc.attributes["GenMsgStartDelayTime"].value
    assert not verdict.passed and f"first outside at {start / 1e3:g} s" in verdict.measured


def test_reaches_needs_a_crossing_not_a_value_already_past_the_level(tmp_path):
    """Defect: a leak on pk1 that never took it below 577 kPa passed 'reaches 500 after the leak ends'
    at 0.000 s, because the value was already above 500 there. A crossing starts on the near side."""
    result = _result(
        tmp_path,
        """\
        faults:
          - {id: fl-leak, kind: leak, at: pk1, diameter_mm: 1, start: 1.5, end: 2.0}
        """,
        """\
        expect:
          - {id: past, kind: reaches, signal: pk1_kpa, value: 100, after: "fault_end:fl-leak", within: 0.5}
          - {id: below, kind: reaches, signal: pk1_kpa, value: 100, direction: falling,
             after: "fault_end:fl-leak", within: 0.5}
          - {id: rises, kind: reaches, signal: pk1_kpa, value: 100, after: demand_start, within: 0.5}
        """,
    )
    v = {x.id: x for x in result.verdicts}
    pk1 = result.recording.column("pk1_kpa")
    at_end = pk1[round(2.0 / result.recording.frame_s)]
    assert at_end > 100  # the premise: above the level when the leak ends
    assert not v["past"].passed and "already above 100" in v["past"].measured
    assert not v["below"].passed and v["below"].measured.startswith("never")  # it never falls to 100
    assert v["rises"].passed  # from 0 at the demand's start: a real crossing


def test_slip_and_lock_verdicts_fail_on_a_run_that_never_moves(tmp_path):
    """Nothing to judge is no pass: a truck at 20 km/h has no slip above 50 km/h to bound, and no wheel
    that could lock above it (before: both passed, "max slip 0.000", "longest lock 0.00 s")."""
    path = tmp_path / "standing.yaml"
    path.write_text(
        HEAD
        + textwrap.dedent("""\
        vehicle: {v0_kmh: 20}
        expect:
          - {id: slip, kind: slip_within, max: 0.2, above_kmh: 50}
          - {id: locks, kind: no_wheel_locked, above_kmh: 50}
        """)
    )
    v = {x.id: x for x in run_offline(load_scenario(path)).verdicts}
    assert not v["slip"].passed and "never above 50 km/h" in v["slip"].measured
    assert not v["locks"].passed and "never above 50 km/h" in v["locks"].measured
