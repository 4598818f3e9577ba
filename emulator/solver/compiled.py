"""How the frame loop's functions are compiled: one decorator, so that every one gets the same options.

The options are numba's: cached on disk (``emulator/__init__.py`` keys the cache folder on the
sources of the model and the solver, this file among them, so a change here recompiles), and
numpy's error model. numba's default model checks every float division for a zero divisor, to
raise ZeroDivisionError from compiled code; in the frame loop those checks never fire (the
parameters are validated positive; a non-finite step is refused by the step control like any
failed one) and cost about a tenth of a wet ABS stop (docs/solver.md).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from numba import njit

#: numba's options for every compiled function of the frame loop.
OPTIONS: dict[str, Any] = {"cache": True, "error_model": "numpy"}


def kernel(fn: Callable[..., Any] | None = None, **extra: Any) -> Any:
    """``@kernel``, or ``@kernel(inline="always")`` with further numba options: njit with OPTIONS."""
    decorate = njit(**(OPTIONS | extra))
    return decorate if fn is None else decorate(fn)
