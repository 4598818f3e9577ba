"""The modulators' inputs offline: a CSV of per-wheel command bits, and pressure-setpoint profiles.

``--valves FILE``: a CSV with the header ``t_s,fl,fr,rl,rr``; each row's command bits (1 B, 2 I,
4 E, never I and E at once, as on the bus: :mod:`emulator.model.commands`) hold from its time
until the next row's (before the first row: 0, de-energised). ``--pressure-demand
WHEELS=T:KPA,...``: a setpoint profile [kPa gauge],
linear between breakpoints, for the wheels named (fl, fr, rl, rr, front, rear or all, joined
with +); before its first breakpoint the wheel follows its bits. A wheel's nonzero command bits
win over its setpoint, as on the bus.
"""

from __future__ import annotations

import csv
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from emulator.inputs import profile
from emulator.inputs.profile import Profile
from emulator.model import commands
from emulator.model.states import WHEEL_NAMES
from emulator.solver.integrator import N_INPUTS

GROUPS = {
    "front": (0, 1),
    "rear": (2, 3),
    "all": (0, 1, 2, 3),
    **{w: (j,) for j, w in enumerate(WHEEL_NAMES)},
}
HEADER = ["t_s", *WHEEL_NAMES]
#: The highest setpoint [kPa gauge] (the bus's PRESSURE_DEMAND range).
MAX_SETPOINT_KPA = 1000.0


class TimelineError(ValueError):
    """A valve file or setpoint spec that cannot be used; the message names where."""


@dataclass(frozen=True)
class ValveTimeline:
    """Command bits per wheel from times on (zero-order hold), and setpoint profiles per wheel."""

    times: np.ndarray  # (k,) [s], increasing
    bits: np.ndarray  # (k, 4) int
    setpoints: tuple[Profile | None, Profile | None, Profile | None, Profile | None]

    def rows(self, start: int, stop: int, frame_s: float) -> np.ndarray:
        """The inputs of frames start..stop-1 (rows of :func:`emulator.solver.integrator.valve_input_row`)."""
        out = np.zeros((stop - start, N_INPUTS))
        t = np.arange(start, stop) * frame_s
        if len(self.times):
            k = np.searchsorted(self.times, t + 1e-9 * frame_s, side="right") - 1
            have = k >= 0
            out[have, :4] = self.bits[k[have]]
        for j, prof in enumerate(self.setpoints):
            if prof is None:
                continue
            on = (t >= prof.times[0] - 1e-9 * frame_s) & (out[:, j] == 0)
            out[on, 4 + j] = 1.0
            out[on, 8 + j] = [prof.at(x) * 1e3 for x in t[on]]
        return out


def read_valves(path: str | Path) -> tuple[np.ndarray, np.ndarray]:
    """The times and command bits of a ``--valves`` CSV; errors name the file and line."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as exc:
        raise TimelineError(f"--valves {path}: cannot read ({exc.strerror})") from None
    rows = list(csv.reader(text.splitlines()))
    if not rows or [h.strip() for h in rows[0]] != HEADER:
        raise TimelineError(f"{path}:1: expected the header {','.join(HEADER)}")
    times, bits = [], []
    for line, row in enumerate(rows[1:], start=2):
        if not row or all(not x.strip() for x in row):
            continue
        if len(row) != len(HEADER):
            raise TimelineError(f"{path}:{line}: expected {len(HEADER)} values, got {len(row)}")
        try:
            t = float(row[0])
        except ValueError:
            raise TimelineError(f"{path}:{line}: t_s {row[0]!r}: expected a number of seconds") from None
        if not math.isfinite(t) or t < 0 or (times and t <= times[-1]):
            raise TimelineError(f"{path}:{line}: t_s {row[0]}: expected increasing times from 0")
        wheel_bits = []
        for name, x in zip(WHEEL_NAMES, row[1:], strict=True):
            value = int(x) if x.strip() in {str(v) for v in commands.BITS} else -1
            why = commands.refusal(value)
            if why is not None:
                raise TimelineError(f"{path}:{line}: {name} {x!r}: {why}")
            wheel_bits.append(value)
        times.append(t)
        bits.append(wheel_bits)
    if not times:
        raise TimelineError(f"{path}: no rows after the header")
    return np.array(times), np.array(bits, dtype=np.int64)


def parse_setpoints(specs: list[str]) -> tuple[Profile | None, ...]:
    """The per-wheel setpoint profiles of ``--pressure-demand WHEELS=T:KPA,...`` options."""
    out: list[Profile | None] = [None, None, None, None]
    for spec in specs:
        wheels, sep, breakpoints = spec.partition("=")
        if not sep:
            raise TimelineError(
                f"--pressure-demand {spec!r}: expected WHEELS=T:KPA,... (WHEELS: "
                f"{', '.join(GROUPS)}, joined with +)"
            )
        option = f"--pressure-demand {wheels}"
        prof = profile.parse(breakpoints, option=option, low=0.0, high=MAX_SETPOINT_KPA, unit="kPa")
        for name in wheels.split("+"):
            if name.strip() not in GROUPS:
                raise TimelineError(
                    f"--pressure-demand {spec!r}: unknown wheel {name!r}; expected {', '.join(GROUPS)}"
                )
            for j in GROUPS[name.strip()]:
                if out[j] is not None:
                    raise TimelineError(f"--pressure-demand: wheel {WHEEL_NAMES[j]} given twice")
                out[j] = prof
    return tuple(out)


def timeline(valves_file: str | None, setpoint_specs: list[str]) -> ValveTimeline:
    times, bits = read_valves(valves_file) if valves_file else (np.zeros(0), np.zeros((0, 4), dtype=np.int64))
    return ValveTimeline(times, bits, parse_setpoints(setpoint_specs))  # type: ignore[arg-type]
