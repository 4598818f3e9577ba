"""Scenarios in real time on udp_multicast: the same file and verdicts as offline, the demand sent by
the scenario itself or by another process (the EBS under test, --demand external)."""

from __future__ import annotations

import subprocess
import sys
import threading
from collections.abc import Callable

import can
import pytest
from helpers import EMULATOR, GROUP, REPO, free_port, udp_bus

from emulator.bus import dbc
from emulator.bus.tester import DemandSender


def _scenario_cmd(port: int, *args: str) -> list[str]:
    return [
        *EMULATOR,
        "scenario",
        *args,
        "--live",
        *udp_bus(port),
    ]


def _beside_ebs(cmd: list[str], port: int, ebs: Callable[[can.BusABC, threading.Event], None]):
    """Run ``cmd`` with ``ebs(bus, stop)`` in a thread on the same group and port, until ``cmd`` ends:
    (returncode, stdout, stderr)."""
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=REPO)
    bus = can.Bus(interface="udp_multicast", channel=GROUP, port=port)
    stop = threading.Event()
    thread = threading.Thread(target=ebs, args=(bus, stop), daemon=True)
    thread.start()
    try:
        out, err = proc.communicate(timeout=120)
    finally:
        stop.set()
        thread.join()
        bus.shutdown()
    return proc.returncode, out, err


@pytest.mark.realtime
def test_a_bundled_scenario_passes_live(tmp_path):
    port = free_port()
    cmd = _scenario_cmd(
        port,
        str(REPO / "scenarios" / "silent_ecu.yaml"),
        "--out",
        str(tmp_path),
        "--junit",
        str(tmp_path / "live.xml"),
    )
    result = subprocess.run(cmd, capture_output=True, text=True, timeout=120, cwd=REPO)
    assert result.returncode == 0, result.stdout + result.stderr
    assert "6 of 6 verdicts passed" in result.stdout
    frames = list(can.CanutilsLogReader(tmp_path / "silent-ecu.log"))
    assert any(m.arbitration_id == 0x0CFF100B for m in frames)  # the scenario's own demand, received
    assert not any(2.0 <= m.timestamp < 2.99 and (m.arbitration_id & 0xFF) == 0x80 for m in frames)


EXTERNAL = """\
name: external-demand
description: the EBS under test brakes; the scenario only injects a sensor offset
duration_s: 3.0
demand: {source: external}
faults:
  - {id: offset, kind: sensor_offset, sensor: pk3, offset: 50, start: 1.0}
expect:
  - {id: brakes-on-the-external-demand, kind: within, signals: [pk1_kpa, pk3_kpa], min: 300,
     during: [1.5, 3.0]}
  - {id: offset-on-the-bus, kind: within, signal: bus.CHAMBER_PRESSURES.PressureRL, min: 350,
     during: [1.5, 3.0]}
  - {id: demand-valid, kind: status, signal: DemandState, equals: 1, during: [1.0, 3.0]}
"""


@pytest.mark.realtime
def test_external_demand_from_another_process(tmp_path):
    path = tmp_path / "external.yaml"
    path.write_text(EXTERNAL)
    port = free_port()
    sender = DemandSender(dbc.load())

    def ebs(bus: can.BusABC, stop: threading.Event) -> None:  # 60 % every 10 ms until the scenario is over
        while not stop.wait(0.01):
            bus.send(sender.frame(60.0))

    rc, out, err = _beside_ebs(
        _scenario_cmd(port, str(path), "--demand", "external", "--out", str(tmp_path)), port, ebs
    )
    assert rc == 0, out + err
    assert "3 of 3 verdicts passed" in out


FIRST_DEMAND = """\
name: clock-at-first-demand
description: the scenario's clock starts at the EBS's first valid demand, which comes late
duration_s: 2.0
demand: {source: external}
faults:
  - {id: offset, kind: sensor_offset, sensor: pk3, offset: 50, start: 1.0}
expect:
  - {id: pedal-from-0, kind: within, signal: pedal_pct, min: 59.9, max: 60.1, during: [0.0, 2.0]}
  - {id: at-rest-at-0, kind: within, signal: pk1_kpa, max: 1, at: 0.0}
  - {id: no-fault-before-1, kind: within, signal: active_faults, equals: 0, during: [0.0, 0.99]}
  - {id: fault-from-1, kind: within, signal: active_faults, equals: 1, during: [1.0, 2.0]}
"""


@pytest.mark.realtime
def test_the_clock_starts_at_the_first_valid_demand_of_a_late_ebs(tmp_path):
    """The EBS starts braking only once it has seen LATE_FRAMES of the ECU's frames: the scenario's
    t = 0 is that demand's frame, so the pedal is on from row 0 and the fault's window moved with it."""
    late_frames = 150
    path = tmp_path / "first.yaml"
    path.write_text(FIRST_DEMAND)
    port = free_port()
    cmd = _scenario_cmd(
        port, str(path), "--demand", "external", "--clock", "first-demand", "--out", str(tmp_path)
    )
    db = dbc.load()
    sender, pressures = DemandSender(db), dbc.message(db, "CHAMBER_PRESSURES").frame_id
    seen = [0]

    def ebs(bus: can.BusABC, stop: threading.Event) -> None:  # brakes once the ECU has run a while
        while not stop.is_set() and seen[0] < late_frames:
            msg = bus.recv(timeout=0.1)
            seen[0] += msg is not None and msg.arbitration_id == pressures
        while not stop.wait(0.01):
            bus.send(sender.frame(60.0))

    rc, out, err = _beside_ebs(cmd, port, ebs)
    assert seen[0] == late_frames, "the EBS never saw the ECU run before it braked"
    assert rc == 0, out + err
    assert "4 of 4 verdicts passed" in out
    frames = list(can.CanutilsLogReader(tmp_path / "clock-at-first-demand.log"))
    times = [m.timestamp for m in frames]
    assert min(times) == 0.0 and max(times) <= 2.0 + 1e-9
    first_demand = next(m for m in frames if m.arbitration_id == sender.frame(0.0).arbitration_id)
    assert first_demand.timestamp == 0.0


@pytest.mark.realtime
def test_the_first_demand_clock_gives_up_with_one_line_when_no_demand_comes(tmp_path):
    path = tmp_path / "first.yaml"
    path.write_text(FIRST_DEMAND)
    port = free_port()
    cmd = _scenario_cmd(
        port,
        str(path),
        "--demand",
        "external",
        "--clock",
        "first-demand",
        "--start-timeout",
        "0.5",
        "--out",
        str(tmp_path),
    )
    result = subprocess.run(cmd, capture_output=True, text=True, timeout=120, cwd=REPO)
    assert result.returncode == 2, result.stdout + result.stderr
    assert "no valid BRAKE_DEMAND within 0.5 s: nothing was judged" in result.stderr
    assert "Traceback" not in result.stderr
    assert not (tmp_path / "clock-at-first-demand.csv").exists()


def test_the_first_demand_clock_is_refused_where_nothing_external_starts_it(tmp_path):
    bundled = str(REPO / "scenarios" / "silent_ecu.yaml")
    cmd = [sys.executable, "-m", "emulator", "scenario", bundled, "--clock", "first-demand"]
    result = subprocess.run(cmd, capture_output=True, text=True, timeout=60, cwd=REPO)
    assert result.returncode == 2
    assert "--clock first-demand needs --live" in result.stderr
    port = free_port()
    result = subprocess.run(
        _scenario_cmd(port, bundled, "--clock", "first-demand"),
        capture_output=True,
        text=True,
        timeout=60,
        cwd=REPO,
    )
    assert result.returncode == 2
    assert "silent_ecu.yaml sends its own demand" in result.stderr
