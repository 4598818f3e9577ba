"""What a run that drives shows: its gear changes, its 0-50 km/h time and how far it rolled back,
folded over a trace's chunks (memory does not grow with the run)."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from emulator.model.states import S
from emulator.model.units import KMH_PER_MPS
from emulator.model.wheels import ROLLING_BACK_MPS

#: The speed a drive-off is timed to [km/h] (the 0-50 km/h time).
TIMED_TO_KMH = 50.0
#: Standing, for the start of the timed drive-off [m/s].
STANDING_MPS = 0.01


@dataclass(frozen=True)
class GearChange:
    t_s: float
    from_gear: int
    to_gear: int
    v_kmh: float

    def __str__(self) -> str:
        return f"gear {self.from_gear} -> {self.to_gear} at {self.t_s:.2f} s, {self.v_kmh:.1f} km/h"


@dataclass
class DriveMeter:
    """``add`` each chunk's rows (times, states, accelerator [%]); then :attr:`changes`,
    :attr:`zero_to_50_s` (None unless the truck drove off from standing and reached 50 km/h) and
    the roll-back: from when (:attr:`rolled_back_from_s`, None if never) and how far back at most
    (:attr:`rolled_back_m`, from the signed travel where it began). ``drives``: a run with an
    accelerator (its gear changes and 0-50 km/h time are reported)."""

    drives: bool = True
    changes: list[GearChange] = field(default_factory=list)
    zero_to_50_s: float | None = None
    rolled_back_from_s: float | None = None
    rolled_back_m: float = 0.0
    _travel_from: float = 0.0
    _gear: int = 0
    _start_s: float | None = None
    _before: tuple[float, float] | None = None  # the last row's (t, v) [s, km/h]

    def add(self, t: np.ndarray, y: np.ndarray, accel_pct: np.ndarray) -> None:
        gears = y[:, S.gear].astype(int)
        v_kmh = y[:, S.vx] * KMH_PER_MPS
        for k in range(len(t)):
            g = int(gears[k])
            if self._gear >= 1 and g != self._gear:
                self.changes.append(GearChange(float(t[k]), self._gear, g, float(v_kmh[k])))
            self._gear = g
            if self._start_s is None and accel_pct[k] > 0.0 and y[k, S.vx] <= STANDING_MPS:
                self._start_s = float(t[k])
            if self._start_s is not None and self.zero_to_50_s is None and v_kmh[k] >= TIMED_TO_KMH:
                t0, v0 = self._before if self._before is not None else (float(t[k]), float(v_kmh[k]))
                f = 0.0 if v_kmh[k] == v0 else (TIMED_TO_KMH - v0) / (float(v_kmh[k]) - v0)
                self.zero_to_50_s = t0 + f * (float(t[k]) - t0) - self._start_s
            self._before = (float(t[k]), float(v_kmh[k]))
            if y[k, S.vx] < -ROLLING_BACK_MPS and self.rolled_back_from_s is None:
                self.rolled_back_from_s = float(t[k])
                self._travel_from = float(y[max(k - 1, 0), S.s])
            if self.rolled_back_from_s is not None:
                self.rolled_back_m = max(self.rolled_back_m, self._travel_from - float(y[k, S.s]))

    def lines(self) -> list[str]:
        """One line per gear change, then the 0-50 km/h time (or why there is none); the roll-back."""
        out = self._drive_lines() if self.drives else []
        if self.rolled_back_from_s is not None:
            out.append(f"rolled back {self.rolled_back_m:.2f} m (from {self.rolled_back_from_s:.2f} s)")
        return out

    def _drive_lines(self) -> list[str]:
        out = [str(change) for change in self.changes]
        if self._start_s is None:
            out.append("0-50 km/h: it did not drive off from standing")
        elif self.zero_to_50_s is None:
            out.append(f"0-50 km/h: not reached within the run (drove off at {self._start_s:g} s)")
        else:
            out.append(f"0-50 km/h in {self.zero_to_50_s:.2f} s (drove off at {self._start_s:g} s)")
        return out
