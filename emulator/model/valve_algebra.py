"""The foot brake valve's algebra: piston forces (41)-(44), channel openings (31)-(34), and the
5-tuple gradient arithmetic the analytic Jacobian carries through the valve's case split.

The case split itself, (35)-(40) with push-through, is written once in
:mod:`emulator.model.valve_tree` and generated into :mod:`emulator.model.valve_branches`.
All pressures absolute [Pa], displacements [m], forces [N]; ``c`` is the
coefficient vector of :mod:`emulator.model.coefficients`.
"""

from __future__ import annotations

from emulator.kernel import kernel
from emulator.model.coefficients import K


@kernel
def clip(x: float, low: float, high: float) -> float:
    """``x`` limited to [low, high]."""
    return min(max(x, low), high)


@kernel
def piston_forces(
    p11: float, p12: float, p13: float, p21: float, p22: float, c
) -> tuple[float, float, float, float]:
    """Fs1..Fs4 [N], eqs. (41)-(44) with the areas of [A-4].

    Fs1 = F10 + A12 (p12 - pa); Fs2 = F20 + A22 (p22 - pa) - A21 (p13 - pa);
    Fs3 = F30 - c3 a1 + A31 p11 - A32 p12; Fs4 = F40 - c4 a2 + A41 p21 - A42 p22.
    """
    pa = c[K.PA]
    fs1 = c[K.F10] + c[K.A12] * (p12 - pa)
    fs2 = c[K.F20] + c[K.A22] * (p22 - pa) - c[K.A21] * (p13 - pa)
    fs3 = c[K.F30] - c[K.C3] * c[K.CA1] + c[K.A31] * p11 - c[K.A32] * p12
    fs4 = c[K.F40] - c[K.C4] * c[K.CA2] + c[K.A41] * p21 - c[K.A42] * p22
    return fs1, fs2, fs3, fs4


@kernel
def openings(y1: float, y2: float, c) -> tuple[float, float, float, float]:
    """Open fractions of the channels, eqs. (31)-(34) [-].

    Returns (f_o1, f_d1, f_o2, f_d2) as fractions of f_max: exhaust
    y31/a1 and inlet y32/q3 of section 1, y41/a2 and y42/q4 of section 2.
    """
    a1, a2, q3, q4 = c[K.CA1], c[K.CA2], c[K.Q3], c[K.Q4]
    y31 = clip(a1 - y1, 0.0, a1)
    y32 = clip(y1 - a1, 0.0, q3)
    y41 = clip(a2 - y2, 0.0, a2)
    y42 = clip(y2 - a2, 0.0, q4)
    return y31 / a1, y32 / q3, y41 / a2, y42 / q4


# Gradients for the analytic Jacobian. The displacements are piecewise linear in the five valve
# pressures; along the same branches as the values, each value carries its gradient with
# respect to (p11, p12, p13, p21, p22) [m/Pa] as a 5-tuple.

ZERO5 = (0.0, 0.0, 0.0, 0.0, 0.0)


@kernel
def scaled(g, k: float):
    """The 5-tuple ``g`` times ``k``."""
    return (g[0] * k, g[1] * k, g[2] * k, g[3] * k, g[4] * k)


@kernel
def summed(g, h):
    """The 5-tuples ``g`` + ``h``."""
    return (g[0] + h[0], g[1] + h[1], g[2] + h[2], g[3] + h[3], g[4] + h[4])


@kernel
def clipped(x: float, gx, low: float, high: float):
    """clip(x, low, high) and its gradient: zero where a bound holds."""
    if x < low:
        return low, ZERO5
    if x > high:
        return high, ZERO5
    return x, gx


@kernel
def force_gradients(c):
    """Gradients of Fs1..Fs4 of :func:`piston_forces` over (p11, p12, p13, p21, p22) [m^2]."""
    return (
        (0.0, c[K.A12], 0.0, 0.0, 0.0),
        (0.0, 0.0, -c[K.A21], 0.0, c[K.A22]),
        (c[K.A31], -c[K.A32], 0.0, 0.0, 0.0),
        (0.0, 0.0, 0.0, c[K.A41], -c[K.A42]),
    )


@kernel
def opening_slopes(y1: float, y2: float, c) -> tuple[float, float, float, float]:
    """d/dy of the open fractions of :func:`openings` [1/m]: (dfo1/dy1, dfd1/dy1, dfo2/dy2, dfd2/dy2)."""
    a1, a2, q3, q4 = c[K.CA1], c[K.CA2], c[K.Q3], c[K.Q4]
    so1 = -1.0 / a1 if 0.0 < y1 < a1 else 0.0
    sd1 = 1.0 / q3 if a1 < y1 < a1 + q3 else 0.0
    so2 = -1.0 / a2 if 0.0 < y2 < a2 else 0.0
    sd2 = 1.0 / q4 if a2 < y2 < a2 + q4 else 0.0
    return so1, sd1, so2, sd2
