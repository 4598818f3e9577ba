"""Scenario runs end to end: verdicts, determinism, the outputs, the JUnit report, the exit status."""

from __future__ import annotations

import subprocess
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import can
import cantools
import numpy as np
import pytest
from helpers import REPO

from emulator.bus import dbc
from emulator.scenario import report
from emulator.scenario.loader import load_scenario
from emulator.scenario.runner import run_offline

BUNDLED = sorted((REPO / "scenarios").glob("*.yaml"))


def _emulator(*args: str, cwd: Path) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "emulator", *args], capture_output=True, text=True, cwd=cwd, timeout=600
    )


def test_same_file_gives_bit_identical_traces_and_the_same_verdicts(tmp_path):
    scn = load_scenario(REPO / "scenarios" / "sine_demand_noisy_sensor.yaml")
    runs = [run_offline(load_scenario(scn.file)) for _ in range(2)]
    outs = []
    for i, r in enumerate(runs):
        out = tmp_path / str(i)
        report.write_outputs(r, out, plot=False)
        outs.append(out)
    for suffix in (".csv", ".log"):
        a, b = (o / f"{scn.name}{suffix}" for o in outs)
        assert a.read_bytes() == b.read_bytes()
    assert np.array_equal(np.stack(runs[0].recording.states), np.stack(runs[1].recording.states))
    assert runs[0].verdicts == runs[1].verdicts


@pytest.fixture(scope="module")
def bundled_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("scenarios")
    result = _emulator(
        "scenario", *map(str, BUNDLED), "--junit", str(out / "out.xml"), "--out", str(out), cwd=REPO
    )
    return out, result


def test_bundled_scenarios_all_pass(bundled_run):
    _, result = bundled_run
    assert result.returncode == 0, result.stdout + result.stderr
    n = sum(len(load_scenario(p).expectations) for p in BUNDLED)
    assert f"{n} of {n} verdicts passed in {len(BUNDLED)} scenario(s)" in result.stdout


def test_an_offline_log_names_vcan0_as_canplayer_expects(bundled_run):
    """Offline there is no bus: the channel column is vcan0 (a live run's names its channel,
    tests/test_live_abs.py)."""
    out, _ = bundled_run
    channels = {line.split()[1] for line in (out / "chamber-leak.log").read_text().splitlines()}
    assert channels == {report.LOG_CHANNEL} == {"vcan0"}


def test_junit_has_one_testcase_per_expectation(bundled_run):
    out, _ = bundled_run
    root = ET.parse(out / "out.xml").getroot()
    cases = root.findall("./testsuite/testcase")
    expected = [f"{load_scenario(p).name}/{e.id}" for p in BUNDLED for e in load_scenario(p).expectations]
    assert sorted(c.get("name") for c in cases) == sorted(expected)
    assert root.findall(".//failure") == []
    assert root.get("tests") == str(len(expected)) and root.get("failures") == "0"


def test_outputs_per_scenario_are_readable_by_the_can_tools(bundled_run):
    out, _ = bundled_run
    db = dbc.load()
    scn = load_scenario(REPO / "scenarios" / "silent_ecu.yaml")
    frames = list(can.CanutilsLogReader(out / f"{scn.name}.log"))
    chamber = db.get_message_by_name("CHAMBER_PRESSURES")
    decoded = [
        db.decode_message(m.arbitration_id, m.data) for m in frames if m.arbitration_id == chamber.frame_id
    ]
    assert len(decoded) == round((scn.duration_s - 1.0) / 0.01) + 1  # one second silent
    assert not any(2.0 <= m.timestamp < 3.0 - 1e-9 for m in frames if m.arbitration_id == chamber.frame_id)
    header = (out / f"{scn.name}.csv").read_text().splitlines()[0].split(",")
    assert header[:3] == ["t_s", "pz1_kpa", "pz2_kpa"] and "sensor.pk4" in header
    # grouped: model, pedal, sensors, faults, the ECU's demand state and rejections, the bus's values
    groups = [
        "x4_mm",
        "pedal_pct",
        "sensor.pk1",
        "active_faults",
        "status.DemandState",
        "status.RejectedCrc",
        "bus.CHAMBER_PRESSURES.PressureFL",
        "bus.ROD_STROKES.StrokeRR",
    ]
    assert [header.index(g) for g in groups] == sorted(header.index(g) for g in groups)
    rows = [r.split(",") for r in (out / f"{scn.name}.csv").read_text().splitlines()[1:]]
    fl = [float(r[header.index("bus.CHAMBER_PRESSURES.PressureFL")]) for r in rows]
    model = [float(r[header.index("pk1_kpa")]) for r in rows]
    sent = [v for v in fl if v == v]  # not NaN: after the first frame
    assert all(v * 4 == round(v * 4) for v in sent)  # as sent: 0.25 kPa a bit, not the model's value
    assert any(abs(a - b) > 1e-3 for a, b in zip(fl[1:], model[1:], strict=True))
    silent = [fl[k] for k in range(len(rows)) if 2.0 < float(rows[k][0]) < 3.0]
    assert len(set(silent)) == 1  # held at the last value received while the ECU is silent
    assert (out / f"{scn.name}.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert isinstance(db, cantools.database.can.Database)


def test_a_failed_verdict_exits_1_and_is_a_junit_failure(tmp_path):
    text = (REPO / "scenarios" / "emergency_braking.yaml").read_text()
    text = text.replace("name: emergency-braking", "name: too-strict").replace("value: 600", "value: 790")
    path = tmp_path / "strict.yaml"
    path.write_text(text)
    result = _emulator(
        "scenario",
        str(path),
        "--junit",
        str(tmp_path / "j.xml"),
        "--out",
        str(tmp_path),
        "--no-plot",
        cwd=tmp_path,
    )
    assert result.returncode == 1
    assert "FAIL     too-strict/all-chambers-600kpa-in-0.5s" in result.stdout
    failures = ET.parse(tmp_path / "j.xml").getroot().findall(".//failure")
    assert len(failures) == 1 and "measured never" in failures[0].get("message")


def test_a_bad_file_stops_everything_before_running(tmp_path):
    good = REPO / "scenarios" / "silent_ecu.yaml"
    bad = tmp_path / "bad.yaml"
    bad.write_text(good.read_text().replace("kind: silent,", "kind: quiet,"))
    result = _emulator("scenario", str(good), str(bad), "--out", str(tmp_path / "o"), cwd=tmp_path)
    assert result.returncode == 2
    assert result.stderr.startswith(f"error: {bad}:") and "faults[0].kind: 'quiet'" in result.stderr
    assert not (tmp_path / "o").exists()  # nothing ran, nothing written


def test_the_summary_reports_the_commands_wall_time(tmp_path):
    """Before: 26 scenarios took 27 s and the summary said 6.32 s, the integration's share alone. Now
    the last line is the command's wall time, start-up and outputs included."""
    import re
    import time

    from helpers import run_emulator

    t0 = time.perf_counter()
    proc = run_emulator(
        "scenario", "scenarios/chamber_leak.yaml", "scenarios/silent_ecu.yaml", "--out", str(tmp_path)
    )
    measured = time.perf_counter() - t0
    assert proc.returncode == 0, proc.stderr
    runs = float(re.search(r"the runs took ([0-9.]+) s", proc.stdout)[1])
    wall = float(re.search(r"^wall time ([0-9.]+) s \(start-up, runs, outputs\)$", proc.stdout, re.M)[1])
    assert runs < wall <= measured + 0.05  # more than the runs, less than the process (printed to 0.1 s)


def test_a_vehicle_scenarios_csv_has_simulates_columns_and_its_signals_can_be_judged(tmp_path):
    """Before: a vehicle scenario's CSV had no v_kmh, x_m, slip, friction or valve column, none of
    WHEEL_SPEEDS, VEHICLE_MOTION or EMULATOR_TRUTH, and v_kmh was refused as an expectation's signal.
    One list of signals now: simulate's columns, then the sensors and the bus."""
    import csv

    from emulator.output import csv_trace
    from emulator.scenario import report
    from emulator.scenario.loader import load_scenario
    from emulator.scenario.runner import run_offline

    path = tmp_path / "stop.yaml"
    path.write_text(
        "name: stop\nduration_s: 6\nvehicle: {set: truck-4x2-loaded, road: dry, v0_kmh: 60}\n"
        'demand: {breakpoints: "0:0,0.5:0,0.5:100"}\n'
        "expect:\n"
        "  - {id: v0, kind: within, signal: v_kmh, equals: 60, at: 0}\n"
        "  - {id: wheel, kind: within, signal: bus.WHEEL_SPEEDS.WheelSpeedFL, min: 59.9, max: 60.1,"
        " at: 0.2}\n"
        "  - {id: truth, kind: within, signal: bus.EMULATOR_TRUTH.VehicleSpeed, min: 0, max: 60.1}\n"
        "  - {id: stop, kind: stops_within, max: 40}\n"
    )
    result = run_offline(load_scenario(path))
    v = {x.id: x for x in result.verdicts}
    assert all(x.passed for x in result.verdicts), result.verdicts
    report.write_outputs(result, tmp_path, plot=False, log=False)
    with open(tmp_path / "stop.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    assert set(csv_trace.columns(vehicle=True, pedal=True)) <= set(rows[0])
    for name in (
        "bus.WHEEL_SPEEDS.WheelSpeedFL",
        "bus.VEHICLE_MOTION.LongitudinalAccel",
        "bus.EMULATOR_TRUTH.Distance",
    ):
        assert name in rows[0], name
    # the distance column agrees with the stop verdict's figure (from the first brake demand)
    x = np.array([float(r["x_m"]) for r in rows])
    demand = np.flatnonzero(np.array([float(r["pedal_pct"]) for r in rows]) > 0)[0]
    measured = float(v["stop"].measured.removesuffix(" m"))
    assert x[-1] - x[demand] == pytest.approx(measured, abs=0.01)


def test_a_vehicle_signal_in_a_scenario_without_the_vehicle_is_refused(tmp_path):
    from emulator.scenario.document import ScenarioError
    from emulator.scenario.loader import load_scenario

    path = tmp_path / "brake.yaml"
    path.write_text(
        'name: brake\nduration_s: 1\ndemand: {breakpoints: "0:50"}\n'
        "expect:\n  - {id: v, kind: within, signal: v_kmh, max: 1}\n"
    )
    with pytest.raises(ScenarioError, match=r"brake.yaml:5: expect\[0\]: v_kmh: a signal of the vehicle"):
        load_scenario(path)


def test_a_scenarios_figure_draws_each_expectation_in_its_kinds_style_labelled_by_id():
    """Before: every expectation the same black dashed line, each labelled "expect <id>" alike."""
    import matplotlib.pyplot as plt

    from emulator.scenario import report
    from emulator.scenario.loader import load_scenario
    from emulator.scenario.runner import run_offline

    scn = load_scenario(REPO / "scenarios" / "chamber_leak.yaml")
    fig = report.figure(run_offline(scn))
    try:
        marks = {c.get_label(): c for c in fig.axes[0].collections if "(" in str(c.get_label())}
        drawn = {e.id: e.kind for e in scn.expectations if e.kind in report.KIND_STYLES}
        assert set(marks) == {f"{i} ({k})" for i, k in drawn.items()} and len(drawn) >= 3
        style = {k: tuple(map(str, marks[f"{i} ({k})"].get_linestyle())) for i, k in drawn.items()}
        assert style["within"] != style["reaches"]
        colors = {tuple(c.get_colors()[0]) for c in marks.values()}
        assert len(colors) == len(marks)  # one colour each
    finally:
        plt.close(fig)
