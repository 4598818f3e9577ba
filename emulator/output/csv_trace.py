"""The CSV of a trace: one row per frame boundary, gauge kPa and mm, written as the rows come.

The columns are computed whole (numpy) and formatted a chunk of rows at a
time in compiled code (:mod:`emulator.output.fixed_point`, the same text as
``%.6f``): writing a trace costs less than integrating it. The file appears
complete or not at all.
"""

from __future__ import annotations

from pathlib import Path
from types import TracebackType
from typing import IO

import numpy as np

from emulator.model.coefficients import K
from emulator.model.observables import valve_displacements_rows
from emulator.model.states import PRESSURES, STROKES
from emulator.output import fixed_point
from emulator.output.files import atomic_write
from emulator.runner.offline import Trace

#: Digits after the point of every column but time.
DECIMALS = fixed_point.DECIMALS
#: Rows end as RFC 4180 (and Python's csv module) say.
LINE_END = "\r\n"


def columns() -> list[str]:
    """``t_s``, every pressure state ``<state>_kpa`` (gauge), ``x1_mm``..``x4_mm``, valve pistons, input."""
    return [
        "t_s",
        *(f"{s.name}_kpa" for s in PRESSURES),
        *(f"{s.name}_mm" for s in STROKES),
        "y1_mm",
        "y2_mm",
        "yh_mm",
        "yr_mm",
    ]


def table(trace: Trace) -> tuple[np.ndarray, np.ndarray]:
    """The times and the other columns of ``trace``'s rows, in the units of :func:`columns`."""
    c = trace.coefficients
    y = trace.y
    valves = valve_displacements_rows(y, trace.yh_m, c) * 1e3  # y1, y2, yr [mm]
    values = np.column_stack([
        (y[:, [int(s) for s in PRESSURES]] - c[K.PA]) / 1e3,
        y[:, [int(s) for s in STROKES]] * 1e3,
        valves[:, 0], valves[:, 1], trace.yh_m * 1e3, valves[:, 2],
    ])  # fmt: skip
    return np.round(trace.t, 9), values


class CsvTrace:
    """``with CsvTrace(path) as csv: csv.write(chunk)`` for each chunk of a trace, in order."""

    def __init__(self, path: str | Path) -> None:
        self.path = Path(path)
        self.rows = 0
        self._ctx = atomic_write(self.path, newline="")
        self._f: IO | None = None

    def __enter__(self) -> CsvTrace:
        self._f = self._ctx.__enter__()
        self._f.write(",".join(columns()) + LINE_END)
        return self

    def write(self, trace: Trace) -> None:
        t, values = table(trace)
        times = [f"{x:g}" for x in t.tolist()]
        self._f.write(fixed_point.text(times, values, ",", LINE_END))
        self.rows += len(times)

    def __exit__(self, kind: type[BaseException] | None, exc: BaseException | None,
                 tb: TracebackType | None) -> None:  # fmt: skip
        self._ctx.__exit__(kind, exc, tb)


def write(trace: Trace, path: str | Path) -> None:
    """Write a whole trace as CSV."""
    with CsvTrace(path) as out:
        out.write(trace)
