"""The loop closed live: the ECU, the reference ABS and a driver, three processes on udp_multicast.

The driver (this test) brakes fully; the ABS client (`emulator abs-reference`) reads WHEEL_SPEEDS and
answers with VALVE_COMMANDS; EMULATOR_TRUTH gives the verdict. Timing is not asserted (shared
machines). The ECU's log, replayed through the tick, must give every frame it sent, byte for byte, however
late its inputs came; and where the ABS's answers kept up, the stop must be the offline run's."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import can
import numpy as np
import pytest
from helpers import EMULATOR, GROUP, REPO, free_port, udp_bus

from emulator.bus import dbc
from emulator.bus.tester import DemandSender, decode, drive
from emulator.cli.main import build_parser
from emulator.cli.run import ecu_from_namespace
from emulator.inputs.profile import plunger_m
from emulator.model import parameters
from emulator.model.states import S
from emulator.runner import log_replay
from emulator.runner.offline import AT_REST, simulate
from emulator.testers.abs import ReferenceAbs, controller
from emulator.testers.abs_client import AbsClient
from emulator.vehicle import stops
from emulator.vehicle.parameters import load_vehicle, road
from emulator.vehicle.setup import VehicleSetup

VEHICLE, SURFACE, V0_KMH = "truck-4x2-unloaded", "wet", 80.0
#: The ECU computes each frame 3 ms before its deadline, so that the ABS's answer to the frames just
#: sent acts over this frame: one frame of latency, as offline.
LEAD_US = 3000
#: Ticks either side over which some answer came in time (the least delay there is 0): most answers
#: come within a few ms, and a loaded machine's late ones in runs of a few frames.
ANSWER_WINDOW = 25
#: Started alike and with the answers' delays replayed, live and offline give the same stop to the
#: truth's millimetre; what is left is a wheel-speed frame the ABS lost on a loaded machine (its state
#: then misses an update, and an ABS stop is chaotic) (docs/bus.md, "Closing the loop").
TOLERANCE = 0.03


def _start(args: list[str], expect: str) -> subprocess.Popen:
    proc = subprocess.Popen(
        [sys.executable, "-m", "emulator", *args],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        cwd=REPO,
    )
    line = proc.stdout.readline()
    assert line.startswith(expect), line + proc.stderr.read()
    return proc


def _from_braking(db, got: list[can.Message]) -> tuple[list[dict], int]:
    """Each frame's EMULATOR_TRUTH with its WHEEL_SPEEDS and CHAMBER_PRESSURES (a tick's messages go out
    together, in the DBC's order: the pressures and speeds before the truth), from the frame over which
    the demand first acted: the one before the first chamber pressure above 0; and that frame's number
    (the frames the truck coasted before it, from the run's start)."""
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
            assert "PressureFL" in batch and "WheelSpeedFL" in batch, (
                "a CHAMBER_PRESSURES or WHEEL_SPEEDS frame was not sent"
            )
            frames.append({**batch, **s})
            batch = {}
    counters = np.array([f["Counter"] for f in frames])
    assert np.all(np.diff(counters) % 16 == 1), "an EMULATOR_TRUTH frame was not sent"
    braked = [i for i, f in enumerate(frames) if f["PressureFL"] > 0.0]
    assert braked and braked[0] > 0, "no braking seen, or braking from the first frame seen"
    return frames[braked[0] - 1 :], braked[0] - 1


def _ecu(bus_args: list[str], ecu_args: list[str]):
    """A fresh ECU built from `emulator run`'s arguments, as the live one was."""
    return ecu_from_namespace(build_parser().parse_args(["run", *bus_args, *ecu_args]))


def _decoded(message, frames: list[can.Message]) -> dict | None:
    """``message``'s signals (raw values for choices) from the first of ``frames`` that is it."""
    return next(
        (
            message.decode(m.data, decode_choices=False)
            for m in frames
            if m.arbitration_id == message.frame_id
        ),
        None,
    )


def _delays(taken: np.ndarray) -> np.ndarray:
    """Per tick, how many frames older than the offline loop's the ABS answer in force was, from the
    answers taken up to each tick (``taken``): 0 where the tick took the answer to the frames sent at its
    start (one frame of latency), 1 where that answer came too late for it, ...

    The ABS answers each WHEEL_SPEEDS frame it gets once, in order. So where the tick that sent batch b
    had taken N answers in all, the latest answers batch j + N - 1, j the batch of the ABS's first answer,
    and the delay is (b - N) - j. A wheel-speed frame the ABS lost (its summary counts the gaps) moves j
    on by one; so j is taken, tick by tick, as the least b - N of the ticks around: some of them had
    their answer in time."""
    behind = np.arange(1, len(taken) + 1) - taken  # tick i sent batch i + 1 (the first batch: 0)
    around = np.pad(behind, ANSWER_WINDOW, mode="edge")
    return behind - np.lib.stride_tricks.sliding_window_view(around, 2 * ANSWER_WINDOW + 1).min(axis=1)


def _answer_delays(session: log_replay.Session, db, first: dict, frames: int) -> np.ndarray:
    """:func:`_delays` for the ``frames`` ticks of the stop, from the batch with the EMULATOR_TRUTH
    ``first``, from the ECU's log."""
    valves = db.get_message_by_name("VALVE_COMMANDS").frame_id
    taken = np.cumsum([sum(1 for m in t.rx if m.arbitration_id == valves) for t in session.ticks])
    truth = db.get_message_by_name("EMULATOR_TRUTH")
    sent = [_decoded(truth, t.sent) for t in session.ticks]
    start = 1 + next(i for i, s in enumerate(sent) if s is not None and all(s[k] == first[k] for k in s))
    return _delays(taken)[start : start + frames]


def _delayed(step, delays: np.ndarray):
    """``step`` (an offline controller) with its answer for frame i applied ``delays[i]`` frames late."""
    answers: list = []

    def late(y, c):
        answers.append(step(y, c))
        i = len(answers) - 1
        return answers[max(0, i - int(delays[i]))] if i < len(delays) else answers[-1]

    return late


@pytest.mark.realtime
def test_a_live_abs_stop_across_processes_matches_the_offline_run(tmp_path):
    db = dbc.load()
    port = free_port()
    bus_args = ["--interface", "udp_multicast", "--channel", GROUP, "--bus-kwargs", f"port={port}"]
    log = tmp_path / "ecu.log"
    ecu_args = [
        "--vehicle",
        VEHICLE,
        "--road",
        SURFACE,
        "--v0-kmh",
        str(V0_KMH),
        "--compute-lead-us",
        str(LEAD_US),
        "--duration",
        "14",
        "--log",
        str(log),
    ]
    ecu = _start(["run", *bus_args, *ecu_args], "emulator on udp_multicast")
    abs_client = _start(["abs-reference", *bus_args, "--duration", "13"], "reference ABS on")
    bus = can.Bus(interface="udp_multicast", channel=GROUP, port=port)
    try:
        drive(bus, DemandSender(db), 9.0, lambda _t: 100.0)
    finally:
        bus.shutdown()
    ecu_out, err = ecu.communicate(timeout=60)
    assert ecu.returncode == 0, err
    abs_out, abs_err = abs_client.communicate(timeout=60)
    assert abs_client.returncode == 0, abs_err
    # The stop as the ECU sent it (its log: a receiver here, starved on a loaded machine, may lose frames).
    session = log_replay.split(can.LogReader(str(log)), log_replay.batch_order(_ecu(bus_args, ecu_args)))
    truth, coasted = _from_braking(
        db, [m for batch in (session.first, *(t.sent for t in session.ticks)) for m in batch]
    )
    stopped = [i for i, t in enumerate(truth) if t["Stopped"] == 1]
    assert stopped, "the live stop did not end within the drive"
    live_m = truth[stopped[0]]["Distance"] - truth[0]["Distance"]
    v_brake_kmh = truth[0]["VehicleSpeed"]  # it coasted while the clients started
    assert 70.0 < v_brake_kmh <= V0_KMH

    # The plant, whatever the timing: the ticks replayed on the frames each one took give the same frames.
    found = log_replay.replay(_ecu(bus_args, ecu_args), session, keep=1)
    assert not found.differ, f"{found.differ} frames differ, the first: {found.mismatches[0]}"

    # The same stop offline: the tick's model with the ABS in process, coasting from the run's start for as
    # many frames as the live truck did (an ABS stop is chaotic in its start: a start speed 1/128 km/h
    # away may end a metre away), each answer acting as late as the live one did (offline's one frame
    # of latency, plus a frame for each the live answer missed).
    delays = _answer_delays(session, db, truth[0], stopped[0] + 1)
    assert delays.min() >= 0, delays
    brake = parameters.load()
    setup = VehicleSetup(load_vehicle(VEHICLE), road(SURFACE, SURFACE), v0_kmh=V0_KMH)
    yh = np.full(coasted + round(8.0 / 0.01), plunger_m(100.0, brake.si("input.yh_full")))
    yh[:coasted] = 0.0

    def offline_stop(delays: np.ndarray) -> float:
        coasting = np.zeros(coasted, dtype=int)
        step = _delayed(controller(ReferenceAbs(0.01)), np.concatenate([coasting, delays]))
        trace = simulate(
            brake, yh, coeffs=setup.coefficients(brake), v0_mps=setup.v0_mps, controller=step, until=AT_REST
        )
        # the offline truck is where the live one was when it braked (the truth's resolution, 1/256 km/h)
        assert trace.y[coasted, S.vx] * 3.6 == pytest.approx(v_brake_kmh, abs=1 / 256)
        distance = stops.measure(trace.t, trace.y, trace.yh_m, trace.valve_inputs).distance_m
        assert distance is not None
        return distance

    offline_m, ideal_m = offline_stop(delays), offline_stop(np.zeros(0, dtype=int))
    summary = (
        f"live stop {live_m:.2f} m from {v_brake_kmh:.2f} km/h, offline with its answers' delays "
        f"{offline_m:.2f} m, with every answer in time {ideal_m:.2f} m; {np.count_nonzero(delays)} of "
        f"{len(delays)} answers late, by up to {delays.max()} frames; "
        + abs_out.strip().splitlines()[-1]
        + "; ECU: "
        + ecu_out
    )
    assert live_m == pytest.approx(offline_m, rel=TOLERANCE), summary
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


@pytest.mark.realtime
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


class _DelayedAbs:
    """The in-process reference ABS, each answer acting ``delays[n]`` frames later than the offline
    loop's one frame of latency: tick n gets the VALVE_COMMANDS not yet delivered up to the one
    ``delays[n]`` answers before the last (none, if that one was delivered already: the ECU holds the
    last commands, as it does when an answer misses its tick live)."""

    def __init__(self, db, delays: np.ndarray) -> None:
        self.client = AbsClient(None, db)
        self.delays, self.answers, self.delivered = delays, [], 0

    def answer_frame(self, n: int, received: list) -> list:
        self.answers += self.client.answer_frame(n, received)
        d = int(self.delays[n]) if n < len(self.delays) else 0
        upto = max(self.delivered, len(self.answers) - d)
        out, self.delivered = self.answers[self.delivered : upto], upto
        return out


def _scenario_delays(log: Path, db, frame_s: float) -> np.ndarray:
    """:func:`_delays` for each frame n of a live scenario, from the scenario's log: the frames received
    for tick n are logged at its start, t = n frame_s."""
    valves = db.get_message_by_name("VALVE_COMMANDS").frame_id
    per_frame: dict[int, int] = {}
    for m in can.CanutilsLogReader(str(log)):
        n = round(m.timestamp / frame_s)
        per_frame[n] = per_frame.get(n, 0) + (m.arbitration_id == valves)
    return _delays(np.cumsum([per_frame.get(n, 0) for n in range(max(per_frame) + 1)]))


def _figure(measured: str) -> float:
    """The number of a verdict's measured text ("44.69 m", "max slip 0.471", "longest lock 0.00 s (fl)")."""
    for word in measured.split():
        try:
            return float(word)
        except ValueError:
            continue
    raise AssertionError(f"no figure in {measured!r}")


#: How far a live figure of the ABS stop may be from the offline run with the live answers' delays,
#: by the measured text: the distance relatively, a lock's length absolutely.
LIVE_ROOM = {"lock": ("abs", 0.05), " m": ("rel", TOLERANCE)}
#: Figures not compared live: a peak slip turns on the frame one dump comes in. In nine runs here (above
#: 20 km/h) it was 0.31-0.49 live against 0.30-0.58 offline with the live delays, pairs up to 0.23 apart
#: (docs/scenarios.md, live tolerances).
TIMING_BOUND = ("max slip",)


@pytest.mark.realtime
def test_the_vehicle_scenarios_run_live_with_the_abs_in_another_process_and_the_offline_verdicts(
    tmp_path, monkeypatch
):
    """`emulator scenario --live` on udp_multicast: the wet ABS stop with the reference ABS in a process
    of its own, and the electronic apply's valve timeline sent as VALVE_COMMANDS. Offline every verdict
    passes. Live, the electronic apply gives the offline verdicts; the ABS stop's figures are those of
    the offline run with each ABS answer acting as late as the live one did (from the scenario's log),
    within :data:`LIVE_ROOM`, but for the peak slip (:data:`TIMING_BOUND`)."""
    from emulator.scenario import runner
    from emulator.scenario.loader import load_scenario as load

    files = [REPO / "scenarios" / "stop_wet_unloaded_abs.yaml", REPO / "scenarios" / "electronic_apply.yaml"]
    port = free_port()
    cmd = [
        *EMULATOR,
        "scenario",
        *map(str, files),
        "--live",
        *udp_bus(port),
        "--out",
        str(tmp_path),
        "--no-plot",
    ]
    proc = subprocess.run(cmd, capture_output=True, text=True, cwd=REPO, timeout=300)
    live = {}  # name: (PASS or FAIL, the measured text and the bound)
    for line in proc.stdout.splitlines():
        if line.startswith(("PASS ", "FAIL ")):
            outcome, name, measured = line.split(maxsplit=2)
            live[name] = (outcome, measured)
    failed = any(outcome == "FAIL" for outcome, _ in live.values())
    assert proc.returncode == (1 if failed else 0), proc.stdout + proc.stderr
    db = dbc.load()
    for f in files:
        scn = load(f)
        verdicts = runner.run_offline(scn).verdicts
        assert all(v.passed and v.name in live for v in verdicts), [v.name for v in verdicts]
        late = "no ABS"
        if scn.valves is not None and scn.valves.abs:
            log = tmp_path / f"{scn.name}.log"
            assert log.read_text().split(maxsplit=2)[1] == GROUP  # the log names the bus it ran on
            delays = _scenario_delays(log, db, 0.01)
            assert delays.min() >= 0, delays
            with monkeypatch.context() as m:
                m.setattr(runner, "abs_client", lambda _scn, db, d=delays: _DelayedAbs(db, d))
                verdicts = runner.run_offline(scn).verdicts
            late = f"{np.count_nonzero(delays)} answers late, by up to {delays.max()} frames"
        for v in verdicts:
            outcome, measured = live[v.name]
            live_x, offline_x = _figure(measured), _figure(v.measured)
            print(f"{v.name}: live {outcome} {live_x}, offline {offline_x}; {late}")
            room = next((r for key, r in LIVE_ROOM.items() if key in v.measured), None)
            if room is not None and late != "no ABS":
                kind, x = room
                close = pytest.approx(offline_x, rel=x) if kind == "rel" else pytest.approx(offline_x, abs=x)
                assert live_x == close, (v.name, late)
            elif not v.measured.startswith(TIMING_BOUND):
                assert outcome == ("PASS" if v.passed else "FAIL"), (v.name, measured, v.measured, late)
    abs_line = next(line for line in proc.stdout.splitlines() if line.startswith("reference ABS: "))
    assert int(abs_line.split(" wheel-frames dumped")[0].rsplit(" ", 1)[1]) > 0, abs_line
