"""What a stop measures, from a trace: stopping distance, MFDD (ECE R13), wheel lock.

All from the emulator's truth (the model's state), for verdicts, never for control.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from emulator.model.coefficients import KV, vehicle_slot
from emulator.model.states import WHEELS, S
from emulator.model.units import KMH_PER_MPS
from emulator.model.wheels import truth_rows

#: ECE R13 Annex 4, 1.1.2: the MFDD is taken between these fractions of the initial speed.
MFDD_FROM, MFDD_TO = 0.8, 0.1
#: A wheel is locked when its slip exceeds this (docs/model.md, Checks).
LOCK_SLIP = 0.9


@dataclass(frozen=True)
class Stop:
    """A stop's figures; None where the trace does not show it (no braking, or not stopped)."""

    v0_kmh: float
    braking_from_s: float | None
    stopped_at_s: float | None
    distance_m: float | None  # from the first braking demand to standstill
    mfdd_mps2: float | None


def speeds_mps(y: np.ndarray) -> np.ndarray:
    """The vehicle's speed [m/s] per row (the model never reverses; a step's round-off below 0 is 0)."""
    return np.maximum(y[:, S.vx], 0.0)


def wheel_speeds_kmh(y: np.ndarray, c: np.ndarray) -> np.ndarray:
    """w r [km/h] per row and wheel (fl, fr, rl, rr), the truth."""
    return y[:, list(WHEELS)] * c[vehicle_slot(KV.R)] * KMH_PER_MPS


def slips(y: np.ndarray, c: np.ndarray) -> np.ndarray:
    """lambda per row and wheel."""
    return truth_rows(np.ascontiguousarray(y), c)[:, :4]


def braking_start(t: np.ndarray, yh_m: np.ndarray, valve_inputs: np.ndarray | None) -> float | None:
    """The time of the first frame with a pedal demand, a valve command or a setpoint."""
    active = yh_m > 0.0
    if valve_inputs is not None:
        active = active | (valve_inputs[:, :8] != 0.0).any(axis=1)
    rows = np.flatnonzero(active)
    return float(t[rows[0]]) if len(rows) else None


def measure(t: np.ndarray, y: np.ndarray, yh_m: np.ndarray, valve_inputs: np.ndarray | None) -> Stop:
    """The stop of a trace (rows at t with states y)."""
    v = speeds_mps(y)
    v0 = float(v[0])
    start = braking_start(t, yh_m, valve_inputs)
    stopped = np.flatnonzero(v <= 0.0)
    if v0 <= 0.0 or start is None or not len(stopped):
        return Stop(v0 * KMH_PER_MPS, start, None, None, None)
    end = int(stopped[0])
    x = y[:, S.dist]
    x_start = float(np.interp(start, t, x))
    return Stop(v0 * KMH_PER_MPS, start, float(t[end]), float(x[end]) - x_start, mfdd(v, x, v0))


def mfdd(v: np.ndarray, x: np.ndarray, v0: float) -> float | None:
    """ECE R13 Annex 4, 1.1.2: d_m = (v_b^2 - v_e^2) / (25.92 (s_e - s_b)) [m/s^2], v in km/h, s in
    m, v_b = 0.8 v0 and v_e = 0.1 v0, s_b and s_e the distances where the speed falls through them
    (interpolated between rows). In SI: (v_b^2 - v_e^2) / (2 (s_e - s_b))."""
    vb, ve = MFDD_FROM * v0, MFDD_TO * v0
    sb, se = _distance_at(v, x, vb), _distance_at(v, x, ve)
    if sb is None or se is None or se <= sb:
        return None
    return (vb * vb - ve * ve) / (2.0 * (se - sb))


def _distance_at(v: np.ndarray, x: np.ndarray, speed: float) -> float | None:
    """The distance where the (falling) speed first reaches ``speed``."""
    below = np.flatnonzero(v <= speed)
    if not len(below) or below[0] == 0:
        return None
    k = int(below[0])
    f = (v[k - 1] - speed) / (v[k - 1] - v[k])
    return float(x[k - 1] + f * (x[k] - x[k - 1]))


def locked_spans(t: np.ndarray, y: np.ndarray, c: np.ndarray, above_kmh: float) -> list[float]:
    """Per wheel, the longest time [s] it spent locked (slip > LOCK_SLIP) while the vehicle was
    faster than ``above_kmh``."""
    lam = slips(y, c)
    fast = speeds_mps(y) * KMH_PER_MPS > above_kmh
    dt = float(t[1] - t[0]) if len(t) > 1 else 0.0
    out = []
    for j in range(4):
        longest = run = 0
        for locked in (lam[:, j] > LOCK_SLIP) & fast:
            run = run + 1 if locked else 0
            longest = max(longest, run)
        out.append(longest * dt)
    return out
