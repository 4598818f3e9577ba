"""The emulator on real SocketCAN (vcan0), driven and watched with can-utils.

One session (``vcan_session.py``) runs where :mod:`vcan_harness` finds vcan0:
on this machine, or in a virtme-ng guest booted on a Debian kernel. It starts
``emulator run --interface socketcan --channel vcan0``, sends BRAKE_DEMAND
frames one ``cansend`` each (full pedal, release, full pedal then silence),
records with ``candump -L``, pipes candump into ``cantools decode``, injects a
fault with one ``cansend`` of EMULATOR_CONTROL, and replays the recorded demand
into a fresh emulator with ``canplayer -I``. The
tests read those captures. Inside a software-emulated guest the timing is not
representative, so they assert behaviour, counts in simulated time and a loose
rate, not jitter.
"""

from __future__ import annotations

import re
import subprocess
from dataclasses import dataclass
from functools import cached_property
from pathlib import Path

import can
import numpy as np
import pytest
import vcan_harness as harness
from conftest import run_pedal
from helpers import EMULATOR

from emulator.bus import dbc, e2e, j1939
from emulator.bus.demand import DemandState
from emulator.bus.tester import decode
from emulator.model.states import S

pytestmark = pytest.mark.vcan

PLACE = harness.locate()
EMULATOR_SA = 0x80
TEN_MS = ("CHAMBER_PRESSURES", "CIRCUIT_PRESSURES_1", "CIRCUIT_PRESSURES_2", "ROD_STROKES")
CHAMBERS = ("PressureFL", "PressureFR", "PressureRL", "PressureRR")
#: Released: every chamber below this [kPa gauge] (a rest chamber reads 0).
RELEASED_KPA = harness.RELEASED_KPA
#: Loosest accepted mean rate of a 10 ms message, as a fraction of 100 Hz: a
#: software-emulated guest runs the loop late and catches up (on a busy host every tick overran, at
#: 38 Hz with the vehicle's messages on the bus), natively it keeps time.
RATE_FLOOR = {"vm": 0.3, "native": 0.95}
#: A chamber moving by more than this per 10 ms frame [kPa] is responding (quantization: 0.25 kPa) ...
MOVING_KPA = 1.0
#: ... after this many frames of standing still; a response is compared over this many frames.
STILL_FRAMES = 20
RESPONSE_FRAMES = 150
#: How far the bus and the emulator may disagree on when a demand took effect, in 10 ms frames
#: (the loop catches up in bursts in a software-emulated guest).
SLACK_FRAMES = {"vm": 40, "native": 10}


@dataclass
class Run:
    """One emulator run's capture: every frame in bus order, decoded by the DBC."""

    messages: list[can.Message]
    db: object

    @cached_property
    def decoded(self) -> list[tuple[can.Message, str, dict]]:
        out = []
        for m in self.messages:
            d = decode(self.db, m)
            if d is not None:
                out.append((m, *d))
        return out

    def named(self, name: str) -> list[tuple[can.Message, dict]]:
        return [(m, s) for m, n, s in self.decoded if n == name]

    @cached_property
    def demand_positions(self) -> list[int]:
        """For each BRAKE_DEMAND frame, how many CHAMBER_PRESSURES frames preceded it."""
        out, seen = [], 0
        for _, name, _ in self.decoded:
            if name == "CHAMBER_PRESSURES":
                seen += 1
            elif name == "BRAKE_DEMAND":
                out.append(seen)
        return out

    @cached_property
    def first_demand_row(self) -> int:
        """The CHAMBER_PRESSURES row (10 ms of simulated time each) at which the first demand was
        taken, from the emulator's own account: SimTime - DemandAge of its first VALID status.
        (Positions in the capture lag in a guest: the loop catches up in bursts.)"""
        for _, s in self.named("EMULATOR_STATUS"):
            if s["DemandState"] == int(DemandState.VALID):
                return round((s["SimTime"] - s["DemandAge"] / 1e3) / 0.01)
        raise AssertionError("no EMULATOR_STATUS reports a valid demand")

    @cached_property
    def chambers(self) -> np.ndarray:
        """Chamber pressures [kPa], one row per CHAMBER_PRESSURES frame (= per 10 ms of simulated time)."""
        return np.array([[s[c] for c in CHAMBERS] for _, s in self.named("CHAMBER_PRESSURES")])

    @cached_property
    def chambers_by_frame(self) -> np.ndarray:
        """:attr:`chambers` with a row of NaN for each frame the capture lacks (a slow guest's kernel drops
        frames when its backlog overflows), told by the alive counter: one row per frame the ECU sent."""
        rows = np.concatenate([[0], np.cumsum(counter_gaps(self.named("CHAMBER_PRESSURES")) + 1)])
        out = np.full((rows[-1] + 1, len(CHAMBERS)), np.nan)
        out[rows] = self.chambers
        return out


def counter_gaps(frames: list[tuple[can.Message, dict]]) -> np.ndarray:
    """Frames missing between each two neighbours of one message's ``frames``, told by their alive
    counter (fewer than its modulus in a row)."""
    counters = np.array([s["Counter"] for _, s in frames], dtype=int)
    return (np.diff(counters) - 1) % e2e.COUNTER_MODULUS


@pytest.fixture(scope="module")
def session(tmp_path_factory) -> Path:
    if PLACE.kind == "skip":
        pytest.skip(PLACE.reason)
    out = tmp_path_factory.mktemp("vcan")
    result = harness.run_session(out, PLACE)
    notes = (out / "session.txt").read_text() if (out / "session.txt").exists() else "(no session notes)"
    assert result.returncode == 0 and (out / "status").exists(), (
        f"vcan session ({PLACE.kind}) failed, rc {result.returncode}\n{notes}\n"
        f"{result.stdout[-3000:]}\n{result.stderr[-3000:]}"
    )
    return out


@pytest.fixture(scope="module")
def run_a(session, db) -> Run:
    return Run(harness.read_capture(session / "a_all.log"), db)


@pytest.fixture(scope="module")
def run_b(session, db) -> Run:
    return Run(harness.read_capture(session / "b_all.log"), db)


def _phase_bounds(run: Run) -> tuple[int, int, int, int]:
    """CHAMBER_PRESSURES rows at the first frame of each phase and at the last demand frame."""
    pos = run.demand_positions
    n = harness.PHASE_FRAMES
    assert len(pos) == 3 * n, f"{len(pos)} BRAKE_DEMAND frames on the bus, {3 * n} sent"
    return pos[0], pos[n], pos[2 * n], pos[-1]


def test_where_it_ran(session):
    """The session reports the kernel it ran on (the guest's when in a VM)."""
    notes = (session / "session.txt").read_text()
    assert "vcan0 up" in notes
    if PLACE.kind == "vm":
        version = Path(PLACE.kernel).name.removeprefix("vmlinuz-")
        assert f"vcan0 up: {version}" in notes


def status_periods_skipped(sim_times: np.ndarray) -> int:
    """The 100 ms periods with no EMULATOR_STATUS between consecutive ones at these SimTimes [s]; an
    AssertionError if they are off the 100 ms grid of simulated time."""
    steps = np.diff(sim_times) / 0.1
    whole = np.round(steps)
    assert np.allclose(steps, whole) and (whole >= 1).all() and np.median(whole) == 1, (
        f"EMULATOR_STATUS is sent every 100 ms of simulated time: steps {sorted({float(x) for x in steps})}"
    )
    return int((whole - 1).sum())


def test_pressure_frames_at_their_rate(session, run_a):
    """The 10 ms messages at their rate, and EMULATOR_STATUS on the 100 ms grid of simulated time, with
    no period skipped but as far as the session knows of frames lost (as for the counters below: a slow
    guest's kernel drops frames when its backlog overflows)."""
    for name in TEN_MS:
        frames = run_a.named(name)
        span = frames[-1][0].timestamp - frames[0][0].timestamp
        rate = (len(frames) - 1) / span
        assert rate >= 100.0 * RATE_FLOOR[PLACE.kind], f"{name}: {rate:.1f} Hz over {span:.1f} s"
    status = run_a.named("EMULATOR_STATUS")
    skipped = status_periods_skipped(np.array([s["SimTime"] for _, s in status]))
    send_errors, kernel_drops = harness.reported_losses(session, "a")
    assert skipped <= send_errors + kernel_drops, (
        f"EMULATOR_STATUS skipped {skipped} periods, but the emulator reported {send_errors} send errors "
        f"and the kernel {kernel_drops} drops"
    )
    ratio = len(run_a.named("CHAMBER_PRESSURES")) / len(status)
    assert 9.0 <= ratio <= 11.0


def test_crcs_and_counters_of_every_emulator_frame(session, run_a, run_b):
    """Every frame's CRC matches, and each message's counter goes up by one a frame. A gap is allowed
    only as far as the session knows of frames lost: the emulator's send errors (a full socket buffer)
    and the kernel's drops (its backlog overflowing in a slow guest)."""
    for label, run in (("a", run_a), ("b", run_b)):
        missing = {}
        for name in TEN_MS:
            frames = run.named(name)
            assert len(frames) > 100
            assert all(j1939.source_address(m.arbitration_id) == EMULATOR_SA for m, _ in frames)
            assert all(e2e.crc_ok(m.data) for m, _ in frames), f"{name}: a CRC does not match"
            gaps = counter_gaps(frames)
            if gaps.any():
                missing[name] = {int(i): int(gaps[i]) for i in np.flatnonzero(gaps)}
        send_errors, kernel_drops = harness.reported_losses(session, label)
        lost = sum(sum(g.values()) for g in missing.values())
        assert lost <= send_errors + kernel_drops, (
            f"run {label}: counters skipped {missing} (frame: missing), but the emulator reported "
            f"{send_errors} send errors and the kernel {kernel_drops} drops"
        )


def test_cansend_frames_are_accepted(run_a):
    """Frames built from the DBC (counter, CRC) and sent with cansend: none rejected."""
    _phase_bounds(run_a)
    last = run_a.named("EMULATOR_REJECTS")[-1][1]
    assert {k: v for k, v in last.items() if v and k != "ControlAccepted"} == {}
    states = {s["DemandState"] for _, s in run_a.named("EMULATOR_STATUS")}
    assert int(DemandState.VALID) in states


def test_pressures_rise_after_full_pedal_and_fall_after_release(run_a):
    apply0, release0, apply2, _ = _phase_bounds(run_a)
    p = run_a.chambers
    assert np.all(p[apply0] < RELEASED_KPA), "chambers at rest before the first demand"
    n = release0 - apply0
    # The model offline, full pedal held for as many frames as the bus saw it; the bus's count is
    # uncertain by a few frames (more in a guest), so the bound includes the model's change over those.
    offline = run_pedal("0:100", n * 0.01 + 0.5)
    chambers = [S.pk1, S.pk2, S.pk3, S.pk4]
    kpa = (offline.y[:, chambers] - offline.params.si("air.p_a")) / 1e3
    slack = SLACK_FRAMES[PLACE.kind]
    near = kpa[max(0, n - slack) : n + slack + 1]
    got = p[release0 - 1]
    assert np.all(got > 0.5 * kpa.max()), f"after full pedal: {got} kPa"
    assert np.all(got >= near.min(axis=0) - 2.0) and np.all(got <= near.max(axis=0) + 2.0), (got, kpa[n])
    assert np.all(p[apply2 - 1] < RELEASED_KPA), "released after the release phase"


def test_demand_timeout_releases(run_a):
    last_demand = _phase_bounds(run_a)[3]
    p = run_a.chambers
    assert np.all(p[last_demand] > 100.0), "applied when the demand stops"
    assert np.all(p[-1] < RELEASED_KPA), "released by the timeout policy"
    status = run_a.named("EMULATOR_STATUS")
    timed_out = [s for _, s in status if s["DemandState"] == int(DemandState.TIMED_OUT)]
    assert timed_out, "EMULATOR_STATUS never reported the timeout"
    assert timed_out[0]["DemandAge"] >= harness.TIMEOUT_MS[PLACE.kind]


def _responses(p: np.ndarray) -> list[int]:
    """Rows where the chambers start to move after being still: the response to each demand change."""
    moving = np.abs(np.diff(p, axis=0)).max(axis=1) > MOVING_KPA
    return [i for i in range(1, len(moving)) if moving[i] and not moving[max(0, i - STILL_FRAMES) : i].any()]


def _held(p: np.ndarray) -> np.ndarray:
    """``p`` with each row of NaN (a frame the capture lacks) holding the row before it."""
    held = p.copy()
    for i in range(1, len(held)):
        if np.isnan(held[i]).any():
            held[i] = held[i - 1]
    return held


def test_a_fault_injected_by_one_cansend(run_a):
    """`cansend vcan0 <EMULATOR_CONTROL frame>` into `emulator run --allow-control`: the Z3 sensor
    sticks at the value sent, EMULATOR_STATUS counts the fault, EMULATOR_REJECTS the frame."""
    ids = [m.arbitration_id for m in run_a.messages]
    control_id = j1939.with_source(dbc.message(run_a.db, "EMULATOR_CONTROL").frame_id, 0x0B)
    assert ids.count(control_id) == 1
    after = run_a.messages[ids.index(control_id) :]
    z3 = [
        decode(run_a.db, m)[1]["PressureZ3"]
        for m in after
        if decode(run_a.db, m) and decode(run_a.db, m)[0] == "CIRCUIT_PRESSURES_1"
    ]
    assert z3 and z3[-1] == pytest.approx(harness.CONTROL_FAULT["value"], abs=0.125)  # 0.25 kPa per bit
    before = next(s for _, s in run_a.named("CIRCUIT_PRESSURES_1"))["PressureZ3"]
    assert before > 700.0  # the sensor read the reservoir before
    assert run_a.named("EMULATOR_STATUS")[-1][1]["ActiveFaults"] == 1
    assert run_a.named("EMULATOR_REJECTS")[-1][1]["ControlAccepted"] == 1


def test_canplayer_replay_gives_the_same_pressures(run_a, run_b):
    """The BRAKE_DEMAND frames recorded in run A, replayed by canplayer into a fresh emulator.

    Each demand change takes effect at a tick, and from there the pressures are the model's, so
    the responses of the two runs match frame for frame once aligned at their starts. (When a
    change lands in the emulator's simulated time depends on the bus timing, which a guest does
    not keep: the alignment is per response, not one offset for the run.)
    """
    # by frame sent, not by frame captured: a frame the capture lost would shift every later row
    pa, pb = run_a.chambers_by_frame, run_b.chambers_by_frame
    ra, rb = _responses(_held(pa)), _responses(_held(pb))
    assert len(ra) == len(rb) == 4, f"responses at rows {ra}, {rb}: expected apply, release, apply, release"
    for ia, ib in zip(ra, rb, strict=True):
        n = min(RESPONSE_FRAMES, len(pa) - ia, len(pb) - ib)
        diff = np.abs(pa[ia : ia + n] - pb[ib : ib + n])
        both = ~np.isnan(diff).any(axis=1)  # the frames both captures have
        assert both.sum() >= 0.9 * n, f"responses at rows {ia}, {ib}: only {both.sum()} of {n} frames in both"
        worst = diff[both].max()
        assert worst <= 1.0, f"responses at rows {ia} (original) and {ib} (replay) differ by {worst:.2f} kPa"
    end_a, end_b = pa[ra[0] + RESPONSE_FRAMES], pb[rb[0] + RESPONSE_FRAMES]
    assert np.nanmax(np.abs(end_a - end_b)) <= 1.0


def test_a_run_on_the_default_bus_logs_vcan0_and_replays_byte_for_byte(session, db, run_b):
    """Run B was started as the README starts it, with no bus options, and ``--log``: its log names
    vcan0 (as candump would) and holds every frame the capture saw it send, in order; and ``emulator
    replay`` of it, on the same machine, gave each frame it sent again, byte for byte."""
    path = session / "b_run.log"
    assert {line.split()[1] for line in path.read_text().splitlines()} == {"vcan0"}
    logged = list(can.CanutilsLogReader(path))
    sent = [(m.arbitration_id, bytes(m.data)) for m in logged if not m.is_rx]
    captured = [
        (m.arbitration_id, bytes(m.data))
        for m in run_b.messages
        if j1939.source_address(m.arbitration_id) == EMULATOR_SA
    ]
    _, kernel_drops = harness.reported_losses(session, "b")
    rest = iter(sent)  # the capture in the log's order; what it lacks, the kernel dropped
    assert all(frame in rest for frame in captured)
    assert len(sent) - len(captured) <= kernel_drops
    replay = (session / "b_replay.txt").read_text()
    assert (session / "b_replay_rc.txt").read_text().strip() == "0", replay
    chambers = db.get_message_by_name("CHAMBER_PRESSURES").frame_id
    ticks = sum(1 for i, _ in sent if i == chambers)  # one a tick, the first batch's (tick 0) with them
    found = re.search(rf": {ticks} ticks replayed, \d+ frames sent: every one as logged$", replay.strip())
    assert found, replay


LINE = re.compile(r"\s([0-9A-F]{3,8})#([0-9A-F]*)\s.*::\s*(\w+)\(")


def test_candump_piped_into_cantools_decode(session, db, run_a):
    lines = (session / "a_decoded.txt").read_text().splitlines()
    assert len(lines) == harness.DECODE_FRAMES
    captured = {(m.arbitration_id, bytes(m.data)) for m in run_a.messages}
    names = {}
    for line in lines:
        match = LINE.search(line)
        assert match, f"not decoded: {line}"
        frame_id, data, name = int(match[1], 16), bytes.fromhex(match[2]), match[3]
        assert (frame_id, data) in captured
        assert decode(db, can.Message(arbitration_id=frame_id, data=data, is_extended_id=True))[0] == name
        names[name] = names.get(name, 0) + 1
    assert set(TEN_MS) <= set(names)


@pytest.fixture(scope="module")
def run_c(session, db) -> Run:
    return Run(harness.read_capture(session / "c_all.log"), db)


def _statuses_after(run: Run, position: int) -> list[dict]:
    return [s for m, n, s in run.decoded[position + 1 :] if n == "EMULATOR_STATUS"]


def test_an_abs_stop_on_vcan0_with_the_reference_abs_as_a_process(session, run_c):
    """Run C: the ABS (a process of its own) answered every WHEEL_SPEEDS frame with VALVE_COMMANDS,
    each with a right CRC and the next counter; it dumped and held; the vehicle stopped; while it ran,
    the emulator took the commands (VALID)."""
    valves = run_c.named("VALVE_COMMANDS")
    from_abs = int((session / "c_from_abs.txt").read_text())
    ours = valves[:from_abs]
    assert len(ours) > 100
    assert all(e2e.crc_ok(bytes(m.data)) for m, _ in ours)
    counters = np.array([s["Counter"] for _, s in ours], dtype=int)
    assert np.all(np.diff(counters) % 16 == 1), "the ABS's alive counter skipped"
    patterns = {s[f"Valves{w}"] for _, s in ours for w in ("FL", "FR", "RL", "RR")}
    # it dumped, and sent nothing but the reference ABS's patterns (pass, hold, dump); in a guest whose
    # loop runs late it holds rarely or never (it answers a frame of several ticks)
    assert 5 in patterns and patterns <= {0, 1, 5}, f"not the reference ABS's commands: {patterns}"
    truth = run_c.named("EMULATOR_TRUTH")
    assert truth[0][1]["VehicleSpeed"] > 50 and any(s["Stopped"] == 1 for _, s in truth)
    speeds = run_c.named("WHEEL_SPEEDS")
    assert max(s["WheelSpeedFL"] for _, s in speeds) > 50
    assert all(e2e.crc_ok(bytes(m.data)) for m, _ in speeds)
    first = next(i for i, (m, n, _) in enumerate(run_c.decoded) if n == "VALVE_COMMANDS")
    assert any(s["ValveCommandState"] == int(DemandState.VALID) for s in _statuses_after(run_c, first))
    assert "WHEEL_SPEEDS frames answered" in (session / "c_abs.txt").read_text()


def test_a_command_timeout_on_vcan0_falls_back_to_the_pedal(session, run_c):
    """Run C, after the ABS: VALVE_COMMANDS by cansend dump every wheel beside a full pedal, then stop.
    While they are valid every wheel is under electronic control and vented; once they time out (the
    demand still valid) none is, and the pedal fills the chambers again."""
    from_abs = int((session / "c_from_abs.txt").read_text())
    positions = [i for i, (m, n, _) in enumerate(run_c.decoded) if n == "VALVE_COMMANDS"]
    first_sent, last_sent = positions[from_abs], positions[-1]
    assert len(positions) - from_abs == harness.DUMP_FRAMES
    during = [
        s for s in _statuses_after(run_c, first_sent) if s["ValveCommandState"] == int(DemandState.VALID)
    ]
    assert during and all(s[f"Electronic{w}"] == 1 for s in during for w in ("FL", "FR", "RL", "RR"))
    after = _statuses_after(run_c, last_sent)
    timed_out = [s for s in after if s["ValveCommandState"] == int(DemandState.TIMED_OUT)]
    assert timed_out and timed_out[0]["DemandState"] == int(DemandState.VALID)
    assert all(s[f"Electronic{w}"] == 0 for s in timed_out for w in ("FL", "FR", "RL", "RR"))
    # from the first status saying so, the pedal alone: the chambers fill again (before the demand, too,
    # times out at the end of the run and releases them)
    fell_back = next(
        i
        for i, (m, n, s) in enumerate(run_c.decoded)
        if i > last_sent and n == "EMULATOR_STATUS" and s["ValveCommandState"] == int(DemandState.TIMED_OUT)
    )
    chambers = [s for m, n, s in run_c.decoded[fell_back + 1 :] if n == "CHAMBER_PRESSURES"]
    settled = chambers[harness.SETTLE_FRAMES - 5 : harness.SETTLE_FRAMES]
    assert len(settled) == 5 and all(s[c] > harness.REAPPLIED_KPA for c in CHAMBERS for s in settled)
    vented = [s for m, n, s in run_c.decoded[: last_sent + 1] if n == "CHAMBER_PRESSURES"][-1]
    assert all(vented[c] < harness.RELEASED_KPA for c in CHAMBERS), f"not dumped under the pedal: {vented}"


def test_candump_piped_into_cantools_decode_decodes_the_ebs_interface(session, db, run_c):
    lines = (session / "c_decoded.txt").read_text().splitlines()
    assert len(lines) == harness.DECODE_FRAMES
    captured = {(m.arbitration_id, bytes(m.data)) for m in run_c.messages}
    names: dict[str, int] = {}
    for line in lines:
        match = LINE.search(line)
        assert match, f"not decoded: {line}"
        assert (int(match[1], 16), bytes.fromhex(match[2])) in captured
        names[match[3]] = names.get(match[3], 0) + 1
    assert {"WHEEL_SPEEDS", "VEHICLE_MOTION", "EMULATOR_TRUTH", "VALVE_COMMANDS"} <= set(names), names
    sample = next(line for line in lines if "WHEEL_SPEEDS(" in line)
    assert "WheelSpeedFL:" in sample and "km/h" in sample


#: Run D's valve pattern, as examples/lockstep_client.c has it: the front axle applied electronically
#: (B + I) over these frames, then dumped (B + E), then passed; the rear passes throughout.
C_APPLY, C_DUMP, C_PASS = 50, 150, 200
APPLY, DUMP = 3, 5


def _c_pattern(k: int) -> tuple[int, int, int, int]:
    front = APPLY if C_APPLY <= k < C_DUMP else DUMP if C_DUMP <= k < C_PASS else 0
    return (front, front, 0, 0)


def test_a_c_client_drives_the_ecu_in_lockstep_on_vcan0(session, db):
    """Run D: examples/lockstep_client.c, on a raw CAN socket, answers every SIM_STEP of an
    `emulator run --clock lockstep` on vcan0 with its valve pattern. Both end cleanly after the
    run's frames; each VALVE_COMMANDS it sent (CRC, counter, bits) is the pattern's for its frame;
    the ECU's frames are those of the same commands through the tick offline, byte for byte; and
    the run's log replays. The speed on this vcan0 is printed (docs/benchmarks.md)."""
    from emulator.bus.lockstep import Codec
    from emulator.bus.tester import CommandSender
    from emulator.cli.main import build_parser
    from emulator.cli.run import ecu_from_namespace
    from emulator.pipeline.tick import frames_now, tick

    ecu_rc, client_rc = (int(x) for x in (session / "d_rc.txt").read_text().split())
    ecu_out = (session / "d_emulator.txt").read_text()
    frames = round(harness.LOCKSTEP_DURATION_S / 0.01)
    assert (ecu_rc, client_rc) == (0, 0), ecu_out + (session / "d_client.txt").read_text()
    assert f"lock-step: {frames} ticks" in ecu_out and "0 stale or repeated" in ecu_out, ecu_out
    assert f"{frames + 1} frames answered, 0 SIM_STEP" in (session / "d_client.txt").read_text()
    logged = list(can.CanutilsLogReader(session / "d_run.log"))
    codec, valves_id = Codec(db), dbc.message(db, "VALVE_COMMANDS").frame_id
    commands = [m for m in logged if m.is_rx and m.arbitration_id == valves_id]
    assert len(commands) == frames + 1
    sender = CommandSender(db)  # the same frames from Python: CRC, counters and bits
    for k, m in enumerate(commands):
        assert bytes(m.data) == bytes(sender.valves(_c_pattern(k)).data), k
    # the same commands, frame k's into tick k, through the ECU offline: the frames the ECU logged
    args = build_parser(["run"]).parse_args(["run", *harness.LOCKSTEP_ECU])
    ecu = ecu_from_namespace(args)
    ecu.j1939.node.claim()  # as the live one claimed (its claim is not compared here)
    ecu.j1939.node.settle()
    offline, sender = [frames_now(ecu)], CommandSender(db)
    for k in range(frames):
        offline.append(tick(ecu, [sender.valves(_c_pattern(k))]))
    names = ("CHAMBER_PRESSURES", "EMULATOR_TRUTH", "CIRCUIT_PRESSURES_1")
    ids = {dbc.message(db, n).frame_id & ~0xFF: n for n in names}

    def payloads(msgs) -> dict[str, list[bytes]]:
        out: dict[str, list[bytes]] = {n: [] for n in names}
        for m in msgs:
            if not m.is_rx and (m.arbitration_id & ~0xFF) in ids and not codec.is_step(m):
                out[ids[m.arbitration_id & ~0xFF]].append(bytes(m.data))
        return out

    want = payloads(m for batch in offline for m in batch)
    assert payloads(logged) == want
    chambers = np.array(
        [
            [v for k, v in db.decode_message("CHAMBER_PRESSURES", d).items() if k in CHAMBERS]
            for d in want["CHAMBER_PRESSURES"]
        ]
    )
    assert (
        chambers[C_DUMP - 1, :2].min() > 300 and chambers[C_DUMP - 1, 2:].max() < RELEASED_KPA
    )  # front applied
    assert chambers[C_PASS - 1, :2].max() < RELEASED_KPA  # and dumped
    replayed = subprocess.run(
        [*EMULATOR, "replay", str(session / "d_run.log")], capture_output=True, text=True, timeout=600
    )
    assert replayed.returncode == 0 and "every one as logged" in replayed.stdout, replayed.stdout
    speed = re.search(r"lock-step: .*?\(([\d.]+) s simulated in ([\d.]+) s", ecu_out)
    print(f"run D ({PLACE.kind}): {speed.group(1)} s simulated in {speed.group(2)} s on vcan0")
