"""The live ECU in real time: on python-can's virtual bus in one process, on udp_multicast across
processes, and ended by SIGTERM with a complete log. Timing is not asserted (shared machines);
behaviour, protocol and cadence in simulated time are."""

from __future__ import annotations

import os
import resource
import signal
import socket
import subprocess
import sys
import threading
import time
import uuid
from pathlib import Path

import can
import numpy as np
import pytest
from helpers import EMULATOR, GROUP, REPO, free_port, udp_bus

from emulator.bus import dbc, e2e
from emulator.bus.tester import DemandSender, decode, drive
from emulator.cli.main import main
from emulator.pipeline.tick import build
from emulator.runner.realtime import RealTimeLoop


def _drive(bus, db, seconds: float, pedal) -> list[can.Message]:
    """Send BRAKE_DEMAND every 10 ms (pedal(t) %), collect everything received."""
    got: list[can.Message] = []
    drive(bus, DemandSender(db), seconds, pedal, on_receive=lambda _t, m: got.append(m))
    return got


def _wait_started(ecu, thread) -> None:
    """Until the loop has compiled and run its first tick (a cold numba cache takes seconds)."""
    while thread.is_alive() and ecu.frame == 0:
        time.sleep(0.01)


def _by_name(db, msgs):
    out: dict[str, list] = {}
    for m in msgs:
        d = decode(db, m)
        if d is not None:
            out.setdefault(d[0], []).append((m, d[1]))
    return out


def _check_cadence(frames):
    counters = np.array([d["Counter"] for _, d in frames["CHAMBER_PRESSURES"]], dtype=int)
    assert np.all(np.diff(counters) % 16 == 1), "a CHAMBER_PRESSURES frame was lost"
    assert all(e2e.crc_ok(m.data) for m, _ in frames["CHAMBER_PRESSURES"])
    sim = np.array([d["SimTime"] for _, d in frames["EMULATOR_STATUS"]])
    assert np.allclose(np.diff(sim), 0.1)  # one status per 10 frames of 10 ms, in simulated time
    ratio = len(frames["CHAMBER_PRESSURES"]) / len(frames["EMULATOR_STATUS"])
    assert 9 <= ratio <= 11


@pytest.mark.realtime
def test_live_on_the_virtual_bus(params, db):
    channel = f"test-{uuid.uuid4()}"
    ecu_bus = can.Bus(interface="virtual", channel=channel)
    tester_bus = can.Bus(interface="virtual", channel=channel)
    ecu = build(params, db)
    stop = threading.Event()
    loop = RealTimeLoop(ecu, ecu_bus, stop=stop, spin_ns=0)
    result = {}
    thread = threading.Thread(target=lambda: result.setdefault("stats", loop.run()))
    thread.start()
    try:
        _wait_started(ecu, thread)
        got = _drive(tester_bus, db, 2.0, lambda t: 100.0 if t > 0.4 else 0.0)
    finally:
        stop.set()
        thread.join(10)
        ecu_bus.shutdown()
        tester_bus.shutdown()
    frames = _by_name(db, got)
    fl = [d["PressureFL"] for _, d in frames["CHAMBER_PRESSURES"]]
    assert fl[0] == 0.0 and max(fl) > 500.0  # demand in, pressure responds
    _check_cadence(frames)
    assert result["stats"].ticks >= len(frames["CHAMBER_PRESSURES"])
    assert ecu.demand.accepted > 100 and sum(ecu.demand.rejected.values()) == 0


def _emulator(*args: str, log: Path | None = None, port: int) -> subprocess.Popen:
    cmd = [
        *EMULATOR,
        "run",
        *udp_bus(port),
        *args,
    ]
    if log is not None:
        cmd += ["--log", str(log)]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=REPO)
    line = proc.stdout.readline()  # the start-up line: compiled and on the bus
    assert line.startswith("emulator on udp_multicast"), line + proc.stderr.read()
    return proc


@pytest.mark.realtime
def test_live_across_processes_on_udp_multicast(db, tmp_path):
    port = free_port()
    proc = _emulator("--duration", "4", port=port)
    bus = can.Bus(interface="udp_multicast", channel=GROUP, port=port)
    try:
        got = _drive(bus, db, 4.5, lambda t: 100.0 if 0.5 < t < 2.5 else 0.0)
    finally:
        bus.shutdown()
    out, err = proc.communicate(timeout=30)
    assert proc.returncode == 0, err
    assert "period deviation p50" in out and "overruns" in out
    frames = _by_name(db, got)
    fl = np.array([d["PressureFL"] for _, d in frames["CHAMBER_PRESSURES"]])
    rr = np.array([d["PressureRR"] for _, d in frames["CHAMBER_PRESSURES"]])
    assert fl.max() > 700 and rr.max() > 700 and fl[-1] < 20 and rr[-1] < 20
    _check_cadence(frames)


@pytest.mark.realtime
def test_a_reader_of_stdout_that_goes_away_ends_the_run_quietly_with_its_log_whole(tmp_path):
    """`emulator run | head -2`: the reader leaves; the run's next line (the J1939 claim, written by the
    log printer's thread) meets a broken pipe. The run then ends as a Unix tool does, at once, exit 0,
    no traceback, its log complete; before, the printer's thread died with a traceback and the run went
    on for its whole duration."""
    log = tmp_path / "run.log"
    proc = _emulator("--duration", "120", log=log, port=free_port())
    try:
        assert proc.stdout.readline().startswith("EMULATOR_CONTROL: ")
        proc.stdout.close()  # as `head -2` exits
        assert proc.wait(timeout=60) == 0
    finally:
        proc.kill()  # (a run that went on must not stay, pinned and under SCHED_FIFO)
    err = proc.stderr.read()
    assert "Traceback" not in err and "BrokenPipeError" not in err, err
    frames = list(can.LogReader(str(log)))
    assert frames and frames[-1].timestamp - frames[0].timestamp < 60


@pytest.mark.realtime
def test_sigterm_ends_cleanly_with_a_complete_log(db, tmp_path):
    log = tmp_path / "run.log"
    port = free_port()
    proc = _emulator(log=log, port=port)
    bus = can.Bus(interface="udp_multicast", channel=GROUP, port=port)
    try:
        _drive(bus, db, 1.5, lambda t: 60.0)
    finally:
        bus.shutdown()
    proc.send_signal(signal.SIGTERM)
    out, err = proc.communicate(timeout=30)
    assert proc.returncode == 0, err
    assert f"wrote {log}" in out
    messages = list(can.LogReader(str(log)))
    assert len(messages) > 100
    names = _by_name(db, messages)
    assert {"BRAKE_DEMAND", "CHAMBER_PRESSURES", "EMULATOR_STATUS"} <= set(names)
    assert log.read_text().endswith("\n")
    decoded = subprocess.run(
        [sys.executable, "-m", "cantools", "decode", str(dbc.DEFAULT_DBC)],
        input=log.read_text(),
        capture_output=True,
        text=True,
        check=True,
    ).stdout
    assert "CHAMBER_PRESSURES(" in decoded and "PressureFL:" in decoded


@pytest.mark.realtime
@pytest.mark.parametrize("signum", [signal.SIGTERM, signal.SIGINT], ids=["SIGTERM", "SIGINT"])
@pytest.mark.parametrize("after_s", [0.3, 0.8, 1.5])
def test_sigterm_during_start_up_ends_cleanly(tmp_path, after_s, signum):
    """Stopped while it imports, compiles or claims its address: exit 0, a summary, a complete log;
    by Ctrl-C as by SIGTERM (before, SIGINT there printed a KeyboardInterrupt traceback)."""
    log = tmp_path / "start.log"
    cmd = [
        *EMULATOR,
        "run",
        "--interface",
        "virtual",
        "--channel",
        "startup",
        "--log",
        str(log),
    ]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=REPO)
    time.sleep(after_s)
    proc.send_signal(signum)
    out, err = proc.communicate(timeout=120)
    assert proc.returncode == 0, (out, err)
    assert "Traceback" not in err
    assert " ticks" in out and f"wrote {log}" in out
    assert log.exists() and not list(tmp_path.glob(".*.part*"))
    frames = list(can.LogReader(str(log)))  # complete: every line reads back
    assert all(m.arbitration_id for m in frames)


@pytest.mark.realtime
@pytest.mark.parametrize("after_s", [0.2, 0.6, 1.5, 3.0])
def test_ctrl_c_at_any_moment_is_one_line_and_exit_130(after_s):
    """Before: SIGINT 0.5-1.5 s after launch printed a KeyboardInterrupt traceback through the imports.
    Now, while it imports, loads the model or runs: one line, exit status 130."""
    cmd = [sys.executable, "-m", "emulator", "simulate", "--pedal", "0:0", "--duration", "100000"]
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True, cwd=REPO)
    time.sleep(after_s)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 130 and err.endswith("emulator: interrupted\n") and "Traceback" not in err
    others = err.splitlines()[:-1]  # at most the run's estimate of its wall time, said once
    assert len(others) <= 1 and all(
        line.startswith("simulate: 100000 s of simulated time") for line in others
    )


@pytest.mark.realtime
def test_other_commands_still_end_on_sigterm():
    cmd = [sys.executable, "-m", "emulator", "simulate", "--pedal", "0:0", "--duration", "100000"]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=REPO)
    time.sleep(1.5)
    proc.send_signal(signal.SIGTERM)
    proc.communicate(timeout=60)
    assert proc.returncode == -signal.SIGTERM


@pytest.mark.realtime
@pytest.mark.parametrize(
    "args",
    [
        ["--interface", "virtual", "--duration", "0.2"],  # a run that ends
        ["--interface", "socketcan", "--channel", "vcannope7", "--duration", "1"],  # refused after pinning
    ],
    ids=["ended", "refused"],
)
def test_run_called_in_process_gives_the_caller_back_its_cpus_and_policy(args, capsys):
    if len(os.sched_getaffinity(0)) < 2:
        pytest.skip("one CPU: the run does not pin itself")
    if os.geteuid() != 0 and resource.getrlimit(resource.RLIMIT_RTPRIO)[0] < 10:
        pytest.skip("SCHED_FIFO not permitted here: the run stays an ordinary process")
    before = (os.sched_getscheduler(0), os.sched_getparam(0).sched_priority, os.sched_getaffinity(0))
    code = main(["run", *args])
    out = capsys.readouterr().out
    if args[1] == "virtual":
        assert code == 0 and "pinned to CPU" in out and "SCHED_FIFO" in out  # it did change them
    else:
        assert code == 2
    assert (os.sched_getscheduler(0), os.sched_getparam(0).sched_priority, os.sched_getaffinity(0)) == before


def _kernel_has_can() -> bool:
    try:
        socket.socket(socket.AF_CAN, socket.SOCK_RAW, socket.CAN_RAW).close()
    except OSError:
        return False
    return True


def test_missing_vcan_says_how_to_create_it_or_what_to_use_instead():
    """With CAN in the kernel: how to create the interface; without (as here): that none can be made."""
    channel = "vcannope9"
    proc = subprocess.run(
        [
            *EMULATOR,
            "run",
            "--interface",
            "socketcan",
            "--channel",
            channel,
            "--duration",
            "1",
        ],
        capture_output=True,
        text=True,
        cwd=REPO,
        env={**os.environ, "CAN_INTERFACE": "", "CAN_CHANNEL": ""},
    )
    assert proc.returncode == 2
    create = f"ip link add dev {channel} type vcan; ip link set up {channel}"
    if _kernel_has_can():
        assert create in proc.stderr
    else:
        assert "this kernel has no CAN support, so no vcan interface can be made here" in proc.stderr
        assert create not in proc.stderr
    assert "--interface udp_multicast --channel 239.74.163.2" in proc.stderr
    assert proc.stderr.count("\n") == 1 and "Traceback" not in proc.stderr


@pytest.mark.realtime
def test_demo_runs_the_ecu_with_its_tester(tmp_path):
    proc = subprocess.run(
        [sys.executable, "-m", "emulator", "demo", "--embedded", "--out", str(tmp_path)],
        capture_output=True,
        text=True,
        cwd=REPO,
        timeout=120,
    )
    assert proc.returncode == 0, proc.stderr
    out = proc.stdout
    assert "CHAMBER_PRESSURES kPa" in out and "0CFF2080" in out
    assert "rejected: dlc 1, crc 1, repeated 1" in out  # the tester's three malformed frames
    peaks = [
        float(line.split("FL")[1].split(",")[0])
        for line in out.splitlines()
        if "CHAMBER_PRESSURES kPa" in line
    ]
    assert max(peaks) > 700 and peaks[-1] < 5
    assert (tmp_path / "demo.png").read_bytes()[:4] == b"\x89PNG"
    assert len(list(can.LogReader(str(tmp_path / "demo.log")))) > 3000


class _FlakyBus(can.BusABC):
    """A bus whose receive raises now and then, and whose send fails now and then."""

    def __init__(self, channel: str) -> None:
        self._inner = can.Bus(interface="virtual", channel=channel)
        self._n = 0
        super().__init__(channel=channel)

    def _recv_internal(self, timeout):
        self._n += 1
        if self._n % 7 == 0:
            raise ValueError("garbage datagram")
        return self._inner.recv(timeout), False

    def send(self, msg, timeout=None):
        if msg.arbitration_id & 0xFF00 == 0x2500:  # every EMULATOR_REJECTS frame
            raise OSError(105, "No buffer space available")
        self._inner.send(msg, timeout)

    def shutdown(self):
        self._inner.shutdown()
        super().shutdown()


@pytest.mark.realtime
def test_bus_errors_are_counted_never_fatal(params, db):
    channel = f"test-{uuid.uuid4()}"
    bus = _FlakyBus(channel)
    tester = can.Bus(interface="virtual", channel=channel)
    ecu = build(params, db)
    stop = threading.Event()
    loop = RealTimeLoop(ecu, bus, duration_s=1.0, stop=stop, spin_ns=0)
    result = {}
    thread = threading.Thread(target=lambda: result.setdefault("stats", loop.run()))
    thread.start()
    try:
        _wait_started(ecu, thread)
        got = _drive(tester, db, 1.5, lambda t: 80.0)
    finally:
        thread.join(10)
        bus.shutdown()
        tester.shutdown()
    stats = result["stats"]
    assert stats.ticks == 100 and stats.receive_errors > 0 and stats.send_errors == 10
    told = [line for line in ecu.log if "was not sent" in line]
    assert len(told) == 1 and "No buffer space available" in told[0], told
    names = _by_name(db, got)
    assert (
        "EMULATOR_REJECTS" not in names and max(d["PressureFL"] for _, d in names["CHAMBER_PRESSURES"]) > 300
    )


class _SlowBus(can.BusABC):
    """A virtual bus whose every send takes at least SEND_NS: a tick's frames (7 or more) then take
    longer than the loop's yield of 0.3 ms, as they do on udp_multicast (0.2-0.6 ms measured)."""

    SEND_NS = 60_000

    def __init__(self, channel: str) -> None:
        self._inner = can.Bus(interface="virtual", channel=channel)
        super().__init__(channel=channel)

    def _recv_internal(self, timeout):
        return self._inner.recv(timeout), False

    def send(self, msg, timeout=None):
        end = time.perf_counter_ns() + self.SEND_NS
        while time.perf_counter_ns() < end:
            pass
        self._inner.send(msg, timeout)

    def shutdown(self):
        self._inner.shutdown()
        super().shutdown()


@pytest.mark.realtime
def test_the_loop_yields_after_its_sends_however_long_they_took(params, db):
    """Issue 12, defect 19: the yield that frees the CPU for the receivers of the frames just sent was
    skipped whenever the sends had taken longer than the yield itself (in 16 % of the ticks on
    udp_multicast), and a receiver queued behind the loop then waited for the whole tick: here, with
    every tick's sends longer than the yield, it would be skipped in every tick. Now only a loop
    catching up may skip it: a tick that started so late that its yield would end in the period's
    second half. On a loaded machine that is a few ticks (3 of 30 in one CI run, 2 of them counted
    as overruns), so the test asks for most ticks, not all but the overruns."""
    channel = f"test-{uuid.uuid4()}"
    bus = _SlowBus(channel)
    ecu = build(params, db)
    loop = RealTimeLoop(ecu, bus, duration_s=0.3, spin_ns=0)
    try:
        stats = loop.run()
    finally:
        bus.shutdown()
    per_tick = stats.sent / stats.ticks
    assert per_tick * _SlowBus.SEND_NS > loop.yield_ns  # the sends outlast the yield
    assert stats.ticks == 30 and stats.yields > stats.ticks // 2


class _PolicyBus(can.BusABC):
    """A virtual bus that notes the scheduling policy of the thread that sends and of the one that
    receives."""

    def __init__(self, channel: str) -> None:
        self._inner = can.Bus(interface="virtual", channel=channel)
        self.send_policies: set[int] = set()
        self.recv_policies: set[int] = set()
        super().__init__(channel=channel)

    def _recv_internal(self, timeout):
        self.recv_policies.add(os.sched_getscheduler(0))
        return self._inner.recv(timeout), False

    def send(self, msg, timeout=None):
        self.send_policies.add(os.sched_getscheduler(0))
        self._inner.send(msg, timeout)

    def shutdown(self):
        self._inner.shutdown()
        super().shutdown()


@pytest.mark.realtime
@pytest.mark.parametrize("scope", ["loop", "timing"])
def test_the_fifo_scope_keeps_the_priority_for_the_sends_and_drops_it_for_the_compute(params, db, scope):
    """`--rt-scope timing`: SCHED_FIFO for the wait and the sends only; the drain and the tick at normal
    priority, so that a receiver woken on the loop's CPU is not held behind the compute. The loop runs
    in a thread of its own under SCHED_FIFO (the policy is per thread on Linux)."""
    bus, ecu = _PolicyBus(f"test-{uuid.uuid4()}"), build(params, db)
    loop = RealTimeLoop(ecu, bus, duration_s=0.1, spin_ns=0, rt_scope=scope)
    failure: list[BaseException] = []

    def run() -> None:
        try:
            os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(1))
        except PermissionError as exc:
            failure.append(exc)
            return
        loop.run()

    thread = threading.Thread(target=run)
    thread.start()
    thread.join(timeout=30)
    bus.shutdown()
    if failure:
        pytest.skip(f"SCHED_FIFO not permitted here: {failure[0]}")
    assert loop.stats is not None and loop.stats.ticks == 10
    assert bus.send_policies == {os.SCHED_FIFO}
    assert bus.recv_policies == ({os.SCHED_OTHER} if scope == "timing" else {os.SCHED_FIFO})


def test_an_unknown_fifo_scope_is_refused_by_name(params, db):
    bus = can.Bus(interface="virtual", channel=f"test-{uuid.uuid4()}")
    try:
        with pytest.raises(ValueError, match="rt_scope 'sends': expected one of loop, timing"):
            RealTimeLoop(build(params, db), bus, rt_scope="sends")
    finally:
        bus.shutdown()
