"""Scenario validation: every kind of mistake is refused before anything runs, naming the file,
the line, the key path, the value and what was expected."""

from __future__ import annotations

import textwrap
from pathlib import Path

import pytest

from emulator.bus import dbc
from emulator.scenario.document import ScenarioError
from emulator.scenario.loader import load_scenario

GOOD = """\
name: probe
description: a probe
duration_s: 2.0
demand:
  breakpoints: "0:0,0.5:0,0.6:50"
faults:
  - {id: leak, kind: leak, at: pk1, diameter_mm: 2, start: 1.0}
expect:
  - {id: e, kind: within, signal: pk1_kpa, min: 0}
"""


def _write(tmp_path: Path, text: str, name: str = "s.yaml") -> Path:
    path = tmp_path / name
    path.write_text(textwrap.dedent(text))
    return path


def _error(tmp_path: Path, text: str) -> str:
    path = _write(tmp_path, text)
    with pytest.raises(ScenarioError) as info:
        load_scenario(path)
    return str(info.value).replace(str(path), "s.yaml")


def test_a_parameter_outside_the_validity_range_names_the_file_once_and_the_key_that_forces_it(tmp_path):
    text = GOOD.replace("duration_s: 2.0\n", "duration_s: 2.0\nparameters:\n  long_pipe_m: 12\n")
    message = _error(tmp_path, text)
    assert message.count("s.yaml") == 1 and message.startswith("s.yaml:5: parameters.long_pipe_m: ")
    assert "force: true" in message and "--force" not in message and "force=True" not in message
    text = text.replace("parameters:", "force: true\nparameters:")
    assert load_scenario(_write(tmp_path, text)).params.si("pipes.pipe5_length") == 12.0


def test_the_description_is_optional_as_in_a_campaign(tmp_path):
    scn = load_scenario(_write(tmp_path, GOOD.replace("description: a probe\n", "")))
    assert scn.description == ""


def test_pressures_in_psi(tmp_path):
    from emulator.model.units import PSI_PA

    text = GOOD.replace(
        "{id: e, kind: within, signal: pk1_kpa, min: 0}",
        "{id: e, kind: within, signal: pk1_kpa, min: '60 psi', max: '7 bar'}",
    )
    text = text.replace("duration_s: 2.0\n", "duration_s: 2.0\nparameters:\n  supply.p_s: 100 psi\n")
    scn = load_scenario(_write(tmp_path, text))
    assert scn.expectations[0].args["min"] == pytest.approx(60 * PSI_PA / 1e3)  # 413.685 kPa
    assert scn.expectations[0].args["max"] == pytest.approx(700.0)
    assert scn.params.si("supply.p_s") == pytest.approx(100 * PSI_PA)
    assert pytest.approx(6894.757293168) == PSI_PA  # the definition: 0.45359237 kg g0 per (0.0254 m)^2
    bad = GOOD.replace("signal: pk1_kpa, min: 0}", "signal: x1_mm, min: '60 psi'}")
    assert "expected a number" in _error(tmp_path, bad)


def test_within_takes_equals_as_documented(tmp_path):
    text = GOOD.replace(
        "{id: e, kind: within, signal: pk1_kpa, min: 0}",
        "{id: e, kind: within, signal: active_faults, equals: 0, during: [0, 0.5]}",
    )
    scn = load_scenario(_write(tmp_path, text))
    assert scn.expectations[0].args == {"signals": ["active_faults"], "equals": 0.0, "during": (0.0, 0.5)}


def test_the_good_file_loads(tmp_path):
    scn = load_scenario(_write(tmp_path, GOOD))
    assert scn.name == "probe" and scn.faults[0].params == {"at": "pk1", "diameter_mm": 2}


def test_parameter_overrides_and_the_long_pipe_shorthand(tmp_path):
    text = GOOD + "parameters: {long_pipe_m: 7.5, supply.p_s: 700}\n"
    scn = load_scenario(_write(tmp_path, text))
    assert scn.name == "probe"  # the overrides leave the name alone
    assert [scn.params.si(f"pipes.pipe{n}_length") for n in (5, 6, 8, 9)] == [7.5] * 4
    assert scn.params.si("supply.p_s") == pytest.approx(700e3)


CASES = [
    ("yaml", GOOD.replace("duration_s: 2.0", "duration_s: [2.0"), "s.yaml:4: not valid YAML"),
    ("empty", "", "s.yaml:1: the file is empty"),
    ("top-level", "- 1\n- 2\n", "s.yaml:1: (top level): [1, 2]: expected a mapping with keys name,"),
    (
        "unknown-key",
        GOOD + "colour: red\n",
        "s.yaml:10: colour: unknown key (expected one of name, description,",
    ),
    ("twice", GOOD + "name: again\n", "s.yaml:10: name: given twice"),
    ("missing", GOOD.replace("name: probe\n", ""), "s.yaml:1: (top level): missing key 'name'"),
    ("name", GOOD.replace("name: probe", "name: 'a b'"), "s.yaml:1: name: 'a b': expected a name of letters"),
    (
        "duration",
        GOOD.replace("duration_s: 2.0", "duration_s: -1"),
        "s.yaml:3: duration_s: -1: expected a number > 0 and <= 604800 s",
    ),
    (
        "duration-frames",
        GOOD.replace("duration_s: 2.0", "duration_s: 2.005"),
        "s.yaml:3: duration_s: 2.005: expected a whole number of 10 ms frames",
    ),
    (
        "duration-type",
        GOOD.replace("duration_s: 2.0", "duration_s: two"),
        "s.yaml:3: duration_s: 'two': expected a number > 0 and <= 604800 s",
    ),
    (
        "param-unknown",
        GOOD + "parameters: {pipes.nope: 3}\n",
        "s.yaml:10: parameters.pipes.nope: unknown parameter",
    ),
    (
        "param-bound",
        GOOD + "parameters: {pipes.pipe5_length: 12}\n",
        "s.yaml:10: parameters.pipes.pipe5_length: ",
    ),
    (
        "two-timelines",
        GOOD.replace('  breakpoints: "0:0,0.5:0,0.6:50"', '  breakpoints: "0:0"\n  csv: x.csv'),
        "s.yaml:4: demand: expected exactly one timeline: breakpoints, segments, csv, candump, log (found 2)",
    ),
    (
        "breakpoint",
        GOOD.replace('"0:0,0.5:0,0.6:50"', '"0:0,1:abc"'),
        "s.yaml:5: demand.breakpoints: breakpoint 2 '1:abc' is not 'seconds:%' with two numbers",
    ),
    (
        "breakpoint-order",
        GOOD.replace('"0:0,0.5:0,0.6:50"', '"0:0,1:10,0.5:20"'),
        "s.yaml:5: demand.breakpoints: breakpoint 3 '0.5:20': time 0.5 s is before the previous breakpoint's 1 s",
    ),
    (
        "breakpoint-range",
        GOOD.replace('"0:0,0.5:0,0.6:50"', '"0:0,1:120"'),
        "s.yaml:5: demand.breakpoints: breakpoint 2 '1:120': 120 % is outside 0 to 100 %",
    ),
    (
        "segment-key",
        GOOD.replace('  breakpoints: "0:0,0.5:0,0.6:50"', "  segments:\n    - hold: 1\n    - jump: 3"),
        "s.yaml:7: demand.segments[1].jump: unknown key (expected one of hold, step, ramp, sine)",
    ),
    (
        "ramp-missing",
        GOOD.replace('  breakpoints: "0:0,0.5:0,0.6:50"', "  segments:\n    - ramp: {to: 50}"),
        "s.yaml:6: demand.segments[0].ramp: missing key 'over'",
    ),
    (
        "sine-range",
        GOOD.replace(
            '  breakpoints: "0:0,0.5:0,0.6:50"',
            "  segments:\n    - sine: {mean: 80, amplitude: 30, period: 1, for: 2}",
        ),
        "s.yaml:6: demand.segments[0].sine.amplitude: 30: mean +- amplitude must stay within 0-100 %",
    ),
    (
        "csv-missing",
        GOOD.replace('  breakpoints: "0:0,0.5:0,0.6:50"', "  csv: nowhere.csv"),
        "s.yaml:5: demand.csv: 'nowhere.csv': no such file",
    ),
    (
        "fault-kind",
        GOOD.replace("kind: leak,", "kind: lek,"),
        "s.yaml:7: faults[0].kind: 'lek': expected a fault kind (leak,",
    ),
    (
        "fault-value",
        GOOD.replace("diameter_mm: 2", "diameter_mm: -1"),
        "s.yaml:7: faults[0].diameter_mm: -1: expected a number from 0.01 to 30 mm",
    ),
    (
        "fault-choice",
        GOOD.replace("at: pk1", "at: pk9"),
        "s.yaml:7: faults[0].at: 'pk9': expected one of pz1, pz2,",
    ),
    (
        "fault-param",
        GOOD.replace("at: pk1,", "at: pk1, colour: red,"),
        "s.yaml:7: faults[0].colour: unknown key (expected one of id, kind, start, end, at, diameter_mm)",
    ),
    (
        "fault-missing",
        GOOD.replace("at: pk1, ", ""),
        "s.yaml:7: faults[0]: at: missing (leak needs it: one of pz1,",
    ),
    (
        "fault-end",
        GOOD.replace("start: 1.0}", "start: 1.0, end: 0.5}"),
        "s.yaml:7: faults[0].end: 0.5: expected a number >= 1 and <= 2 s",
    ),
    (
        "fault-start",
        GOOD.replace("start: 1.0}", "start: 5}"),
        "s.yaml:7: faults[0].start: 5: expected a number >= 0 and <= 2 s",
    ),
    (
        "fault-id",
        GOOD.replace("  - {id: leak,", "  - {id: leak, kind: leak, at: pk2, diameter_mm: 1}\n  - {id: leak,"),
        "s.yaml:8: faults[1].id: 'leak': given to two faults",
    ),
    (
        "expect-kind",
        GOOD.replace("kind: within, signal", "kind: about, signal"),
        "s.yaml:9: expect[0].kind: 'about': expected one of within, never_exceeds, reaches, frame_rate, status",
    ),
    (
        "expect-signal",
        GOOD.replace("signal: pk1_kpa", "signal: pk9_kpa"),
        "s.yaml:9: expect[0].signal: 'pk9_kpa': expected a signal (<state>_kpa,",
    ),
    ("expect-bound", GOOD.replace(", min: 0}", "}"), "s.yaml:9: expect[0]: expected min, max or equals"),
    (
        "expect-empty-interval",
        GOOD.replace(", min: 0}", ", min: 400, max: 300}"),
        "s.yaml:9: expect[0].max: 300: below min 400 (no value could pass)",
    ),
    (
        "expect-equals-and-bound",
        GOOD.replace(", min: 0}", ", min: 1, equals: 0}"),
        "s.yaml:9: expect[0].equals: give equals alone, or min and max",
    ),
    (
        "rate-empty-interval",
        GOOD.replace(
            "{id: e, kind: within, signal: pk1_kpa, min: 0}",
            "{id: e, kind: frame_rate, message: B, min_hz: 2, max_hz: 1}",
        ),
        "s.yaml:9: expect[0].max_hz: 1: below min_hz 2",
    ),
    (
        "reaches-level",
        GOOD.replace(
            "kind: within, signal: pk1_kpa, min: 0", "kind: reaches, signal: pk1_kpa, after: 0.5, within: 1"
        ),
        "s.yaml:9: expect[0]: expected value or fraction_of_final (one of them)",
    ),
    (
        "reaches-event",
        GOOD.replace(
            "kind: within, signal: pk1_kpa, min: 0",
            "kind: reaches, signal: pk1_kpa, value: 1, after: 'fault:nope', within: 1",
        ),
        "s.yaml:9: expect[0].after: 'fault:nope': no fault has the id 'nope'",
    ),
    (
        "frame-rate",
        GOOD.replace("kind: within, signal: pk1_kpa, min: 0", "kind: frame_rate, message: NOPE, min_hz: 1"),
        "s.yaml:9: expect[0].message: 'NOPE': expected one of BRAKE_DEMAND,",
    ),
    (
        "during",
        GOOD.replace("min: 0}", "min: 0, during: [0, 1, 2]}"),
        "s.yaml:9: expect[0].during: [0, 1, 2]: expected two times [from, to]",
    ),
    (
        "no-expectations",
        GOOD.split("expect:")[0] + "expect: []\n",
        "s.yaml:8: expect: expected at least one expectation",
    ),
    (
        "external-timeline",
        GOOD.replace("demand:\n", "demand:\n  source: external\n"),
        "s.yaml:6: demand.breakpoints: an external demand comes from the EBS under test: give no timeline",
    ),
]


@pytest.mark.parametrize(("text", "message"), [c[1:] for c in CASES], ids=[c[0] for c in CASES])
def test_mistakes_are_refused_with_where_and_what(tmp_path, text, message):
    assert _error(tmp_path, text).startswith(message)


def test_csv_rows_are_checked_with_their_line(tmp_path):
    (tmp_path / "d.csv").write_text("t,percent\n0,0\n0.5,abc\n")
    text = GOOD.replace('  breakpoints: "0:0,0.5:0,0.6:50"', "  csv: d.csv")
    msg = _error(tmp_path, text)
    assert msg == f"{tmp_path / 'd.csv'}:3: '0.5,abc': expected two numbers t,percent"


def test_candump_without_demand_frames(tmp_path):
    (tmp_path / "d.log").write_text("(1.000000) vcan0 0CFF2080#0000000000000000\n")
    text = GOOD.replace('  breakpoints: "0:0,0.5:0,0.6:50"', "  candump: d.log")
    assert "no BRAKE_DEMAND frames" in _error(tmp_path, text)
    (tmp_path / "d.log").write_text("not a candump line\n")
    assert _error(tmp_path, text).startswith(
        f"{tmp_path / 'd.log'}:1: 'not a candump line': expected a candump -L line"
    )


def test_bundled_scenarios_are_valid():
    paths = sorted(Path(__file__).resolve().parents[1].glob("scenarios/*.yaml"))
    assert len(paths) >= 12
    names = [load_scenario(p).name for p in paths]
    assert len(set(names)) == len(names)
    for path, name in zip(paths, names, strict=True):  # each as its file says
        assert f"name: {name}\n" in path.read_text()


@pytest.mark.parametrize("suffix", [".asc", ".blf"])
def test_a_demand_log_in_asc_or_blf_replays_as_its_candump(tmp_path, suffix):
    """`emulator run --log` writes .log, .asc and .blf: the same demand frames, written by the
    emulator's own BusLog in each format, replay alike (to the formats' time resolution)."""
    from emulator.bus.tester import DemandSender
    from emulator.output.buslog import BusLog
    from emulator.scenario import timeline

    db = dbc.load()
    sender = DemandSender(db)
    frames = []
    for n, pct in enumerate([0, 20, 40, 60, 80, 100, 100, 50, 0]):
        m = sender.frame(float(pct))
        m.timestamp = 1000.0 + 0.01 * n
        frames.append(m)
    logs = {}
    for s in (".log", suffix):
        log = BusLog(tmp_path / f"d{s}", channel="vcan0")
        for m in frames:
            log(m)
        log.close()
        logs[s] = timeline.read_log(tmp_path / f"d{s}", db)
    a, b = logs[".log"].frames, logs[suffix].frames
    assert len(a) == len(b) == len(frames)
    for (ta, ma), (tb, mb) in zip(a, b, strict=True):
        assert tb == pytest.approx(ta, abs=1e-5) and ma.arbitration_id == mb.arbitration_id
        assert bytes(ma.data) == bytes(mb.data)


def test_a_demand_log_of_another_kind_is_refused(tmp_path):
    from emulator.scenario import timeline

    (tmp_path / "d.trc").write_text("x")
    with pytest.raises(ScenarioError, match=r"d.trc: .trc: expected a bus log \(.log, .asc, .blf\)"):
        timeline.read_log(tmp_path / "d.trc", dbc.load())


def test_numbers_as_a_person_writes_them_yaml_1_2(tmp_path):
    """Before: 'duration_s: 8e0' was refused as text (YAML 1.1 wants a dot before the exponent)."""
    text = (
        GOOD.replace("duration_s: 2.0", "duration_s: 2e0")
        .replace("diameter_mm: 2,", "diameter_mm: 2E0,")
        .replace("start: 1.0}", "start: 1e-0}")
        .replace("min: 0}", "min: 1.5e+1}")
        + "parameters:\n  long_pipe_m: 75e-1\n"
    )
    scn = load_scenario(_write(tmp_path, text))
    assert scn.duration_s == 2.0 and scn.params.si("pipes.pipe5_length") == 7.5
    assert scn.expectations[0].args["min"] == 15.0
    assert scn.faults[0].params["diameter_mm"] == 2.0 and scn.faults[0].start_s == 1.0
    # what is text stays text
    assert "'e5': expected a number" in _error(tmp_path, GOOD.replace("duration_s: 2.0", "duration_s: e5"))


def test_a_campaign_matrix_takes_yaml_1_2_numbers(tmp_path):
    from emulator.scenario.campaign import load_campaign

    scenarios = Path(__file__).resolve().parents[1] / "scenarios"
    path = _write(
        tmp_path,
        f"name: c\nscenarios: [{scenarios}/chamber_leak.yaml]\nmatrix:\n  parameters:\n    long_pipe_m: [5e0, 75e-1]\n",
        "c.yaml",
    )
    cases = load_campaign(path).cases
    assert [dict(c.overrides)["long_pipe_m"] for c in cases] == [5.0, 7.5]
