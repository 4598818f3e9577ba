"""Scenarios in real time on udp_multicast: the same file and verdicts as offline, the demand sent by
the scenario itself or by another process (the EBS under test, --demand external)."""

from __future__ import annotations

import random
import subprocess
import sys
import threading
from pathlib import Path

import can

from emulator.bus import dbc
from emulator.bus.tester import DemandSender

GROUP = "239.74.163.2"
REPO = Path(__file__).resolve().parents[1]


def _scenario_cmd(port: int, *args: str) -> list[str]:
    return [sys.executable, "-m", "emulator", "scenario", *args, "--live", "--interface", "udp_multicast",
            "--channel", GROUP, "--bus-kwargs", f"port={port}"]  # fmt: skip


def test_a_bundled_scenario_passes_live(tmp_path):
    port = random.randint(40000, 59999)
    cmd = _scenario_cmd(port, str(REPO / "scenarios" / "silent_ecu.yaml"), "--out", str(tmp_path), "--junit",
                        str(tmp_path / "live.xml"))  # fmt: skip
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


def test_external_demand_from_another_process(tmp_path):
    path = tmp_path / "external.yaml"
    path.write_text(EXTERNAL)
    port = random.randint(40000, 59999)
    proc = subprocess.Popen(_scenario_cmd(port, str(path), "--demand", "external", "--out", str(tmp_path)),
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=REPO)  # fmt: skip
    bus = can.Bus(interface="udp_multicast", channel=GROUP, port=port)
    sender = DemandSender(dbc.load())
    stop = threading.Event()

    def ebs() -> None:  # 60 % every 10 ms until the scenario is over
        while not stop.wait(0.01):
            bus.send(sender.frame(60.0))

    thread = threading.Thread(target=ebs, daemon=True)
    thread.start()
    try:
        out, err = proc.communicate(timeout=120)
    finally:
        stop.set()
        thread.join()
        bus.shutdown()
    assert proc.returncode == 0, out + err
    assert "3 of 3 verdicts passed" in out
