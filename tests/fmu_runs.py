"""FMPy runs of the plant's FMU, one to a process (``python tests/fmu_runs.py RUN FMU [JSON]``, which
prints its result as JSON): pythonfmu 0.7 crashes a process that instantiates one of its FMUs again
after an instance was freed (docs/fmu.md), so tests/test_fmu.py starts each run afresh, as a tool
that runs one simulation a process does."""

from __future__ import annotations

import gc
import json
import os
import sys
from ctypes import byref

from fmpy import extract, read_model_description, simulate_fmu
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import (
    FMU2Slave,
    calloc,
    fmi2CallbackAllocateMemoryTYPE,
    fmi2CallbackFreeMemoryTYPE,
    fmi2CallbackFunctions,
    fmi2CallbackLoggerTYPE,
    free,
)
from fmpy.fmi3 import FMU3Slave
from fmpy.logging import addLoggerProxy

from emulator.testers.abs import ReferenceAbs, as_carried, speed_format

FRAME_S = 0.01
WHEELS = ("FL", "FR", "RL", "RR")


def _instance(fmu: str, name: str, logged: list | None = None) -> tuple[FMU2Slave, dict[str, int]]:
    """An instance of ``fmu`` in initialization mode; with ``logged``, its log messages go there as
    (status, text)."""
    md = read_model_description(fmu)
    refs = {v.name: v.valueReference for v in md.modelVariables}
    slave = FMU2Slave(
        guid=md.guid,
        unzipDirectory=extract(fmu),
        modelIdentifier=md.coSimulation.modelIdentifier,
        instanceName=name,
    )
    messages = [] if logged is None else logged

    def log(_env, _instance, status, _category, message) -> None:
        messages.append((status, message.decode()))

    callbacks = fmi2CallbackFunctions()  # (FMPy's defaults without a logger fail to instantiate it)
    callbacks.logger = fmi2CallbackLoggerTYPE(log)
    callbacks.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
    callbacks.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
    addLoggerProxy(byref(callbacks))
    slave.callbacks_kept = (callbacks, log)  # alive as long as the instance
    slave.instantiate(callbacks=callbacks, loggingOn=True)
    slave.setupExperiment(startTime=0.0)
    slave.enterInitializationMode()
    # The host's garbage collected here, in the host: pythonfmu runs the FMU's Python in this same
    # interpreter, and a collection that starts inside one of its calls (exitInitializationMode
    # loading the compiled model) and finalizes the host's ctypes objects crashes it (docs/fmu.md).
    gc.collect()
    return slave, refs


class _Fmi3:
    """An FMI 3.0 instance with the FMI 2.0 calls this module makes (FMPy names them by type)."""

    def __init__(self, fmu: str, name: str, logged: list | None) -> None:
        md = read_model_description(fmu)
        self.refs = {v.name: v.valueReference for v in md.modelVariables}
        self.slave = FMU3Slave(
            guid=md.guid,
            unzipDirectory=extract(fmu),
            modelIdentifier=md.coSimulation.modelIdentifier,
            instanceName=name,
        )
        messages = [] if logged is None else logged

        def log(_env, status, _category, message) -> None:
            messages.append((int(status), message.decode()))

        self.slave.instantiate(loggingOn=True, logMessage=log)
        self.slave.enterInitializationMode(startTime=0.0)
        self.getReal, self.getInteger = self.slave.getFloat64, self.slave.getInt32
        self.setReal, self.setInteger, self.setString = (
            self.slave.setFloat64,
            self.slave.setInt32,
            self.slave.setString,
        )
        self.exitInitializationMode, self.terminate = self.slave.exitInitializationMode, self.slave.terminate

    def doStep(self, t: float, h: float) -> None:
        self.slave.doStep(t, h)


def _open(fmu: str, name: str, logged: list | None = None):
    """An instance of ``fmu`` in initialization mode, FMI 2.0 or 3.0 alike, and its references."""
    if read_model_description(fmu).fmiVersion.startswith("3"):
        slave = _Fmi3(fmu, name, logged)
        return slave, slave.refs
    return _instance(fmu, name, logged)


def r13(fmu: str, frames: int) -> dict:
    """``fmpy.simulate_fmu`` with full pedal from t = 0 (the parameters' start values: the FMU's)."""
    res = simulate_fmu(
        fmu,
        stop_time=frames * FRAME_S,
        step_size=FRAME_S,
        output_interval=FRAME_S,
        start_values={"PedalPosition": 100.0},
    )
    return {name: res[name].tolist() for name in res.dtype.names}


def abs_loop(fmu: str, vehicle: str, road: str, v0_kmh: float, frames: int) -> dict:
    """The reference ABS as a Python function closing the loop around the FMU: each step it reads the
    wheel speeds (as WHEEL_SPEEDS carries them), sets the four commands, steps 10 ms; to the stop."""
    slave, refs = _open(fmu, "abs")
    slave.setString([refs["vehicle"], refs["road"]], [vehicle, road])
    slave.setReal([refs["v0_kmh"], refs["PedalPosition"]], [v0_kmh, 100.0])
    slave.exitInitializationMode()
    abs_, fmt = ReferenceAbs(FRAME_S), speed_format()
    speeds = [refs[f"WheelSpeed{w}"] for w in WHEELS]
    valves = [refs[f"Valves{w}"] for w in WHEELS]
    commands, distance, t = [], [], 0.0
    for _ in range(frames):
        bits = abs_.step(tuple(as_carried(v, fmt) for v in slave.getReal(speeds)))
        commands.append(list(bits))
        slave.setInteger(valves, list(bits))
        slave.doStep(t, FRAME_S)
        t += FRAME_S
        distance.append(slave.getReal([refs["Distance"]])[0])
        if slave.getInteger([refs["Stopped"]])[0]:
            break
    slave.terminate()
    return {"commands": commands, "distance": distance}


def refused(fmu: str, setting: dict, step: float) -> dict:
    """One step of ``step`` [s] with the inputs of ``setting``: the error FMPy raised, and the log."""
    logged: list = []
    slave, refs = _open(fmu, "refused", logged)
    slave.exitInitializationMode()
    for name, value in setting.items():
        (slave.setInteger if isinstance(value, int) else slave.setReal)([refs[name]], [value])
    try:
        slave.doStep(0.0, step)
        error = None
    except FMICallException as exc:
        error = str(exc)
    return {"error": error, "logged": logged}


if __name__ == "__main__":
    run, fmu, *rest = sys.argv[1:]
    kwargs = json.loads(rest[0]) if rest else {}
    print(json.dumps({"r13": r13, "abs_loop": abs_loop, "refused": refused}[run](fmu, **kwargs)), flush=True)
    # Out without the interpreter's teardown: pythonfmu's instance, freed by it, can crash the
    # process after the run is complete (docs/fmu.md); the run's answer is out.
    os._exit(0)
