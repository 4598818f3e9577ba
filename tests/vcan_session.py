"""The SocketCAN session of tests/test_vcan.py, driven by events, not by sleeps.

Runs on a host with vcan0, or as the init job of a virtme-ng guest:

    python tests/vcan_session.py OUT      (OUT/config.json and the frame lists written by the harness)

It drives ``emulator run`` on vcan0 with can-utils and records everything in OUT;
pytest makes the assertions from those files. Every step waits until the capture
shows what the step before it caused (counted in the emulator's own 10 ms frames,
so in simulated time), with generous limits, so that a busy machine only makes the
session slower, never different:

Run A: the emulator starts; demand frames go out one ``cansend`` each (full pedal,
release, full pedal then silence), each phase sent once the capture has the
last; SETTLE_FRAMES frames of the emulator's follow the release; the silence
lasts until EMULATOR_STATUS reports the timeout and the chambers are released;
one EMULATOR_CONTROL frame injects a sensor fault, and the run ends once the
emulator reports it. ``candump -L -d`` records it all (``-d`` writes a
DROPCOUNT line for any frame the capture lost: the session refuses those),
and ``candump -L | python -m cantools decode`` decodes it live.
Run B: a fresh emulator, started with no bus options (socketcan on vcan0, as the
README has it) and ``--log``; the BRAKE_DEMAND frames of run A replayed with
``canplayer -I``; the run ends once the timeout's release shows, and
``emulator replay`` reruns its log.
Run C: the loop closed on vcan0. The emulator with a vehicle coasting, and
``emulator abs-reference`` as a process of its own, answering every
WHEEL_SPEEDS frame with VALVE_COMMANDS; a full pedal by cansend; the run
goes on until EMULATOR_TRUTH reports the vehicle stopped and the ABS's
``--trace`` shows it has seen the stop (a guest's ABS can run seconds
behind), then the ABS is stopped and its commands time out. Then VALVE_COMMANDS frames by cansend
(every wheel dumped) beside the pedal, and silence: once the commands time
out (before the demand), the pedal brakes again, the pneumatic backup. A
second ``candump | cantools decode`` pipe, filtered to the EBS interface's
messages, decodes them over those cansend frames.

Run D: lock-step. An ``emulator run --clock lockstep`` started during run B's
replay waits for its client; then examples/lockstep_client.c (built on the
host with cc) answers every SIM_STEP with its fixed valve pattern on a raw CAN
socket. pytest replays the ECU's ``--log`` with ``emulator replay``, on the host.

Captures are written to the machine's own /tmp (not a guest's shared folder, which
is slow to write) and copied to OUT at the end, whatever happens.
"""

from __future__ import annotations

import contextlib
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from emulator.bus import dbc
from emulator.bus.demand import DemandState
from emulator.bus.tester import message_of

OUT = Path(sys.argv[1])
CONFIG = json.loads((OUT / "config.json").read_text())
os.environ.update(CONFIG["env"])
PYTHON = CONFIG["python"]
DB = dbc.load()
#: Frames of the emulator's (10 ms each) that follow each phase before the next step.
SETTLE_FRAMES = CONFIG["settle_frames"]
#: The longest any one step may wait [s]: generous, a software-emulated guest on a busy host is slow.
STEP_LIMIT_S = CONFIG["step_limit_s"]
#: The ECU's options of every run (`emulator replay` takes them too).
ECU_OPTIONS = ["--allow-control", "--timeout-ms", str(CONFIG["timeout_ms"]), "--timeout-policy", "release"]
#: How often a wait reads the capture again [s].
POLL_S = 0.2
#: candump drops frames when it falls behind (the socket buffer fills): give it room.
RCVBUF = "8388608"
CHAMBERS = ("PressureFL", "PressureFR", "PressureRL", "PressureRR")
DEMAND_ID = int(CONFIG["demand_id"], 16)
CONTROL_ID = int(CONFIG["control_id"], 16)
VALVES_ID = int(CONFIG["valves_id"], 16)
#: candump's mask for a J1939 message from any sender at any priority (data page, PF, PS).
PGN_MASK = 0x03FFFF00
#: The messages of the EBS interface that run C's decode pipe takes.
EBS_MESSAGES = ("WHEEL_SPEEDS", "VEHICLE_MOTION", "EMULATOR_TRUTH", "VALVE_COMMANDS")
EBS_INTERFACE = tuple(dbc.message(DB, n).frame_id for n in EBS_MESSAGES)
TIMED_OUT, VALID = int(DemandState.TIMED_OUT), int(DemandState.VALID)


def note(text: str) -> None:
    with open(OUT / "session.txt", "a") as f:
        f.write(f"{time.time():.3f} {text}\n")


class Failed(Exception):
    pass


def softnet_drops() -> int:
    """Frames the kernel dropped before any socket saw them (its input backlog full), over all CPUs:
    the second column of /proc/net/softnet_stat. A software-emulated guest can defer the backlog's
    processing until it overflows; neither candump nor the sender is told."""
    rows = Path("/proc/net/softnet_stat").read_text().splitlines()
    return sum(int(row.split()[1], 16) for row in rows)


def record_losses(run: str, before: int) -> None:
    """The kernel's drops over ``run``, in OUT/losses.json (the test weighs counter gaps against them)."""
    path = OUT / "losses.json"
    losses = json.loads(path.read_text()) if path.exists() else {}
    losses[run] = {"kernel_drops": softnet_drops() - before}
    path.write_text(json.dumps(losses))
    note(f"run {run}: {losses[run]['kernel_drops']} frames dropped by the kernel's backlog")


#: The messages whose signals the waits read: decoding only these, the reader is 3x faster (0.12 s
#: against 0.33 s for run A's 27899 frames, on the host), so that a software-emulated guest's keeps up.
DECODED = {
    "CHAMBER_PRESSURES",
    "CIRCUIT_PRESSURES_1",
    "EMULATOR_REJECTS",
    "EMULATOR_STATUS",
    "EMULATOR_TRUTH",
}


class Capture:
    """A ``candump -L -d`` file read as it grows: frames named by the DBC (the signals of DECODED's
    messages decoded), DROPCOUNT lines kept apart."""

    def __init__(self, path: Path) -> None:
        self.path = path
        self.offset = 0
        self.rest = ""
        self.frames: list[tuple[int, str | None, dict]] = []  # (id, message name, signals)
        self.drops: list[str] = []

    def read(self) -> None:
        if not self.path.exists():
            return
        with open(self.path) as f:
            f.seek(self.offset)
            chunk = f.read()
            self.offset = f.tell()
        lines = (self.rest + chunk).split("\n")
        self.rest = lines.pop()  # a line candump has not finished writing
        for line in lines:
            if line.startswith("DROPCOUNT"):
                self.drops.append(line)
                continue
            parts = line.split()
            if len(parts) < 3 or "#" not in parts[2]:
                continue
            ident, _, data = parts[2].partition("#")
            frame_id = int(ident, 16)
            m = message_of(DB, frame_id, extended=len(ident) == 8)
            if m is None:
                self.frames.append((frame_id, None, {}))
            else:
                signals = m.decode(bytes.fromhex(data), decode_choices=False) if m.name in DECODED else {}
                self.frames.append((frame_id, m.name, signals))

    def named(self, name: str) -> list[dict]:
        return [s for _, n, s in self.frames if n == name]

    def index_of(self, ident: int, nth: int) -> int | None:
        """Position of the nth (1-based) frame with this identifier, or None."""
        seen = 0
        for i, (fid, _, _) in enumerate(self.frames):
            if fid == ident:
                seen += 1
                if seen == nth:
                    return i
        return None

    def count_after(self, position: int, name: str) -> int:
        return sum(1 for _, n, _ in self.frames[position + 1 :] if n == name)


def wait(what: str, capture: Capture, done, proc: subprocess.Popen | None = None) -> None:
    """Poll ``capture`` until ``done(capture)``; fail after STEP_LIMIT_S or if ``proc`` exits."""
    start = time.monotonic()
    while True:
        capture.read()
        if capture.drops:
            raise Failed(f"candump lost frames: {capture.drops[0]}")
        if done(capture):
            note(f"{what} after {time.monotonic() - start:.1f} s")
            return
        if proc is not None and proc.poll() is not None:
            raise Failed(f"the emulator exited (rc {proc.returncode}) while waiting for {what}")
        if time.monotonic() - start > STEP_LIMIT_S:
            raise Failed(f"no {what} within {STEP_LIMIT_S} s")
        time.sleep(POLL_S)


def settled_after(nth_demand: int, frames: int = SETTLE_FRAMES):
    """The nth demand frame captured, and ``frames`` emulator frames after it."""

    def done(c: Capture) -> bool:
        i = c.index_of(DEMAND_ID, nth_demand)
        return i is not None and c.count_after(i, "CHAMBER_PRESSURES") >= frames

    return done


def _status_then_chambers(c: Capture, ident: int, nth: int, status_ok, chamber_ok, judged: int) -> bool:
    """After the nth frame with ``ident``: an EMULATOR_STATUS with ``status_ok``, then ``judged``
    CHAMBER_PRESSURES frames in a row with ``chamber_ok`` for every chamber, the last of them
    SETTLE_FRAMES or more after the status. Decided on the frames, in simulated time, however seldom
    it is polled: a guest's reader that falls behind reads many frames at once, and a state that held
    only for a while (the pedal's fallback, before the demand too times out) is still seen."""
    i = c.index_of(ident, nth)
    if i is None:
        return False
    later = c.frames[i + 1 :]
    t = next((k for k, (_, n, s) in enumerate(later) if n == "EMULATOR_STATUS" and status_ok(s)), None)
    if t is None:
        return False
    run = 0
    for seen, s in enumerate((s for _, n, s in later[t:] if n == "CHAMBER_PRESSURES"), start=1):
        run = run + 1 if all(chamber_ok(s[k]) for k in CHAMBERS) else 0
        if run >= judged and seen >= SETTLE_FRAMES:
            return True
    return False


def timed_out_and_released(nth_demand: int, released_kpa: float):
    """After the nth demand frame: a TIMED_OUT status, then chambers released for SETTLE_FRAMES frames."""
    return lambda c: _status_then_chambers(
        c,
        DEMAND_ID,
        nth_demand,
        lambda s: s["DemandState"] == int(DemandState.TIMED_OUT),
        lambda kpa: kpa < released_kpa,
        SETTLE_FRAMES,
    )


def fault_reported(value: float):
    """The control frame captured; after it, the sensor at ``value`` and the emulator counting it."""

    def done(c: Capture) -> bool:
        i = c.index_of(CONTROL_ID, 1)
        if i is None:
            return False
        later = c.frames[i + 1 :]
        z3 = [s["PressureZ3"] for _, n, s in later if n == "CIRCUIT_PRESSURES_1"]
        status = [s for _, n, s in later if n == "EMULATOR_STATUS"]
        rejects = [s for _, n, s in later if n == "EMULATOR_REJECTS"]
        return bool(
            z3
            and abs(z3[-1] - value) <= 0.125
            and status
            and status[-1]["ActiveFaults"] == 1
            and rejects
            and rejects[-1]["ControlAccepted"] == 1
        )

    return done


def stopped_after(nth_demand: int):
    """After the nth demand frame: EMULATOR_TRUTH says the vehicle stands."""

    def done(c: Capture) -> bool:
        i = c.index_of(DEMAND_ID, nth_demand)
        return i is not None and any(
            n == "EMULATOR_TRUTH" and s["Stopped"] == 1 for _, n, s in c.frames[i + 1 :]
        )

    return done


def abs_saw_the_stop(trace: Path):
    """The ABS's ``--trace`` shows every wheel at 0 km/h: it has answered the frames of the stop."""

    def done(_: Capture) -> bool:
        lines = trace.read_text().splitlines() if trace.exists() else []
        return any(
            line.lstrip().startswith("WHEEL_SPEEDS") and line.count(" 0.00 km/h") == 4 for line in lines
        )

    return done


def commands_timed_out(after: int):
    """A status after capture position ``after`` with the valve commands timed out, no wheel electronic."""

    def done(c: Capture) -> bool:
        return any(
            n == "EMULATOR_STATUS" and s["ValveCommandState"] == TIMED_OUT and s["ElectronicFL"] == 0
            for _, n, s in c.frames[after + 1 :]
        )

    return done


#: Of the frames after the pneumatic fallback, the last this many must show every chamber reapplied.
REAPPLIED_FRAMES = 5


def fallback_after(nth_valves: int, reapplied_kpa: float):
    """After the nth VALVE_COMMANDS frame: the commands timed out while the demand is valid, and then
    SETTLE_FRAMES frames, the last REAPPLIED_FRAMES with every chamber above ``reapplied_kpa``."""
    return lambda c: _status_then_chambers(
        c,
        VALVES_ID,
        nth_valves,
        lambda s: s["ValveCommandState"] == TIMED_OUT and s["DemandState"] == VALID,
        lambda kpa: kpa > reapplied_kpa,
        REAPPLIED_FRAMES,
    )


def emulator_sending(c: Capture) -> bool:
    return len(c.named("CHAMBER_PRESSURES")) > 0


class Session:
    def __init__(self, work: Path) -> None:
        self.work = work
        self.procs: list[subprocess.Popen] = []
        self.files = contextlib.ExitStack()

    def file(self, path: Path):
        return self.files.enter_context(open(path, "w"))

    def candump(self, name: str, *args: str) -> subprocess.Popen:
        out = self.file(self.work / name)
        proc = subprocess.Popen(["candump", "-L", "-d", "-r", RCVBUF, *args, "vcan0"], stdout=out)
        self.procs.append(proc)
        return proc

    def start_emulator(
        self, run: str, capture: Capture, *extra: str, default_bus: bool = False
    ) -> subprocess.Popen:
        """``emulator run`` on vcan0: named by its options, or (``default_bus``) by none, as the README
        starts it."""
        log = self.file(OUT / f"{run}_emulator.txt")
        bus = [] if default_bus else ["--interface", "socketcan", "--channel", "vcan0"]
        cmd = [PYTHON, "-m", "emulator", "run", *bus, *ECU_OPTIONS, *extra]
        proc = subprocess.Popen(cmd, stdout=log, stderr=subprocess.STDOUT)
        self.procs.append(proc)
        wait(f"run {run}: the emulator's first frame", capture, emulator_sending, proc)
        return proc

    def send(self, name: str) -> None:
        frames = (OUT / name).read_text().split()
        note(f"sending {name}: {len(frames)} frames")
        for frame in frames:
            subprocess.run(["cansend", "vcan0", frame], check=True)
            time.sleep(CONFIG["pace_s"])
        note(f"sent {name}")

    @staticmethod
    def stop(proc: subprocess.Popen, what: str) -> None:
        proc.send_signal(2)
        rc = proc.wait(timeout=STEP_LIMIT_S)
        if rc != 0:
            raise Failed(f"{what} exited with status {rc} on SIGINT")

    @staticmethod
    def end_capture(proc: subprocess.Popen) -> None:
        proc.terminate()
        proc.wait(timeout=STEP_LIMIT_S)

    def finish(
        self, dump: subprocess.Popen, capture: Capture, decoder: subprocess.Popen | None, run: str
    ) -> None:
        """The end of a run: its decode pipe done (if any), its capture ended and read, no frame lost."""
        if decoder is not None:
            rc = decoder.wait(timeout=STEP_LIMIT_S)
            if rc != 0:
                raise Failed(f"candump | cantools decode ({run}) exited with status {rc}")
        self.end_capture(dump)
        capture.read()
        if capture.drops:
            raise Failed(f"candump lost frames: {capture.drops[0]}")

    def decode_pipe(self, name: str, ids: tuple[int, ...] = ()) -> subprocess.Popen:
        """``candump -L -n N vcan0[,id:mask...] | python -m cantools decode``, into ``name`` (only the frames
        of ``ids``, any sender, if given); returns the decoder."""
        decoded = self.file(self.work / name)
        channel = ",".join(["vcan0", *(f"{i:08X}:{PGN_MASK:08X}" for i in ids)])
        piped = subprocess.Popen(
            ["candump", "-L", "-r", RCVBUF, "-n", str(CONFIG["decode_frames"]), channel],
            stdout=subprocess.PIPE,
        )
        decoder = subprocess.Popen(
            [PYTHON, "-m", "cantools", "decode", "--single-line", CONFIG["dbc"]],
            stdin=piped.stdout,
            stdout=decoded,
        )
        piped.stdout.close()
        self.procs += [piped, decoder]
        return decoder

    def run_a(self) -> None:
        drops = softnet_drops()
        capture = Capture(self.work / "a_all.log")
        dump = self.candump("a_all.log")
        decoder = self.decode_pipe("a_decoded.txt")
        time.sleep(0.5)  # candump's sockets bound (the emulator's start takes seconds more)
        emu = self.start_emulator("a", capture)
        n = CONFIG["phase_frames"]
        self.send("apply.txt")
        # Straight on to the release (a pause longer than the demand timeout would release the
        # chambers before it): only once the capture has every apply frame.
        wait("run A: apply captured", capture, settled_after(n, 0), emu)
        self.send("release.txt")
        wait("run A: release settled", capture, settled_after(2 * n), emu)
        self.send("apply_then_silence.txt")
        released = timed_out_and_released(3 * n, CONFIG["released_kpa"])
        wait("run A: timeout and release", capture, released, emu)
        self.send("control.txt")
        wait("run A: the injected fault reported", capture, fault_reported(CONFIG["fault_value"]), emu)
        self.stop(emu, "the emulator of run A")
        note("run A stopped")
        self.finish(dump, capture, decoder, "run A")
        record_losses("a", drops)
        # The demand frames of run A, for canplayer: the capture's lines with the demand identifier.
        demand = [
            line
            for line in (self.work / "a_all.log").read_text().splitlines()
            if f" {DEMAND_ID:08X}#" in line
        ]
        (self.work / "a_demand.log").write_text("\n".join(demand) + "\n")
        note(f"run A: {len(capture.frames)} frames captured, {len(demand)} of them demands")

    def run_b(self) -> None:
        drops = softnet_drops()
        capture = Capture(self.work / "b_all.log")
        dump = self.candump("b_all.log")
        time.sleep(0.5)
        run_log = self.work / "b_run.log"
        emu = self.start_emulator("b", capture, "--log", str(run_log), default_bus=True)
        note("replaying")
        subprocess.run(["canplayer", "-I", str(self.work / "a_demand.log")], check=True)
        note("replayed")
        n = 3 * CONFIG["phase_frames"]
        wait("run B: timeout and release", capture, timed_out_and_released(n, CONFIG["released_kpa"]), emu)
        self.stop(emu, "the emulator of run B")
        self.finish(dump, capture, None, "run B")
        record_losses("b", drops)
        note(f"run B: {len(capture.frames)} frames captured")
        # run D's ECU starts now, beside the replay (neither runs in real time), and waits for its client
        self.start_lockstep_ecu()
        # the run's own log through the tick again, on this machine (pytest judges the result)
        with open(OUT / "b_replay.txt", "w") as out:
            replay = [PYTHON, "-m", "emulator", "replay", str(run_log), *ECU_OPTIONS, "--show", "3"]
            rc = subprocess.run(replay, stdout=out, stderr=subprocess.STDOUT, timeout=STEP_LIMIT_S).returncode
        (OUT / "b_replay_rc.txt").write_text(f"{rc}\n")
        note(f"run B: its log replayed, exit {rc}")

    def start_lockstep_ecu(self) -> None:
        """Run D's ECU: ``emulator run --clock lockstep`` on vcan0, waiting for the C client's READY."""
        log = self.file(OUT / "d_emulator.txt")
        cmd = [PYTHON, "-m", "emulator", "run", "--interface", "socketcan", "--channel", "vcan0"]
        cmd += [
            "--clock",
            "lockstep",
            "--lockstep-clients",
            "0x0B",
            "--duration",
            str(CONFIG["lockstep_duration_s"]),
        ]
        cmd += [*CONFIG["lockstep_ecu"], "--lockstep-start-timeout-s", str(3 * STEP_LIMIT_S)]
        cmd += ["--lockstep-timeout-ms", str(1000 * STEP_LIMIT_S), "--log", str(self.work / "d_run.log")]
        self.lockstep_ecu = subprocess.Popen(cmd, stdout=log, stderr=subprocess.STDOUT)
        self.procs.append(self.lockstep_ecu)
        note("run D: the lock-step ECU started")

    def run_d(self) -> None:
        """Run D: the C client (examples/lockstep_client.c) in lock-step with the ECU started in run B."""
        client_log = self.file(OUT / "d_client.txt")
        t0 = time.monotonic()
        client = subprocess.Popen(
            [CONFIG["lockstep_client"], "vcan0"], stdout=client_log, stderr=subprocess.STDOUT
        )
        self.procs.append(client)
        rc = self.lockstep_ecu.wait(timeout=3 * STEP_LIMIT_S)
        crc = client.wait(timeout=STEP_LIMIT_S)
        note(
            f"run D: the ECU exited {rc}, the C client {crc}, "
            f"{time.monotonic() - t0:.1f} s after the client started"
        )
        (OUT / "d_rc.txt").write_text(f"{rc} {crc}\n")  # (pytest replays its log, on the host: faster)

    def run_c(self) -> None:
        drops = softnet_drops()
        capture = Capture(self.work / "c_all.log")
        dump = self.candump("c_all.log")
        time.sleep(0.5)
        closed_loop = [
            "--compute-lead-us",
            str(CONFIG["lead_us"]),
            "--timeout-ms",
            str(CONFIG["abs_demand_timeout_ms"]),
            "--command-timeout-ms",
            str(CONFIG["command_timeout_ms"]),
        ]
        emu = self.start_emulator("c", capture, *CONFIG["abs_vehicle"], *closed_loop)
        abs_log = self.file(OUT / "c_abs.txt")
        cmd = [
            PYTHON,
            "-m",
            "emulator",
            "abs-reference",
            "--interface",
            "socketcan",
            "--channel",
            "vcan0",
            "--trace",
        ]
        client = subprocess.Popen(cmd, stdout=abs_log, stderr=subprocess.STDOUT)
        self.procs.append(client)
        wait("run C: the ABS answering", capture, lambda c: len(c.named("VALVE_COMMANDS")) >= 10, emu)
        self.send("abs_apply.txt")
        wait("run C: stopped with the ABS", capture, stopped_after(CONFIG["abs_frames"]), emu)
        # A guest's ABS can run seconds behind the bus: stopped now, it would never have seen the stop.
        wait("run C: the ABS saw the stop", capture, abs_saw_the_stop(OUT / "c_abs.txt"), emu)
        self.stop(client, "the reference ABS")
        capture.read()
        wait("run C: the ABS's commands timed out", capture, commands_timed_out(len(capture.frames) - 1), emu)
        from_abs = len(capture.named("VALVE_COMMANDS"))
        note(f"run C: {from_abs} VALVE_COMMANDS frames from the ABS")
        # The EBS interface decoded live, with cansend's VALVE_COMMANDS in it (a guest's ABS can stall
        # for longer than the pipe's frames last, so its commands are not counted on).
        decoder = self.decode_pipe("c_decoded.txt", EBS_INTERFACE)
        time.sleep(0.5)  # candump's socket bound
        self.send("dump_then_silence.txt")
        fallback = fallback_after(from_abs + CONFIG["dump_frames"], CONFIG["reapplied_kpa"])
        wait("run C: the pneumatic fallback", capture, fallback, emu)
        self.stop(emu, "the emulator of run C")
        self.finish(dump, capture, decoder, "run C")
        record_losses("c", drops)
        (OUT / "c_from_abs.txt").write_text(f"{from_abs}\n")
        note(f"run C: {len(capture.frames)} frames captured")

    def close(self) -> None:
        for proc in self.procs:
            if proc.poll() is None:
                proc.kill()
                proc.wait()
        self.files.close()
        for path in self.work.iterdir():
            shutil.copy(path, OUT / path.name)


def vcan0_up() -> None:
    if subprocess.run(["ip", "link", "show", "vcan0"], capture_output=True).returncode != 0:
        subprocess.run(["modprobe", "vcan"], check=True)
        subprocess.run(["ip", "link", "add", "dev", "vcan0", "type", "vcan"], check=True)
    subprocess.run(["ip", "link", "set", "up", "vcan0"], check=True)
    note(f"vcan0 up: {os.uname().release}")


def main() -> int:
    session = Session(Path(tempfile.mkdtemp(prefix="vcan_session_")))
    try:
        vcan0_up()
        session.run_a()
        session.run_b()
        session.run_d()
        session.run_c()
    except (Failed, subprocess.SubprocessError, OSError) as exc:
        note(f"FAILED: {exc}")
        print(f"vcan session failed: {exc}", file=sys.stderr)
        return 1
    finally:
        session.close()
    note("done")
    (OUT / "status").write_text("ok\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
