"""The relay valve: piston displacement and channel openings, eq. (46)."""

from __future__ import annotations

from numba import njit

from emulator.model.brake_valve import clip
from emulator.model.coefficients import K


@njit(cache=True)
def displacement(p4: float, p2: float, c) -> float:
    """Relay piston displacement yr = pi D^2 (p4 - p2) / (4 cr) [m], eq. (46).

    ``p4``: control pressure, ``p2``: output pressure [Pa].
    """
    return c[K.AR] * (p4 - p2) / c[K.CR]


@njit(cache=True)
def openings(yr: float, p4: float, p2: float, c) -> tuple[float, float]:
    """Open fractions (inlet f_di, exhaust f_oi) of f_rmax [-], eq. (46) and [A-7].

    Inlet: clip(yr / yr_max, 0, 1). Exhaust: the paper's switch (full open
    when p4 < p2) if the coefficient vector selects "switching", else the
    proportional form clip(-yr / yr_max, 0, 1) of [A-7].
    """
    ymax = c[K.YR_MAX]
    inlet = clip(yr / ymax, 0.0, 1.0)
    if c[K.RELAY_SWITCHING] != 0.0:
        exhaust = 1.0 if p4 < p2 else 0.0
    else:
        exhaust = clip(-yr / ymax, 0.0, 1.0)
    return inlet, exhaust


@njit(cache=True)
def opening_slopes(yr: float, c) -> tuple[float, float]:
    """d/dyr of the open fractions of :func:`openings` [1/m]: (inlet, exhaust).

    The switching exhaust is a step: its slope is zero off the switch.
    """
    ymax = c[K.YR_MAX]
    u = yr / ymax
    inlet = 1.0 / ymax if 0.0 < u < 1.0 else 0.0
    exhaust = 0.0
    if c[K.RELAY_SWITCHING] == 0.0 and 0.0 < -u < 1.0:
        exhaust = -1.0 / ymax
    return inlet, exhaust
