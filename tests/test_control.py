"""EMULATOR_CONTROL: faults injected and cleared by frame, offline through the tick and live across
processes; refused and counted without --allow-control or from a source address not allowed."""

from __future__ import annotations

import subprocess
import threading
import time
from functools import partial

import can
import pytest
from helpers import EMULATOR, GROUP, REPO, free_port, udp_bus

from emulator.bus import dbc
from emulator.bus.tester import DemandSender, decode
from emulator.faults import control
from emulator.faults.catalogue import CATALOGUE
from emulator.faults.control import ControlConfig
from emulator.faults.params import FaultError
from emulator.model import parameters
from emulator.pipeline.tick import build, tick

DB = dbc.load()
STUCK_KPA = 123.4


STUCK = {"sensor": "pk1", "value": STUCK_KPA}


def _stuck_frame(**kw) -> can.Message:
    return control.encode(DB, control.INJECT, 2, CATALOGUE["sensor_stuck"], STUCK, **kw)


def _bad_crc(m: can.Message) -> can.Message:
    return can.Message(arbitration_id=m.arbitration_id, is_extended_id=True, data=bytes(m.data[:7]) + b"\x00")


def _ticks(ecu, n: int, rx=()) -> list[can.Message]:
    sender = DemandSender(DB)
    out = []
    for k in range(n):
        out = tick(ecu, [sender.frame(0.0), *(rx if k == 0 else ())])
    return out


def _chamber_fl(frames) -> float:
    for m in frames:
        d = decode(DB, m)
        if d and d[0] == "CHAMBER_PRESSURES":
            return d[1]["PressureFL"]
    raise AssertionError("no CHAMBER_PRESSURES")


def test_encode_decode_round_trip():
    ecu = build_ecu(enabled=True)
    _ticks(ecu, 1, [_stuck_frame()])
    (fault,) = ecu.faults.faults.values()
    assert (fault.id, fault.kind, fault.params) == (
        "ctl2",
        "sensor_stuck",
        {"sensor": "pk1", "value": STUCK_KPA},
    )


def build_ecu(enabled: bool, sources=control.DEFAULT_SOURCES):
    return build(
        parameters.load(), DB, control=ControlConfig(enabled=enabled, allowed_sources=frozenset(sources))
    )


def test_inject_then_clear_offline():
    ecu = build_ecu(enabled=True)
    frames = _ticks(ecu, 3, [_stuck_frame()])
    assert _chamber_fl(frames) == pytest.approx(STUCK_KPA, abs=0.125)  # 0.25 kPa per bit
    assert ecu.active_faults == 1 and ecu.control.accepted == 1
    frames = _ticks(ecu, 3, [control.encode(DB, control.CLEAR, 2, counter=1)])
    assert _chamber_fl(frames) == 0.0 and ecu.active_faults == 0 and ecu.control.accepted == 2
    assert any("injected sensor_stuck" in line for line in ecu.log)
    assert any("cleared ctl2" in line for line in ecu.log)


def test_a_timed_fault_ends_by_itself():
    ecu = build_ecu(enabled=True)
    _ticks(ecu, 1, [_stuck_frame(duration_s=0.2)])
    assert ecu.active_faults == 1
    _ticks(ecu, 25)
    assert ecu.active_faults == 0


@pytest.mark.parametrize(
    ("enabled", "frame", "reason"),
    [
        (False, _stuck_frame(), "control is off"),
        (True, _stuck_frame(source_address=0x33), "source address 0x33 not allowed"),
        (True, _bad_crc(_stuck_frame()), "CRC does not match"),
        (True, control.encode(DB, control.CLEAR, 5), "no active fault in slot ctl5"),
    ],
)
def test_refused_frames_are_counted_and_logged(enabled, frame, reason):
    ecu = build_ecu(enabled=enabled)
    frames = _ticks(ecu, 1, [frame])
    assert ecu.active_faults == 0 and ecu.control.refused == 1 and ecu.control.accepted == 0
    assert any(reason in line for line in ecu.log), ecu.log
    for _ in range(10):  # up to its next EMULATOR_REJECTS (every 100 ms, at the DBC's start delay)
        rejects = [d[1] for d in map(partial(decode, DB), frames) if d and d[0] == "EMULATOR_REJECTS"]
        if rejects:
            break
        frames = tick(ecu, [])
    assert rejects[-1]["ControlRefused"] == 1


def test_encode_refuses_what_the_ecu_would_refuse():
    """`emulator control` and the ECU check a command with the same table: no frame the ECU refuses."""
    with pytest.raises(FaultError, match="leak needs diameter_mm"):
        control.encode(DB, control.INJECT, 0, CATALOGUE["leak"], {"at": "pk1"})
    with pytest.raises(FaultError, match=r"diameter_mm: 200: expected a number from 0\.01 to 30 mm"):
        control.encode(DB, control.INJECT, 0, CATALOGUE["leak"], {"at": "pk1", "diameter_mm": 200})
    msg = control.encode(DB, control.INJECT, 0, CATALOGUE["leak"], {"at": "pk1", "diameter_mm": 2})
    ecu = build_ecu(enabled=True)
    _ticks(ecu, 1, [msg])
    assert ecu.control.accepted == 1 and ecu.active_faults == 1


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["inject"], "error: inject needs a fault kind: emulator control inject KIND"),
        (["inject", "leak", "at=pk1"], "error: leak needs diameter_mm"),
        (["inject", "leak", "at=pk1", "diameter_mm=200"], "error: diameter_mm: 200: expected a number"),
        (["restart", "--v0-kmh", "300"], "error: restart at 300 km/h: expected 0 to 250 km/h"),
        (["restart", "--v0-kmh", "80", "--slot", "2"], "error: restart takes no --slot"),
        (["clear", "--v0-kmh", "80"], "error: --v0-kmh is for restart, not clear"),
    ],
)
def test_the_control_command_says_what_is_wrong(capsys, args, message):
    from emulator.cli.main import main

    assert main(["control", *args]) == 2
    captured = capsys.readouterr()
    assert captured.err.startswith(message) and captured.out == ""


def test_encode_refuses_what_the_frame_cannot_carry():
    with pytest.raises(FaultError, match="EMULATOR_CONTROL carries message for drop"):
        control.encode(DB, control.INJECT, 0, CATALOGUE["drop"], {"message": "B", "mode": "every"})
    with pytest.raises(FaultError, match="at: missing"):
        control.encode(DB, control.INJECT, 0, CATALOGUE["leak"], {"diameter_mm": 2})


def _run_emulator(port: int, *extra: str) -> subprocess.Popen:
    cmd = [
        *EMULATOR,
        "run",
        *udp_bus(port),
        "--duration",
        "8",
        *extra,
    ]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=REPO)
    line = proc.stdout.readline()
    assert line.startswith("emulator on udp_multicast"), line + proc.stderr.read()
    return proc


def _inject_over_the_bus(allow: bool) -> tuple[list[dict], list[dict], str]:
    """Start `emulator run` in its own process, send the cansend line of `emulator control` from this
    one, and collect what the emulator then sends."""
    port = free_port()
    proc = _run_emulator(port, *(["--allow-control"] if allow else []))
    line = subprocess.run(
        [
            *EMULATOR,
            "control",
            "inject",
            "sensor_stuck",
            "sensor=pk1",
            f"value={STUCK_KPA}",
        ],
        capture_output=True,
        text=True,
        check=True,
        cwd=REPO,
    ).stdout
    ident, data = line.strip().split("#")
    bus = can.Bus(interface="udp_multicast", channel=GROUP, port=port)
    chambers, status = [], []
    try:
        time.sleep(0.3)
        bus.send(can.Message(arbitration_id=int(ident, 16), is_extended_id=True, data=bytes.fromhex(data)))
        t_end = time.monotonic() + 1.5
        while time.monotonic() < t_end:
            m = bus.recv(timeout=0.1)
            d = decode(DB, m) if m is not None else None
            if d and d[0] == "CHAMBER_PRESSURES":
                chambers.append(d[1])
            elif d and d[0] in ("EMULATOR_STATUS", "EMULATOR_REJECTS"):
                status.append(d[1])
    finally:
        bus.shutdown()
        proc.terminate()
    out, _ = proc.communicate(timeout=30)
    return chambers, status, out


@pytest.mark.realtime
def test_live_injection_from_another_process():
    chambers, status, out = _inject_over_the_bus(allow=True)
    assert chambers[-1]["PressureFL"] == pytest.approx(STUCK_KPA, abs=0.125)
    assert any(s.get("ActiveFaults") == 1 and s.get("ControlEnabled") == 1 for s in status)
    assert any(s.get("ControlAccepted") == 1 for s in status)
    assert "EMULATOR_CONTROL from 0x0B: injected sensor_stuck" in out
    assert "EMULATOR_CONTROL 1 accepted, 0 refused" in out


@pytest.mark.realtime
def test_live_injection_refused_without_allow_control():
    chambers, status, out = _inject_over_the_bus(allow=False)
    assert chambers[-1]["PressureFL"] == 0.0
    assert all(s.get("ActiveFaults", 0) == 0 for s in status)
    assert any(s.get("ControlRefused") == 1 for s in status)
    assert "refused: control is off" in out


def test_the_event_log_is_bounded_and_its_printer_never_blocks():
    from emulator.bus.events import EventLog
    from emulator.runner.realtime import _Printer

    log = EventLog(max_lines=10)
    for i in range(25):
        log.append(f"line {i}")
    assert len(log) == 10 and log.total == 25 and next(iter(log)) == "line 15"
    release = threading.Event()
    printed: list[str] = []
    printer = _Printer(lambda line: (release.wait(), printed.append(line)), size=5)
    for i in range(20):  # a reader that does not read: put() returns at once, the rest is dropped
        printer.put(f"line {i}")
    assert printer.dropped >= 20 - 5 - 1
    release.set()
    printer.close()
    assert printed[0] == "line 0" and len(printed) == 20 - printer.dropped
