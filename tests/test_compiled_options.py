"""Every function the package compiles is compiled as the frame loop's budget needs it, and is keyed.

numba's default ("python") error model checks every floating-point division for a zero divisor
and raises ZeroDivisionError from compiled code. In the model's right-hand side, its Jacobian and
the solver, those checks cost about a tenth of a wet ABS stop's time (docs/benchmarks.md, session 16),
and they never fire: the parameters are validated positive, and a non-finite step is refused by
the step control (rodas.advance) like any other failed step. One function compiled with the default
would bring the cost back unnoticed, so every one is checked here.

numba's cache checks a function against its own file only, so the cache folder is keyed on every
compiled module's source (emulator.kernel.compiled_sources): a compiled function whose file is not
in the key could run stale code after an edit of that file.
"""

from __future__ import annotations

import importlib
import inspect
import pkgutil
from pathlib import Path

from numba.core.registry import CPUDispatcher

import emulator
from emulator import kernel


def _dispatchers() -> dict[str, CPUDispatcher]:
    """Every compiled function defined in a module of the package, found by importing each module."""
    found = {}
    for info in pkgutil.walk_packages(emulator.__path__, prefix="emulator."):
        if info.name == "emulator.__main__":
            continue
        module = importlib.import_module(info.name)
        for attr, value in vars(module).items():
            if isinstance(value, CPUDispatcher) and value.py_func.__module__ == info.name:
                found[f"{info.name}.{attr}"] = value
    return found


def test_the_walk_finds_the_frame_loops_functions() -> None:
    found = _dispatchers()
    frame = (
        "emulator.model.rhs.rhs",
        "emulator.model.derivatives.jacobian",
        "emulator.solver.rodas.advance",
        "emulator.solver.lu_unrolled.solve",
        "emulator.runner.abs_loop._frames",
        "emulator.bus.sensors.wheel_speeds_kmh",
        "emulator.testers.abs.abs_step",
        "emulator.output.fixed_point.rows",
    )
    assert [name for name in frame if name not in found] == []


def test_every_compiled_function_uses_numpys_error_model() -> None:
    found = _dispatchers()
    python_model = sorted(n for n, d in found.items() if d.targetoptions.get("error_model") != "numpy")
    assert python_model == []


def test_every_compiled_functions_file_is_in_the_cache_key() -> None:
    found = _dispatchers()
    keyed = set(kernel.compiled_sources())
    files = {Path(inspect.getfile(d.py_func)).resolve() for d in found.values()}
    assert sorted(str(f) for f in files - keyed) == []
    # the decorator recorded each of them, and only through itself: no bare numba.njit in the package
    assert {d.py_func.__module__ for d in found.values()} <= kernel.COMPILED_MODULES


def test_the_key_covers_what_the_compiled_modules_import() -> None:
    keyed = {p.relative_to(kernel.PACKAGE).as_posix() for p in kernel.compiled_sources()}
    # abs_loop's _frames calls the sensors and the reference ABS; the sensors read the coefficients
    assert {
        "runner/abs_loop.py",
        "bus/sensors.py",
        "testers/abs.py",
        "model/coefficients.py",
        "bus/__init__.py",
        "__init__.py",
        "kernel.py",
    } <= keyed
    # the command line compiles nothing and nothing compiled imports it: editing it keeps the cache
    assert not any(name.startswith("cli/") for name in keyed)
