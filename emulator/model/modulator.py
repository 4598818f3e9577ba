"""The modulator at each chamber: backup B, inlet I and exhaust E solenoids (docs/model.md, Modulator).

Each valve's opening follows its target with the lag tau_v, eq. (M2), or at
once when tau_v = 0. The target comes from the wheel's command bits (B
energised closes, I and E energised open, eq. (M1)), from its pressure
setpoint (pressure-demand mode, eq. (M3)), or from a fault holding the valve.
Wheels j = 0..3 are fl, fr, rl, rr; valves v = 0 B, 1 I, 2 E.
"""

from __future__ import annotations

import numpy as np

from emulator.kernel import kernel
from emulator.model.coefficients import KV, VALVE_FREE, VEHICLE0, K
from emulator.model.states import CHAMBERS, S

#: State index of each wheel's chamber (a global array: a constant to numba).
CHAMBER_OF_WHEEL = np.array([int(k) for k in CHAMBERS], dtype=np.int64)

#: Command bits of one wheel's modulator.
BIT_B, BIT_I, BIT_E = 1, 2, 4
VALVE_B, VALVE_I, VALVE_E = 0, 1, 2


@kernel(inline="always")
def _clip01(x: float) -> float:
    return min(1.0, max(0.0, x))


@kernel
def target(c, j: int, valve: int, p_gauge: float) -> tuple[float, float]:
    """The opening valve ``valve`` of wheel ``j`` moves to, and its derivative with respect to the
    chamber's gauge pressure ``p_gauge`` [1/Pa] (nonzero only in the pressure-demand mode's band).

    Eq. (M1): B open unless energised, I and E open when energised. Eq. (M3), pressure demand:
    B closed, s_I = clip((p_set - p)/Delta, 0, 1), s_E = clip((p - p_set)/Delta, 0, 1).
    A fault holding the valve overrides both.
    """
    held = c[VEHICLE0 + KV.STUCK0 + 3 * j + valve]
    if held != VALVE_FREE:
        return held, 0.0
    if c[VEHICLE0 + KV.MODE0 + j] != 0.0:
        if valve == VALVE_B:
            return 0.0, 0.0
        delta = c[VEHICLE0 + KV.DELTA]
        error = (c[VEHICLE0 + KV.PSET0 + j] - p_gauge) / delta
        if valve == VALVE_E:
            error = -error
        if 0.0 < error < 1.0:
            return error, (-1.0 if valve == VALVE_I else 1.0) / delta
        return _clip01(error), 0.0
    bits = int(c[VEHICLE0 + KV.CMD0 + j])
    if valve == VALVE_B:
        return (0.0 if bits & BIT_B else 1.0), 0.0
    if valve == VALVE_I:
        return (1.0 if bits & BIT_I else 0.0), 0.0
    return (1.0 if bits & BIT_E else 0.0), 0.0


@kernel
def opening(y, c, j: int, valve: int, p_gauge: float) -> tuple[float, float, float]:
    """The valve's opening in the flow law, and its derivatives with respect to its own state
    and to the chamber's gauge pressure: the state when tau_v > 0, else the target itself.

    The state is not clipped: its lag (M2) keeps it within [0, 1] up to the integrator's
    tolerance, and a clip would put a kink where a de-energised valve rests (at 0 or 1)."""
    if c[VEHICLE0 + KV.TAU_V] > 0.0:
        return y[S.sb1 + 4 * valve + j], 1.0, 0.0
    t, dt = target(c, j, valve, p_gauge)
    return t, 0.0, dt


@kernel
def valve_rates(y, c, out) -> None:
    """ds/dt = (target - s)/tau_v of the twelve openings, eq. (M2); 0 when tau_v = 0."""
    tau = c[VEHICLE0 + KV.TAU_V]
    pa = c[K.PA]
    for j in range(4):
        pg = y[CHAMBER_OF_WHEEL[j]] - pa
        for valve in range(3):
            i = S.sb1 + 4 * valve + j
            if tau > 0.0:
                t, _ = target(c, j, valve, pg)
                out[i] = (t - y[i]) / tau
            else:
                out[i] = 0.0


@kernel
def valve_jacobian(y, c, jac) -> None:
    """Rows of the twelve openings in d(rhs)/dy (their own column and their chamber's)."""
    tau = c[VEHICLE0 + KV.TAU_V]
    pa = c[K.PA]
    for j in range(4):
        k = CHAMBER_OF_WHEEL[j]
        for valve in range(3):
            i = S.sb1 + 4 * valve + j
            if tau > 0.0:
                _, dt = target(c, j, valve, y[k] - pa)
                jac[i, i] = -1.0 / tau
                jac[i, k] = dt / tau
            else:
                jac[i, i] = 0.0
                jac[i, k] = 0.0
