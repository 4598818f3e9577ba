"""The loop closed live: the ECU, the reference ABS and a driver, three processes on udp_multicast.

The driver (this test) brakes fully; the ABS client (`emulator abs-reference`) reads WHEEL_SPEEDS and
answers with VALVE_COMMANDS; EMULATOR_TRUTH gives the verdict. Timing is not asserted (shared
machines); the stop is, against the offline run of the same stop."""

from __future__ import annotations

import random
import subprocess
import sys
from pathlib import Path

import can
import numpy as np
import pytest

from emulator.bus import dbc
from emulator.bus.tester import DemandSender, decode, drive
from emulator.inputs.profile import plunger_m
from emulator.model import parameters
from emulator.runner.offline import AT_REST, simulate
from emulator.testers.abs import ReferenceAbs, controller
from emulator.vehicle import stops
from emulator.vehicle.parameters import load_vehicle, road
from emulator.vehicle.setup import VehicleSetup

GROUP = "239.74.163.2"
REPO = Path(__file__).resolve().parents[1]
VEHICLE, SURFACE, V0_KMH = "truck-4x2-unloaded", "wet", 80.0
#: The ECU computes each frame 3 ms before its deadline, so that the ABS's answer to the frames just
#: sent acts over this frame: one frame of latency, as offline.
LEAD_US = 3000
#: Live and offline differ by the bus's quantisation of the wheel speeds (1/16 km/h) and by answers
#: that miss a frame on a loaded machine (docs/bus.md, "Closing the loop").
TOLERANCE = 0.03


def _start(args: list[str], expect: str) -> subprocess.Popen:
    proc = subprocess.Popen([sys.executable, "-m", "emulator", *args], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, cwd=REPO)  # fmt: skip
    line = proc.stdout.readline()
    assert line.startswith(expect), line + proc.stderr.read()
    return proc


def _from_braking(db, got: list[can.Message]) -> list[dict]:
    """Each frame's EMULATOR_TRUTH with its WHEEL_SPEEDS and CHAMBER_PRESSURES (a tick's messages go out
    together, in the DBC's order: the pressures and speeds before the truth), from the frame over which
    the demand first acted: the one before the first chamber pressure above 0. The first tick seen may be
    cut (the receiver joined the bus in the middle of its batch) and is left out."""
    frames: list[dict] = []
    batch: dict = {}
    for msg in got:
        d = decode(db, msg)
        if d is None:
            continue
        name, s = d
        if name in ("WHEEL_SPEEDS", "CHAMBER_PRESSURES"):
            batch.update({k: v for k, v in s.items() if k.startswith(("WheelSpeed", "Pressure"))})
        elif name == "EMULATOR_TRUTH":
            whole = "PressureFL" in batch and "WheelSpeedFL" in batch
            # The receiver may join in the middle of a tick's batch: frames start from the first whole one.
            assert whole or not frames, "a CHAMBER_PRESSURES or WHEEL_SPEEDS frame was lost on the way"
            if whole:
                frames.append({**batch, **s})
            batch = {}
    counters = np.array([f["Counter"] for f in frames])
    assert np.all(np.diff(counters) % 16 == 1), "an EMULATOR_TRUTH frame was lost on the way"
    braked = [i for i, f in enumerate(frames) if f["PressureFL"] > 0.0]
    assert braked and braked[0] > 0, "no braking seen, or braking from the first frame seen"
    return frames[braked[0] - 1 :]


def test_a_live_abs_stop_across_processes_matches_the_offline_run(tmp_path):
    db = dbc.load()
    port = random.randint(40000, 59999)
    bus_args = ["--interface", "udp_multicast", "--channel", GROUP, "--bus-kwargs", f"port={port}"]
    ecu = _start(["run", *bus_args, "--vehicle", VEHICLE, "--road", SURFACE, "--v0-kmh", str(V0_KMH),
                  "--compute-lead-us", str(LEAD_US), "--duration", "14"],
                 "emulator on udp_multicast")  # fmt: skip
    abs_client = _start(["abs-reference", *bus_args, "--duration", "13"], "reference ABS on")
    bus = can.Bus(interface="udp_multicast", channel=GROUP, port=port)
    got: list[can.Message] = []
    try:
        drive(bus, DemandSender(db), 9.0, lambda _t: 100.0, on_receive=lambda _t, m: got.append(m))
    finally:
        bus.shutdown()
    ecu_out, err = ecu.communicate(timeout=60)
    assert ecu.returncode == 0, err
    abs_out, abs_err = abs_client.communicate(timeout=60)
    assert abs_client.returncode == 0, abs_err
    truth = _from_braking(db, got)
    stopped = [i for i, t in enumerate(truth) if t["Stopped"] == 1]
    assert stopped, "the live stop did not end within the drive"
    live_m = truth[stopped[0]]["Distance"] - truth[0]["Distance"]
    v_brake_kmh = truth[0]["VehicleSpeed"]  # it coasted while the clients started
    assert 70.0 < v_brake_kmh <= V0_KMH

    # The same stop offline: the tick's model with the ABS in process, one frame of latency.
    brake = parameters.load()
    setup = VehicleSetup(load_vehicle(VEHICLE), road(SURFACE, SURFACE), v0_kmh=v_brake_kmh)
    frames = round(8.0 / 0.01)
    yh = np.full(frames, plunger_m(100.0, brake.si("input.yh_full")))
    trace = simulate(brake, yh, coeffs=setup.coefficients(brake), v0_mps=setup.v0_mps,
                     controller=controller(ReferenceAbs(0.01)), until=AT_REST)  # fmt: skip
    offline = stops.measure(trace.t, trace.y, trace.yh_m, trace.valve_inputs)
    assert offline.distance_m is not None
    summary = (f"live stop {live_m:.2f} m from {v_brake_kmh:.2f} km/h, offline {offline.distance_m:.2f} m; "
               + abs_out.strip().splitlines()[-1] + "; ECU: " + ecu_out)  # fmt: skip
    assert live_m == pytest.approx(offline.distance_m, rel=TOLERANCE), summary
    commands = next(line for line in ecu_out.splitlines() if line.startswith("commands: VALVE_COMMANDS "))
    assert int(commands.split()[2]) > stopped[0], commands  # the ABS answered through the stop
    print(summary)
    # the ABS did cycle, and no wheel was locked (lambda > 0.9) for more than 0.1 s above 15 km/h
    assert " 0 wheel-frames dumped" not in abs_out, abs_out
    locked_frames = np.zeros(4, dtype=int)
    for t in truth[: stopped[0]]:
        v = t["VehicleSpeed"]
        for j, w in enumerate(("FL", "FR", "RL", "RR")):
            slip_over = v > 15.0 and (v - t[f"WheelSpeed{w}"]) / v > 0.9
            locked_frames[j] = locked_frames[j] + 1 if slip_over else 0
            assert locked_frames[j] * 0.01 <= 0.1, (w, v)


def test_the_abs_demo_stops_with_the_abs_cycling_and_writes_its_log_and_plot(tmp_path):
    cmd = [sys.executable, "-m", "emulator", "demo", "--abs", "--embedded", "--out", str(tmp_path)]
    proc = subprocess.run(cmd, capture_output=True, text=True, cwd=REPO, timeout=180)
    assert proc.returncode == 0, proc.stderr
    out = proc.stdout
    assert "WHEEL_SPEEDS km/h" in out and "valves FL" in out and "0CFF2880" in out
    stop_line = next(line for line in out.splitlines() if line.startswith("stopped "))
    distance = float(stop_line.split(" in ")[1].split(" m")[0])
    v0 = 80 / 3.6
    # a full stop on a wet road: longer than an ideal 1 g stop, shorter than one at 0.2 g
    assert v0**2 / (2 * 9.81) < distance < v0**2 / (2 * 0.2 * 9.81)
    abs_line = next(line for line in out.splitlines() if line.startswith("ABS: "))
    dumped = int(abs_line.split(" wheel-frames dumped")[0].rsplit(" ", 1)[1])
    assert dumped > 0 and "0 with a bad CRC" in abs_line
    assert (tmp_path / "demo_abs.png").read_bytes()[:4] == b"\x89PNG"
    logged = list(can.LogReader(str(tmp_path / "demo_abs.log")))
    valve_frames = [m for m in logged if (m.arbitration_id >> 8) & 0xFFFF == 0xFF11]
    assert len(valve_frames) > 300  # the ABS's commands, every 10 ms, logged as the ECU received them


def test_the_vehicle_scenarios_run_live_with_the_abs_in_another_process_and_the_offline_verdicts(tmp_path):
    """`emulator scenario --live` on udp_multicast: the wet ABS stop with the reference ABS in a process
    of its own, and the electronic apply's valve timeline sent as VALVE_COMMANDS; every verdict as
    offline, the stopping distance within 3 % (docs/scenarios.md, live tolerances)."""
    from emulator.scenario.loader import load_scenario as load
    from emulator.scenario.runner import run_offline

    files = [REPO / "scenarios" / "stop_wet_unloaded_abs.yaml", REPO / "scenarios" / "electronic_apply.yaml"]
    port = random.randint(40000, 59999)
    cmd = [sys.executable, "-m", "emulator", "scenario", *map(str, files), "--live", "--interface",
           "udp_multicast", "--channel", GROUP, "--bus-kwargs", f"port={port}", "--out", str(tmp_path),
           "--no-plot"]  # fmt: skip
    proc = subprocess.run(cmd, capture_output=True, text=True, cwd=REPO, timeout=300)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    live = {line.split()[1]: line.split()[2:4] for line in proc.stdout.splitlines()
            if line.startswith(("PASS ", "FAIL "))}  # fmt: skip
    for f in files:
        for v in run_offline(load(f)).verdicts:
            assert v.passed and v.name in live, v.name
            if v.measured.endswith(" m"):
                live_m, offline_m = float(live[v.name][0]), float(v.measured.split()[0])
                assert live_m == pytest.approx(offline_m, rel=TOLERANCE), v.name
    abs_line = next(line for line in proc.stdout.splitlines() if line.startswith("reference ABS: "))
    assert int(abs_line.split(" wheel-frames dumped")[0].rsplit(" ", 1)[1]) > 0, abs_line
