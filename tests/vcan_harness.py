"""Where the SocketCAN tests run (vcan0 here, or a virtme-ng guest), and what they record.

:func:`locate` decides: natively when vcan0 exists or can be made; else in a
guest booted by virtme-ng with qemu (software emulation, KVM hung on these
machines) on a Debian kernel that has the vcan module; else nowhere, with
one line saying why. :func:`run_session` then runs ``vcan_session.py`` there
and returns the folder of captures for the tests to read.

``EMULATOR_VCAN=native|vm|skip`` forces the choice.
"""

from __future__ import annotations

import glob
import json
import os
import re
import shlex
import shutil
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

import can
from helpers import REPO

from emulator.bus import dbc, j1939
from emulator.bus.tester import TESTER_SOURCE_ADDRESS, CommandSender, DemandSender
from emulator.faults import control
from emulator.faults.catalogue import CATALOGUE

SESSION = REPO / "tests" / "vcan_session.py"
CAN_UTILS = ("candump", "cansend", "canplayer")

#: Demand timeout of the emulator in the session [ms]: cansend starts a process per
#: frame, 0.3 s apart in a software-emulated guest running the emulator, over 1.5 s when the host is
#: busy: a gap longer than the timeout would release the brakes in the middle of a phase.
TIMEOUT_MS = {"native": 100, "vm": 5000}
#: Pause between two cansend frames [s].
PACE_S = 0.02
#: Frames of each phase: full pedal, released, full pedal then silence.
PHASE_FRAMES = 40
#: Frames piped from candump into cantools decode.
DECODE_FRAMES = 400
#: Emulator frames (10 ms of simulated time each) after each phase before the session's next step.
SETTLE_FRAMES = 100
#: The longest one step of the session may wait [s]: a software-emulated guest on a busy host is slow.
STEP_LIMIT_S = {"native": 120, "vm": 900}
#: Released: every chamber below this [kPa gauge] (a rest chamber reads 0).
RELEASED_KPA = 10.0
#: The fault one EMULATOR_CONTROL frame injects at the end of run A (a reservoir sensor, so that the
#: chamber checks are untouched): the Z3 sensor stuck at this value [kPa].
CONTROL_FAULT = {"sensor": "pz3", "value": 123.4}
#: Run C, the loop closed on vcan0: the unloaded truck on a wet road from this speed, the reference ABS
#: as a client of its own, a full pedal from ABS_FRAMES cansend frames (held by the demand timeout).
ABS_VEHICLE = ("--vehicle", "truck-4x2-unloaded", "--road", "wet", "--v0-kmh", "60")
ABS_FRAMES = 20
#: The compute lead of run C [us] (emulator run --compute-lead-us).
LEAD_US = 3000
#: Run C's demand timeout [ms]: the ABS_FRAMES hold the pedal through the stop, in a guest as here.
ABS_DEMAND_TIMEOUT_MS = 5000
#: Then the timeout case: VALVE_COMMANDS frames (every wheel dumped) sent by cansend beside the pedal,
#: and silence: the commands time out first (after this [ms]), the pedal brakes again.
COMMAND_TIMEOUT_MS = {"native": 100, "vm": 2500}
DUMP_FRAMES = 20
#: Braking again on the pedal alone, after the fallback: every chamber above this [kPa gauge].
REAPPLIED_KPA = 300.0
#: Run D, lock-step: the C client of examples/ (built here with cc) drives an ECU on vcan0 for this
#: long [s] of simulated time, from its own source address; the ECU takes another address than
#: the other runs' (it starts during run B's replay and waits for the client's READY).
LOCKSTEP_C_CLIENT = REPO / "examples" / "lockstep_client.c"
LOCKSTEP_DURATION_S = 3.0
LOCKSTEP_ECU = ("--source-address", "0x81", "--j1939-identity", "0x1940")


@dataclass(frozen=True)
class Place:
    """Where the session runs: ``kind`` native, vm or skip; for vm, the kernel image."""

    kind: str
    reason: str
    kernel: str = ""
    made_vcan0: bool = False


def _ip_link(*args: str) -> bool:
    ip = shutil.which("ip")
    if ip is None:
        return False
    return subprocess.run([ip, "link", *args], capture_output=True).returncode == 0


def _vng() -> str | None:
    here = Path(sys.executable).parent / "vng"
    return str(here) if here.exists() else shutil.which("vng")


def vcan_kernels() -> list[str]:
    """Kernel images under /boot whose modules include vcan, newest first."""
    found = []
    for image in sorted(glob.glob("/boot/vmlinuz-*"), reverse=True):
        version = image.removeprefix("/boot/vmlinuz-")
        if glob.glob(f"/lib/modules/{version}/kernel/drivers/net/can/vcan.ko*"):
            found.append(image)
    return found


def locate() -> Place:
    forced = os.environ.get("EMULATOR_VCAN", "")
    if forced == "skip":
        return Place("skip", "EMULATOR_VCAN=skip")
    missing_utils = [u for u in CAN_UTILS if shutil.which(u) is None]
    if missing_utils:
        return Place("skip", f"can-utils missing ({', '.join(missing_utils)}): apt-get install can-utils")
    if forced != "vm":
        if _ip_link("show", "vcan0"):
            return Place("native", "vcan0 exists")
        if _ip_link("add", "dev", "vcan0", "type", "vcan"):
            return Place("native", "vcan0 made here", made_vcan0=True)
        if forced == "native":
            return Place("skip", "EMULATOR_VCAN=native but vcan0 neither exists nor can be made")
    lacking = []
    if _vng() is None:
        lacking.append("virtme-ng (pip install virtme-ng)")
    if shutil.which("qemu-system-x86_64") is None:
        lacking.append("qemu (apt-get install qemu-system-x86)")
    if not Path("/bin/busybox").exists() and shutil.which("busybox") is None:
        lacking.append("busybox (apt-get install busybox-static)")
    kernels = vcan_kernels()
    if not kernels:
        lacking.append("a kernel with the vcan module (apt-get install linux-image-amd64)")
    if lacking:
        return Place("skip", "no vcan0 here and no VM: missing " + "; ".join(lacking))
    return Place("vm", "no vcan0 here (kernel without CAN): in a virtme-ng guest", kernel=kernels[0])


def demand_frames(sender: DemandSender, pedal_pct: float, count: int) -> list[str]:
    """``count`` BRAKE_DEMAND frames in cansend syntax, counters continuing from ``sender``."""
    out = []
    for _ in range(count):
        m = sender.frame(pedal_pct)
        out.append(f"{m.arbitration_id:08X}#{bytes(m.data).hex().upper()}")
    return out


def prepare(out: Path, place: Place) -> None:
    """The session's inputs in ``out``: config.json, the three demand frame lists and the control frame."""
    db = dbc.load()
    sender = DemandSender(db)
    phases = {
        "apply.txt": demand_frames(sender, 100.0, PHASE_FRAMES),
        "release.txt": demand_frames(sender, 0.0, PHASE_FRAMES),
        "apply_then_silence.txt": demand_frames(sender, 100.0, PHASE_FRAMES),
    }
    for name, frames in phases.items():
        (out / name).write_text("\n".join(frames) + "\n")
    (out / "abs_apply.txt").write_text("\n".join(demand_frames(sender, 100.0, ABS_FRAMES)) + "\n")
    commands = CommandSender(db)
    both = []
    for demand in demand_frames(sender, 100.0, DUMP_FRAMES):
        m = commands.valves((5, 5, 5, 5))  # dump (B + E) at every wheel
        both += [demand, f"{m.arbitration_id:08X}#{bytes(m.data).hex().upper()}"]
    (out / "dump_then_silence.txt").write_text("\n".join(both) + "\n")
    valves_id = j1939.with_source(dbc.message(db, "VALVE_COMMANDS").frame_id, TESTER_SOURCE_ADDRESS)
    fault = control.encode(db, control.INJECT, 0, CATALOGUE["sensor_stuck"], CONTROL_FAULT)
    (out / "control.txt").write_text(f"{fault.arbitration_id:08X}#{bytes(fault.data).hex().upper()}\n")
    demand_id = j1939.with_source(dbc.message(db, "BRAKE_DEMAND").frame_id, TESTER_SOURCE_ADDRESS)
    env = {"MPLCONFIGDIR": str(out / "matplotlib")}  # cantools decode imports matplotlib
    if place.kind == "vm":
        # The guest's CPU is not the host's: compile for a generic one, here, where it is fast.
        env |= {"NUMBA_CPU_NAME": "generic", "NUMBA_CACHE_DIR": str(out / "numba")}
    config = {
        "python": sys.executable,
        "dbc": str(dbc.DEFAULT_DBC),
        "env": env,
        "pace_s": PACE_S,
        "timeout_ms": TIMEOUT_MS[place.kind],
        "phase_frames": PHASE_FRAMES,
        "settle_frames": SETTLE_FRAMES,
        "step_limit_s": STEP_LIMIT_S[place.kind],
        "decode_frames": DECODE_FRAMES,
        "released_kpa": RELEASED_KPA,
        "fault_value": CONTROL_FAULT["value"],
        "demand_id": f"{demand_id:08X}",
        "control_id": f"{fault.arbitration_id:08X}",
        "valves_id": f"{valves_id:08X}",
        "abs_vehicle": list(ABS_VEHICLE),
        "abs_frames": ABS_FRAMES,
        "dump_frames": DUMP_FRAMES,
        "lead_us": LEAD_US,
        "command_timeout_ms": COMMAND_TIMEOUT_MS[place.kind],
        "abs_demand_timeout_ms": ABS_DEMAND_TIMEOUT_MS,
        "reapplied_kpa": REAPPLIED_KPA,
    }
    config |= {
        "lockstep_client": str(build_c_client(out)),
        "lockstep_duration_s": LOCKSTEP_DURATION_S,
        "lockstep_ecu": list(LOCKSTEP_ECU),
    }
    (out / "config.json").write_text(json.dumps(config, indent=1) + "\n")


def build_c_client(out: Path) -> Path:
    """examples/lockstep_client.c built with the host's ``cc``, warnings as errors (the guest runs it)."""
    cc = shutil.which("cc")
    if cc is None:
        raise RuntimeError("no C compiler (cc) for examples/lockstep_client.c: apt-get install gcc")
    binary = out / "lockstep_client"
    cmd = [cc, "-O2", "-Wall", "-Wextra", "-Werror", "-o", str(binary), str(LOCKSTEP_C_CLIENT)]
    subprocess.run(cmd, check=True, capture_output=True, text=True, timeout=120)
    return binary


def _precompile(out: Path) -> None:
    env = dict(os.environ, NUMBA_CPU_NAME="generic", NUMBA_CACHE_DIR=str(out / "numba"))
    code = (  # the ECU's integrator, and the reference ABS's step (the abs-reference client's)
        "from emulator.model import parameters\n"
        "from emulator.runner import abs_loop\n"
        "from emulator.solver.integrator import make_integrator\n"
        "integrator = make_integrator(parameters.load(), frame_s=0.01)\n"
        "integrator.warm_up()\n"
        "abs_loop.warm_up(integrator)\n"
    )
    subprocess.run([sys.executable, "-c", code], env=env, check=True, timeout=600)


def run_session(out: Path, place: Place) -> subprocess.CompletedProcess:
    """Run the session where ``place`` says; its files land in ``out``."""
    prepare(out, place)
    if place.kind == "native":
        cmd = [sys.executable, str(SESSION), str(out)]
        timeout = 600
    else:
        _precompile(out)
        guest = shlex.join([sys.executable, str(SESSION), str(out)])
        cmd = [
            _vng(),
            "--run",
            place.kernel,
            "--disable-kvm",
            "--cpus",
            "2",
            "--memory",
            "2G",
            "--rwdir",
            str(out),
            "--exec",
            guest,
        ]
        timeout = 1800
    env = dict(os.environ, PATH=f"{Path(sys.executable).parent}{os.pathsep}{os.environ.get('PATH', '')}")
    try:
        return subprocess.run(cmd, capture_output=True, text=True, timeout=timeout, env=env, cwd=REPO)
    finally:
        if place.made_vcan0:
            _ip_link("delete", "vcan0")


def reported_losses(out: Path, run: str) -> tuple[int, int]:
    """What the session of ``out`` knows was lost in ``run`` (a, b, c): the frames the emulator could not
    send (its summary's send errors) and the frames the kernel dropped (OUT/losses.json)."""
    summary = re.findall(r"(\d+) send errors", (out / f"{run}_emulator.txt").read_text())
    assert summary, f"run {run}: the emulator printed no summary"
    kernel = json.loads((out / "losses.json").read_text())[run]["kernel_drops"]
    return int(summary[-1]), kernel


def read_capture(path: Path) -> list[can.Message]:
    """The frames of a ``candump -L`` file, read with python-can's reader of that format."""
    return list(can.CanutilsLogReader(path))
