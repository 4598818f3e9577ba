"""Shared fixtures: the default parameter set and cached model runs."""

from __future__ import annotations

import functools

import can
import cantools
import numpy as np
import pytest

from emulator.bus import dbc
from emulator.inputs import profile
from emulator.model import parameters
from emulator.model.parameters import ParameterSet
from emulator.output.trace import Trace
from emulator.runner.offline import default_frame_s, simulate


@pytest.fixture(scope="session")
def params() -> ParameterSet:
    return parameters.load()


@pytest.fixture(scope="session")
def db() -> cantools.database.Database:
    """The bundled DBC, loaded once."""
    return dbc.load()


@pytest.fixture(scope="session", autouse=True)
def compiled_model() -> None:
    """The integrator compiled, into the cache the tests' own ``emulator`` processes inherit, before
    the first test: on a fresh clone that takes a minute or two, which must not count against a
    subprocess's timeout (it once did: CI went red on a 0.5 s run that was compiling)."""
    from emulator.runner import abs_loop
    from emulator.solver.integrator import make_integrator

    integrator = make_integrator(parameters.load(), frame_s=default_frame_s())
    integrator.warm_up()
    abs_loop.warm_up(integrator)


def pedal_rows(params: ParameterSet, breakpoints: str, duration_s: float) -> np.ndarray:
    """Plunger travel [m] per frame row for a pedal profile 't:percent,...'."""
    prof = profile.parse(breakpoints, option="test", low=0.0, high=100.0, unit="%")
    frame_s = default_frame_s()
    n = round(duration_s / frame_s)
    return prof.scaled(profile.plunger_m(1.0, params.si("input.yh_full"))).per_frame(n + 1, frame_s)


@functools.cache
def run_pedal(breakpoints: str, duration_s: float, overrides: tuple = (), drained: tuple = ()) -> Trace:
    """A cached run of the default set (with ``overrides``) over a pedal profile."""
    p = parameters.load().with_overrides(dict(overrides), force=True) if overrides else parameters.load()
    return simulate(p, pedal_rows(p, breakpoints, duration_s), drained=drained)


def pytest_report_header(config) -> str:
    import vcan_harness

    place = vcan_harness.locate()
    where = {"native": "natively", "vm": f"in a virtme-ng guest on {place.kernel}", "skip": "skipped"}
    return f"vcan tests: {where[place.kind]} ({place.reason})"


@pytest.fixture
def buses():
    """Opens python-can buses for a test (``buses(interface=..., channel=...)``) and shuts every one
    down after it, whatever the test did."""
    opened: list[can.BusABC] = []

    def open_bus(**kwargs) -> can.BusABC:
        bus = can.Bus(**kwargs)
        opened.append(bus)
        return bus

    yield open_bus
    for bus in opened:
        bus.shutdown()


@pytest.fixture(autouse=True)
def no_bus_leaks(monkeypatch):
    """Fails a test that leaves a python-can bus of this process open (as python-can's own tests do)."""
    created: list[can.BusABC] = []
    init = can.BusABC.__init__

    def recording_init(self, *args, **kwargs):
        created.append(self)
        init(self, *args, **kwargs)

    monkeypatch.setattr(can.BusABC, "__init__", recording_init)
    yield
    leaked = [b for b in created if not getattr(b, "_is_shutdown", True)]
    for bus in leaked:
        bus.shutdown()
    assert not leaked, f"the test left {len(leaked)} bus(es) open: {[type(b).__name__ for b in leaked]}"


def pytest_collection_modifyitems(config, items) -> None:
    """With ``--dist loadgroup`` (make test): the tests of a module that share a module-scoped fixture
    of that module (all the bundled scenarios run once, a campaign's results) on one worker, so that
    the fixture is made once, not once per worker."""
    for item in items:
        defs = getattr(getattr(item, "_fixtureinfo", None), "name2fixturedefs", {})
        module = item.nodeid.split("::")[0]
        if any(d.scope == "module" and d.baseid == module for ds in defs.values() for d in ds):
            item.add_marker(pytest.mark.xdist_group(f"module-fixture:{item.module.__name__}"))
