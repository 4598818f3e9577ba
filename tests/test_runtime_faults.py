"""A fault injected at run time (EMULATOR_CONTROL) must not compile anything on the 10 ms path: a
numba compile there costs from a tenth of a second (loading from the cache) to tens of seconds, and
the live loop would overrun by as much. In a fresh interpreter, after the warm-up `emulator run`
does and a few ticks, every kind EMULATOR_CONTROL carries is injected on several targets and
cleared, and the compiled functions of the package must have gained no specialization."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

CHILD = r"""
import json, sys
from numba.core.registry import CPUDispatcher
from emulator.bus import dbc
from emulator.bus.tester import CommandSender, DemandSender
from emulator.faults.catalogue import CATALOGUE
from emulator.model import parameters
from emulator.faults import control
from emulator.faults.control import ControlConfig
from emulator.pipeline.tick import build, frames_now, tick
from emulator.vehicle.setup import VehicleSetup


def overloads():
    out = {}
    for name, module in list(sys.modules.items()):
        if name.startswith("emulator."):
            for attr, obj in vars(module).items():
                if isinstance(obj, CPUDispatcher):
                    out[f"{obj.py_func.__module__}.{obj.py_func.__qualname__}"] = len(obj.overloads)
    return out


def targets(kind):
    if kind.target is None:
        return [None]
    choices = kind.param(kind.target).choices
    return sorted({choices[0], choices[len(choices) // 2], choices[-1]}, key=choices.index)


def value(kind):
    p = kind.param(kind.value)
    low = 0.0 if p.low is None else p.low
    high = low + 1.0 if p.high is None else p.high
    mid = low + (high - low) / 2
    return round(mid) if p.kind == "int" else mid


db = dbc.load()
ecu = build(parameters.load(), db, control=ControlConfig(enabled=True), vehicle=VehicleSetup(v0_kmh=60.0))
ecu.integrator.warm_up()  # as `emulator run` does before it goes on the bus
frames_now(ecu)
demand, commands = DemandSender(db), CommandSender(db)


def ticks(n, first=()):
    for k in range(n):
        tick(ecu, [demand.frame(50.0), commands.valves((0, 1, 0, 5)), *(first if k == 0 else ())])


ticks(30)
before = overloads()
counter, injected = 0, []
for kind in CATALOGUE.values():
    for target in targets(kind):
        params = {} if target is None else {kind.target: target}
        if kind.value is not None:
            params[kind.value] = value(kind)
        counter = (counter + 1) % 16
        msg = control.encode(db, control.INJECT, 0, kind, params, counter=counter)
        ticks(30, [msg])
        injected.append(f"{kind.name} {target}" if ecu.active_faults else f"{kind.name} {target}: refused")
        counter = (counter + 1) % 16
        ticks(2, [control.encode(db, control.CLEAR_ALL, counter=counter)])
after = overloads()
print(json.dumps({"before": before, "after": after, "injected": injected}))
"""


def test_no_fault_injected_at_run_time_compiles_on_the_10_ms_path():
    proc = subprocess.run(
        [sys.executable, "-c", CHILD],
        capture_output=True,
        text=True,
        cwd=Path(__file__).resolve().parents[1],
        timeout=600,
    )
    assert proc.returncode == 0, proc.stderr
    out = json.loads(proc.stdout.splitlines()[-1])
    refused = [line for line in out["injected"] if line.endswith("refused")]
    assert not refused, refused  # every kind took effect, so its path ran
    assert len(out["injected"]) > 40
    seen = {f for f, n in out["before"].items() if n}
    assert {"emulator.solver.rodas.advance", "emulator.bus.sensors.wheel_speeds_kmh"} <= seen, seen
    grown = {f: (out["before"].get(f, 0), n) for f, n in out["after"].items() if n != out["before"].get(f, 0)}
    assert not grown, grown  # (function: overloads before, after)
