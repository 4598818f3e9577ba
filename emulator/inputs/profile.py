"""Input profiles: breakpoints ``t:value``, linear between them, sampled per frame.

A profile is a sequence of (time [s], value) breakpoints with non-decreasing
times; two breakpoints at the same time make a step (the later value holds
from that time on). Before the first breakpoint the first value holds, after
the last the last. Frames sample the profile at their start (zero-order hold).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

#: [A-12]: 100 % pedal is the plunger travel ``input.yh_full`` of the parameter set, linear.
PEDAL_FULL_PCT = 100.0
#: The accelerator's full travel [%].
ACCEL_FULL_PCT = 100.0
#: The fastest set point of the driver's speed hold [km/h].
HOLD_MAX_KMH = 120.0


def plunger_m(pedal_pct: float, yh_full_m: float) -> float:
    """Plunger travel yh [m] for a pedal position [%] (assumption [A-12])."""
    return pedal_pct / PEDAL_FULL_PCT * yh_full_m


class ProfileError(ValueError):
    """A profile that cannot be used; the message names the item."""


@dataclass(frozen=True)
class Profile:
    times: tuple[float, ...]
    values: tuple[float, ...]

    def at(self, t: float) -> float:
        """The profile's value at ``t`` [s]."""
        times, values = self.times, self.values
        if t < times[0]:
            return values[0]
        if t >= times[-1]:
            return values[-1]
        hi = int(np.searchsorted(times, t, side="right"))  # times[hi] > t >= times[hi - 1]
        lo = hi - 1  # the last of equal times: after a step, the later value
        t0, t1 = times[lo], times[hi]
        return values[lo] + (values[hi] - values[lo]) * (t - t0) / (t1 - t0)

    def per_frame(self, n_rows: int, frame_s: float) -> np.ndarray:
        """Values at t_n = n * frame_s for n = 0 .. n_rows - 1."""
        return self.rows(0, n_rows, frame_s)

    def rows(self, start: int, stop: int, frame_s: float) -> np.ndarray:
        """Values at t_n = n * frame_s for n = start .. stop - 1."""
        return np.array([self.at(n * frame_s) for n in range(start, stop)])

    def scaled(self, factor: float) -> Profile:
        return Profile(self.times, tuple(v * factor for v in self.values))


def parse(text: str, *, option: str, low: float, high: float, unit: str) -> Profile:
    """Parse ``"t:value,t:value,..."``; ``option`` names the source in messages."""
    items = [s.strip() for s in text.split(",")]
    if not text.strip() or any(not s for s in items):
        raise ProfileError(f"{option} {text!r}: expected breakpoints 't:value,t:value,...'")
    times: list[float] = []
    values: list[float] = []
    for k, item in enumerate(items, start=1):
        t_text, sep, v_text = item.partition(":")
        try:
            t, v = float(t_text), float(v_text)
        except ValueError:
            t = v = math.nan
        if not sep or not math.isfinite(t) or not math.isfinite(v):
            raise ProfileError(f"{option}: breakpoint {k} {item!r} is not 'seconds:{unit}' with two numbers")
        if t < 0:
            raise ProfileError(f"{option}: breakpoint {k} {item!r}: time must be >= 0 s")
        if times and t < times[-1]:
            raise ProfileError(
                f"{option}: breakpoint {k} {item!r}: time {t:g} s is before the previous "
                f"breakpoint's {times[-1]:g} s (times must not decrease)"
            )
        if not low <= v <= high:
            raise ProfileError(
                f"{option}: breakpoint {k} {item!r}: {v:g} {unit} is outside {low:g} to {high:g} {unit}"
            )
        times.append(t)
        values.append(v)
    return Profile(tuple(times), tuple(values))


def constant(value: float) -> Profile:
    return Profile((0.0,), (value,))


def from_points(points: Sequence[tuple[float, float]]) -> Profile:
    """A profile from (t, value) pairs, in order."""
    return Profile(tuple(float(t) for t, _ in points), tuple(float(v) for _, v in points))
