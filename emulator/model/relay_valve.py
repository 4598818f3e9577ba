"""The relay valve: piston displacement and channel openings, eq. (46)."""

from __future__ import annotations

from emulator.kernel import kernel
from emulator.model.brake_valve import clip
from emulator.model.coefficients import RELAY_STUCK_CLOSED, RELAY_STUCK_OPEN, K


@kernel
def displacement(p4: float, p2: float, c) -> float:
    """Relay piston displacement yr = pi D^2 (p4 - p2) / (4 cr) [m], eq. (46).

    ``p4``: control pressure, ``p2``: output pressure [Pa].
    """
    return c[K.AR] * (p4 - p2) / c[K.CR]


@kernel
def openings(yr: float, p4: float, p2: float, c) -> tuple[float, float]:
    """Open fractions (inlet f_di, exhaust f_oi) of f_rmax [-], eq. (46) and [A-7].

    Inlet: clip(yr / yr_max, 0, 1). Exhaust: the paper's switch (full open
    when p4 < p2) if the coefficient vector selects "switching", else the
    proportional form clip(-yr / yr_max, 0, 1) of [A-7]. A piston stuck by a
    fault (not in the paper) holds both: shut, or inlet fully open.
    """
    if c[K.RELAY_STUCK] == RELAY_STUCK_CLOSED:
        return 0.0, 0.0
    if c[K.RELAY_STUCK] == RELAY_STUCK_OPEN:
        return 1.0, 0.0
    ymax = c[K.YR_MAX]
    inlet = clip(yr / ymax, 0.0, 1.0)
    if c[K.RELAY_SWITCHING] != 0.0:
        exhaust = 1.0 if p4 < p2 else 0.0
    else:
        exhaust = clip(-yr / ymax, 0.0, 1.0)
    return inlet, exhaust


@kernel
def opening_secants(p4: float, p2: float, h4: float, h2: float, c) -> tuple[float, float, float, float]:
    """Secant slopes of :func:`openings` over steps ``h4`` of p4 and ``h2`` of p2 [1/Pa]:
    (d inlet/dp4, d exhaust/dp4, d inlet/dp2, d exhaust/dp2).

    The lap p4 = p2 is a single point, where a held application rests; a
    secant over a step that straddles it takes in both sides' slopes, which a
    one-sided derivative would not (see :mod:`emulator.model.derivatives`).
    """
    f_in, f_out = openings(displacement(p4, p2, c), p4, p2, c)
    in4, out4 = openings(displacement(p4 + h4, p2, c), p4 + h4, p2, c)
    in2, out2 = openings(displacement(p4, p2 + h2, c), p4, p2 + h2, c)
    return (in4 - f_in) / h4, (out4 - f_out) / h4, (in2 - f_in) / h2, (out2 - f_out) / h2
