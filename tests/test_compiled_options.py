"""The integrator's compiled functions are compiled as the frame loop's budget needs them.

numba's default ("python") error model checks every floating-point division for a zero divisor
and raises ZeroDivisionError from compiled code. In the model's right-hand side, its Jacobian and
the solver, those checks cost about a tenth of a wet ABS stop's time (docs/benchmarks.md, session 16),
and they never fire: the parameters are validated positive, and a non-finite step is refused by
the step control (rodas.advance) like any other failed step. One function compiled with the default
would bring the cost back unnoticed, so every one is checked here.
"""

from __future__ import annotations

import importlib
import pkgutil

from numba.core.registry import CPUDispatcher

import emulator.model
import emulator.solver

#: Compiled code outside the model and solver packages that runs inside the frame loop.
FRAME_LOOP_MODULES = ("emulator.runner.abs_loop", "emulator.testers.abs", "emulator.bus.sensors")


def _dispatchers() -> dict[str, CPUDispatcher]:
    names = [f"{pkg.__name__}.{m.name}" for pkg in (emulator.model, emulator.solver) for m in
             pkgutil.iter_modules(pkg.__path__)]  # fmt: skip
    found = {}
    for name in [*names, *FRAME_LOOP_MODULES]:
        module = importlib.import_module(name)
        for attr, value in vars(module).items():
            if isinstance(value, CPUDispatcher) and value.py_func.__module__ == name:
                found[f"{name}.{attr}"] = value
    return found


def test_every_compiled_function_of_the_frame_loop_uses_numpys_error_model() -> None:
    found = _dispatchers()
    # the frame's own functions are among them (the walk found the modules)
    frame = ("emulator.model.rhs.rhs", "emulator.model.derivatives.jacobian", "emulator.solver.rodas.advance",
             "emulator.solver.lu_unrolled.solve", "emulator.runner.abs_loop._frames")  # fmt: skip
    assert [name for name in frame if name not in found] == []
    python_model = sorted(n for n, d in found.items() if d.targetoptions.get("error_model") != "numpy")
    assert python_model == []
