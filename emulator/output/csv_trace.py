"""The CSV of a trace: one row per frame boundary, gauge kPa and mm."""

from __future__ import annotations

import csv
from pathlib import Path

from emulator.model.coefficients import K
from emulator.model.observables import valve_displacements_mm
from emulator.model.states import PRESSURES, STROKES
from emulator.output.files import atomic_write
from emulator.runner.offline import Trace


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


def rows(trace: Trace) -> list[list[str]]:
    c = trace.coefficients
    pa = c[K.PA]
    out: list[list[str]] = []
    for n, y in enumerate(trace.y):
        yh = float(trace.yh_m[n])
        d = valve_displacements_mm(y, yh, c)
        t = round(n * trace.frame_s, 9)
        out.append(
            [
                f"{t:g}",
                *(f"{(y[s] - pa) / 1e3:.6f}" for s in PRESSURES),
                *(f"{y[s] * 1e3:.6f}" for s in STROKES),
                f"{d['y1_mm']:.6f}",
                f"{d['y2_mm']:.6f}",
                f"{yh * 1e3:.6f}",
                f"{d['yr_mm']:.6f}",
            ]
        )
    return out


def write(trace: Trace, path: str | Path) -> None:
    """Write the trace as CSV; the file appears complete or not at all."""
    with atomic_write(path, newline="") as f:
        w = csv.writer(f)
        w.writerow(columns())
        w.writerows(rows(trace))
