"""``emulator simulate`` with the vehicle: its options, its CSV columns and its stop figures."""

from __future__ import annotations

import csv
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from helpers import REPO

from emulator.output import csv_trace
from emulator.vehicle import stops

FULL = "0:0,0.1:0,0.1:100"


def _simulate(*args: str) -> subprocess.CompletedProcess:
    cmd = [sys.executable, "-m", "emulator", "simulate", *args]
    return subprocess.run(cmd, capture_output=True, text=True, cwd=REPO, timeout=600)


def _read(path: Path) -> dict[str, np.ndarray]:
    with open(path, newline="") as f:
        rows = list(csv.reader(f))
    return {name: np.array([float(r[i]) for r in rows[1:]]) for i, name in enumerate(rows[0])}


def test_a_stop_prints_the_distance_and_mfdd_the_csv_shows(tmp_path):
    out = tmp_path / "r13.csv"
    r = _simulate("--pedal", FULL, "--duration", "8", "--v0-kmh", "80", "--csv", str(out))
    assert r.returncode == 0, r.stderr
    header = out.read_text().splitlines()[0].split(",")
    assert header == csv_trace.columns(vehicle=True, pedal=True)
    data = _read(out)
    v, x, t = data["v_kmh"] / 3.6, data["x_m"], data["t_s"]
    stopped = np.flatnonzero(v <= 0)[0]
    distance = x[stopped] - np.interp(0.1, t, x)
    line = next(s for s in r.stdout.splitlines() if s.startswith("stopped"))
    printed = float(re.search(r"in ([\d.]+) m", line)[1])
    assert printed == pytest.approx(distance, abs=0.01)
    mfdd = stops.mfdd(v, x, v[0])
    assert float(re.search(r"MFDD .* ([\d.]+) m/s\^2", line)[1]) == pytest.approx(mfdd, abs=0.01)
    assert set(data["valves_fl"]) == {0.0}
    assert re.search(r",0,0,0,0\r?$", out.read_text().splitlines()[-1])  # the bits as integers


def test_without_vehicle_options_the_csv_is_the_brakes_alone(tmp_path):
    out = tmp_path / "brake.csv"
    assert _simulate("--pedal", FULL, "--duration", "0.5", "--csv", str(out)).returncode == 0
    assert out.read_text().splitlines()[0].split(",") == csv_trace.columns(pedal=True)


def test_a_pressure_demand_moves_only_its_wheel(tmp_path):
    out = tmp_path / "pd.csv"
    r = _simulate("--pedal", "0:0", "--duration", "1", "--pressure-demand", "fl=0.1:300", "--csv", str(out))
    assert r.returncode == 0, r.stderr
    data = _read(out)
    late = data["t_s"] >= 0.5
    assert np.abs(data["pk1_kpa"][late] - 300).max() <= 15
    # the other front chamber shares the tee with fl's pipe: while fl's B closes (its 8 ms lag) a little
    # of the inlet's air goes back that way, and leaves by the brake valve's exhaust
    assert data["pk2_kpa"].max() < 10 and data["pk2_kpa"][late].max() < 1
    assert data["pk3_kpa"].max() < 1


def test_valves_or_setpoints_alone_need_no_pedal(tmp_path):
    """An electronic apply with no pedal, as an AEBS asks: the run is the one with the pedal at 0."""
    alone, released = tmp_path / "alone.csv", tmp_path / "released.csv"
    demand = ("--duration", "0.5", "--pressure-demand", "all=0.1:300")
    assert _simulate(*demand, "--csv", str(alone)).returncode == 0
    assert _simulate("--pedal", "0:0", *demand, "--csv", str(released)).returncode == 0
    assert alone.read_bytes() == released.read_bytes()
    assert _read(alone)["pk3_kpa"][-1] > 250  # it did apply
    r = _simulate("--duration", "0.5", "--v0-kmh", "30")  # no demand of any kind
    assert r.returncode == 2
    assert r.stderr == (
        "error: give the demand: --pedal or --plunger-mm (or --valves / --pressure-demand, "
        "which command the modulators with no pedal, --steer / --driver: a coasting turn, "
        "or --accel: a drive)\n"
    )
    turn = _simulate("--duration", "0.5", "--v0-kmh", "30", "--steer", "0:0,0.2:90", "--csv", str(alone))
    assert turn.returncode == 0, turn.stderr  # a steer alone is a coasting turn
    assert _read(alone)["r_degps"][-1] > 0.0


def test_a_valves_file_dumps_under_a_held_pedal(tmp_path):
    valves = tmp_path / "v.csv"
    valves.write_text("t_s,fl,fr,rl,rr\n0,0,0,0,0\n1,5,0,0,0\n")
    out = tmp_path / "dump.csv"
    r = _simulate("--pedal", "0:100", "--duration", "1.5", "--valves", str(valves), "--csv", str(out))
    assert r.returncode == 0, r.stderr
    data = _read(out)
    assert data["pk1_kpa"][data["t_s"] == 1.0][0] > 600 and data["pk1_kpa"][-1] < 5
    assert data["pk2_kpa"][-1] > 600
    assert set(data["valves_fl"][data["t_s"] >= 1.0]) == {5.0}


@pytest.mark.parametrize(
    ("content", "message"),
    [
        ("t,fl,fr,rl,rr\n0,0,0,0,0\n", ":1: expected the header t_s,fl,fr,rl,rr"),
        ("t_s,fl,fr,rl,rr\n0,0,0,0,9\n", ":2: rr '9': expected command bits 0-7"),
        ("t_s,fl,fr,rl,rr\n0,0,0,0,0\n0,1,0,0,0\n", ":3: t_s 0: expected increasing times"),
        ("t_s,fl,fr,rl,rr\n0,0,0\n", ":2: expected 5 values, got 3"),
        # the bus refuses inlet and exhaust at once: offline too (before: a row of 6 ran)
        (
            "t_s,fl,fr,rl,rr\n0,0,0,0,0\n1,6,0,0,0\n",
            ":3: fl '6': inlet and exhaust at once (6, 7) are refused",
        ),
        ("t_s,fl,fr,rl,rr\n0,0,0,7,0\n", ":2: rl '7': inlet and exhaust at once"),
    ],
)
def test_a_bad_valves_file_is_refused_naming_the_line(tmp_path, content, message):
    valves = tmp_path / "bad.csv"
    valves.write_text(content)
    r = _simulate("--pedal", "0:0", "--duration", "0.1", "--valves", str(valves))
    assert r.returncode == 2 and f"{valves}{message}" in r.stderr, r.stderr
    assert "Traceback" not in r.stderr


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--road", "wet", "--road-left", "ice"], "--road names both sides"),
        (["--road", "mud"], "unknown road surface 'mud'"),
        (["--vehicle", "bus"], "unknown vehicle 'bus'"),
        (["--v0-kmh", "400"], "initial speed 400 km/h"),
        (["--pressure-demand", "fx=0:100"], "unknown wheel 'fx'"),
        (["--abs", "reference", "--pressure-demand", "fl=0:100"], "--abs reference commands the valves"),
    ],
)
def test_bad_vehicle_options_are_refused_in_one_line(args, message):
    r = _simulate("--pedal", "0:0", "--duration", "0.1", *args)
    assert r.returncode == 2 and message in r.stderr, r.stderr
    assert "Traceback" not in r.stderr


def test_the_plot_has_the_vehicle_panels(tmp_path):
    png = tmp_path / "stop.png"
    r = _simulate(
        "--pedal", FULL, "--duration", "1", "--v0-kmh", "50", "--abs", "reference", "--plot", str(png)
    )
    assert r.returncode == 0, r.stderr
    from PIL import Image

    with Image.open(png) as image:
        assert image.format == "PNG" and image.size[1] > 1500  # six panels: the brake's four are 1210 px


def test_offline_and_the_bus_refuse_the_same_command_bits(db):
    """One rule: each value of the three bits is refused offline exactly where VALVE_COMMANDS' range
    in the DBC (which the bus receiver checks) leaves it out."""
    from emulator.model import commands

    for wheel in ("FL", "FR", "RL", "RR"):
        signal = db.get_message_by_name("VALVE_COMMANDS").get_signal_by_name(f"Valves{wheel}")
        on_the_bus = {b for b in commands.BITS if signal.minimum <= b <= signal.maximum}
        offline = {b for b in commands.BITS if commands.refusal(b) is None}
        assert offline == on_the_bus == {0, 1, 2, 3, 4, 5}


def test_the_figure_tells_left_from_right_names_the_commands_and_keeps_legends_off_the_traces(params):
    """Defect 13: coinciding left and right traces hid each other, the title named only the parameter
    set, legends sat on the 770 kPa traces, the commands were bits / 8, and there was no deceleration
    or slip panel."""
    from conftest import pedal_rows

    from emulator.cli.simulate import _vehicle_title
    from emulator.output import plot
    from emulator.runner.offline import AT_REST, simulate
    from emulator.testers.abs import ReferenceAbs
    from emulator.vehicle import stops
    from emulator.vehicle.parameters import load_vehicle, road
    from emulator.vehicle.setup import VehicleSetup

    setup = VehicleSetup(load_vehicle("truck-4x2-unloaded"), road("wet"), v0_kmh=60.0)
    rows = pedal_rows(params, FULL, 6.0)
    trace = simulate(
        params,
        rows,
        coeffs=setup.coefficients(params),
        v0_mps=setup.v0_mps,
        reference_abs=ReferenceAbs(0.01),
        until=AT_REST,
    )
    stop = stops.measure(trace.t, trace.y, trace.yh_m, trace.valve_inputs)
    title = _vehicle_title(setup, "reference", stop)
    assert title.startswith("truck-4x2-unloaded on wet, v0 60 km/h, grade 0 %, ABS reference: stopped in ")
    assert f"{stop.distance_m:.2f} m, MFDD {stop.mfdd_mps2:.2f} m/s^2" in title
    fig = plot.figure(trace, "run\n" + title, vehicle=True)
    try:
        axes = fig.axes
        labels = [a.get_ylabel() for a in axes]
        assert any("deceleration" in x for x in labels) and "slip [1]" in labels
        chambers = axes[0].get_lines()
        styles = {line.get_label(): (line.get_linestyle(), line.get_linewidth()) for line in chambers}
        assert styles["S1 front left"] != styles["S2 front right"]  # one drawn over the other stays seen
        assert styles["S3 rear left"] != styles["S4 rear right"]
        for a in axes:  # every legend beside its panel, never over a trace
            legend = a.get_legend()
            if legend is not None:
                box = legend.get_bbox_to_anchor().transformed(a.transAxes.inverted())
                assert box.x0 >= 1.0, a.get_ylabel()
        commands = next(a for a in axes if a.get_ylabel().startswith("modulator"))
        states = {t.get_text() for t in commands.get_legend().get_texts()}
        assert {"hold", "dump"} <= states <= {"hold", "apply", "dump", "other bits"}  # the ABS cycled
        assert [t.get_text() for t in commands.get_yticklabels()] == ["fl", "fr", "rl", "rr"]
    finally:
        import matplotlib.pyplot as plt

        plt.close(fig)
