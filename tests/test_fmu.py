"""The plant as an FMU (`emulator fmu`, docs/fmu.md), checked with FMPy: its validation, the R13 stop
as `simulate` gives it, and the ABS loop closed around it in FMPy as `simulate --abs reference`.
Each FMPy run is a process of its own (tests/fmu_runs.py says why)."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest
from fmpy import dump, read_model_description
from fmpy.validation import validate_fmu
from helpers import REPO

from emulator.cli.main import main
from emulator.inputs.profile import plunger_m
from emulator.model import parameters
from emulator.model.states import S
from emulator.runner.offline import AT_REST, simulate
from emulator.testers.abs import ReferenceAbs
from emulator.vehicle.parameters import load_vehicle, road
from emulator.vehicle.setup import VehicleSetup

FRAME_S = 0.01
#: Agreement asked of the FMU with the offline runner (the same integrator; the pedal's plunger
#: travel is computed in another order of operations, an ulp apart).
REL = 1e-9
WHEELS = ("FL", "FR", "RL", "RR")


@pytest.fixture(scope="module", params=["2", "3"], ids=["fmi2", "fmi3"])
def fmu(request, tmp_path_factory) -> str:
    """The FMU of each FMI version (pythonfmu, pythonfmu3), the loaded truck at 80 km/h."""
    path = tmp_path_factory.mktemp(f"fmi{request.param}") / "brake.fmu"
    argv = [
        "fmu",
        "--fmi",
        request.param,
        "--out",
        str(path),
        "--vehicle",
        "truck-4x2-loaded",
        "--v0-kmh",
        "80",
    ]
    assert main(argv) == 0
    return str(path)


def _fmpy(run: str, fmu: str, **kwargs) -> dict:
    """``run`` of tests/fmu_runs.py on ``fmu``, in a process of its own."""
    cmd = [sys.executable, str(REPO / "tests" / "fmu_runs.py"), run, fmu, json.dumps(kwargs)]
    proc = subprocess.run(cmd, capture_output=True, text=True, cwd=REPO, timeout=600)
    assert proc.returncode == 0, proc.stderr[-3000:]
    return json.loads(proc.stdout.splitlines()[-1])


def test_the_fmu_passes_fmpys_validation_and_lists_its_variables(fmu, capsys):
    assert validate_fmu(fmu) == []
    dump(fmu)
    text = capsys.readouterr().out
    version = read_model_description(fmu).fmiVersion
    assert f"FMI Version        {version}" in text and "Co-Simulation" in text
    md = read_model_description(fmu)
    by = {v.name: v for v in md.modelVariables}
    assert {by[n].causality for n in ("PedalPosition", "ValvesFL", "SetpointRR")} == {"input"}
    outputs = [n for n, v in by.items() if v.causality == "output"]
    for name in ("PressureFL", "PressureZ3", "PressureTee", "WheelSpeedRR", "LongitudinalAccel", "Distance"):
        assert name in outputs
    assert by["v0_kmh"].causality == "parameter" and float(by["v0_kmh"].start) == 80.0
    assert by["vehicle"].start == "truck-4x2-loaded"


def _offline_stop(vehicle: str, surface: str, v0_kmh: float, frames: int, **kw):
    params = parameters.load()
    setup = VehicleSetup(load_vehicle(vehicle), road(surface), v0_kmh=v0_kmh)
    yh = np.full(frames + 1, plunger_m(100.0, params.si("input.yh_full")))
    return simulate(params, yh, coeffs=setup.coefficients(params), v0_mps=setup.v0_mps, **kw)


def _offline_stop(vehicle: str, surface: str, v0_kmh: float, frames: int, **kw):
    params = parameters.load()
    setup = VehicleSetup(load_vehicle(vehicle), road(surface), v0_kmh=v0_kmh)
    yh = np.full(frames + 1, plunger_m(100.0, params.si("input.yh_full")))
    return simulate(params, yh, coeffs=setup.coefficients(params), v0_mps=setup.v0_mps, **kw)


def test_the_r13_stop_in_fmpy_is_simulates(fmu):
    """`fmpy.simulate_fmu` of the R13 type-0 stop (the loaded truck, dry, full pedal at 80 km/h): every
    frame's chamber pressures and distance as the offline runner's, within 1e-9."""
    frames = 600
    res = {k: np.array(v) for k, v in _fmpy("r13", fmu, frames=frames).items()}
    trace = _offline_stop("truck-4x2-loaded", "dry", 80.0, frames)
    assert len(res["time"]) == frames + 1
    pa = parameters.load().si("air.p_a")
    for w, state in zip(WHEELS, (S.pk1, S.pk2, S.pk3, S.pk4), strict=True):
        want = (trace.y[:, state] - pa) / 1e3
        np.testing.assert_allclose(res[f"Pressure{w}"], want, rtol=REL, atol=1e-9)
    np.testing.assert_allclose(res["Distance"], trace.y[:, S.dist], rtol=REL, atol=1e-12)
    assert res["Stopped"][-1] == 1 and 40.0 < res["Distance"][-1] < 61.2  # stopped, within R13's limit


def test_the_abs_loop_closed_in_fmpy_is_simulate_abs_reference(fmu):
    """The reference ABS as a Python function around the FMU in FMPy (reading the wheel speeds as the
    bus carries them): the same stop as `simulate --abs reference`, every command the same."""
    got = _fmpy("abs_loop", fmu, vehicle="truck-4x2-unloaded", road="wet", v0_kmh=80.0, frames=1500)
    closed = {"reference_abs": ReferenceAbs(FRAME_S), "until": AT_REST}
    trace = _offline_stop("truck-4x2-unloaded", "wet", 80.0, 1500, **closed)
    rows = trace.valve_inputs[: len(got["commands"]), :4].astype(int)
    assert rows.tolist() == got["commands"]
    assert any(5 in c for c in got["commands"])  # the ABS dumped: a loop, not a pass-through
    assert len(got["distance"]) == len(trace.y) - 1
    assert got["distance"][-1] == pytest.approx(trace.y[-1, S.dist], rel=REL)


@pytest.mark.parametrize(
    ("setting", "step", "reason"),
    [
        ({}, 0.015, "communication step 0.015 s at t = 0 s: not a whole number of 10 ms frames"),
        ({}, 0.0, "communication step 0 s at t = 0 s: not a whole number of 10 ms frames"),
        ({"ValvesFL": 6}, 0.01, "ValvesFL 6: inlet and exhaust at once"),
        ({"PedalPosition": 120.0}, 0.01, "PedalPosition 120 %: expected 0 to 100 %"),
        ({"SetpointRR": 1200.0}, 0.01, "SetpointRR 1200 kPa: expected 0 to 1000"),
    ],
)
def test_a_step_or_an_input_the_plant_refuses_is_logged_as_an_error(fmu, setting, step, reason):
    """The step is refused, its reason logged with status Error (3): FMI 3.0's step returns fmi3Error,
    FMI 2.0's fmi2Discard (pythonfmu 0.7 has no way to return fmi2Error: docs/fmu.md)."""
    got = _fmpy("refused", fmu, setting=setting, step=step)
    v3 = read_model_description(fmu).fmiVersion.startswith("3")
    expected = "fmi3DoStep failed with status 3" if v3 else "fmi2DoStep failed with status 2"
    assert got["error"] is not None and expected in got["error"]
    assert any(status == 3 and reason in text for status, text in got["logged"]), got["logged"]


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["fmu", "--out", "brake.zip"], "an FMU's file name ends in .fmu"),
        (["fmu", "--out", "x.fmu", "--road", "lava"], "lava"),
        (["fmu", "--out", "x.fmu", "--params", "no-such.toml"], "no-such.toml"),
    ],
)
def test_bad_options_are_refused_by_name(argv, message, capsys, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert main(argv) == 2
    assert message in capsys.readouterr().err
    assert not (tmp_path / "x.fmu").exists()
